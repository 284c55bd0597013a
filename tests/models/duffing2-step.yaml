# duffing2.yaml from rest near 0 to q = 0.5 (tests/loop, tests/integration).
model: duffing2.yaml
scenario:
  name: duffing2-step
  Ts: 0.1
  steps: 100
  x0: [0.1, 0]
  u_prev0: [0.25]
  references:
    - {t: 0.0, y_des: [0.5]}
constraints:
  u_min: [-2]
  u_max: [2]
  du_min: [-0.5]
  du_max: [0.5]
mpc:
  output_weight: 1.0
  soft_constraints: {linear: 1000.0, quadratic: 100.0}
  qp: {max_iterations: 500, tolerance: 1.0e-10, warm_start: true}
integrator: {rtol: 1.0e-10, atol: 1.0e-12, max_steps: 100000}
tuning:
  method: manual
  regions:
    - {region: 1, nc: 4, np: 20, lambda: [0.1]}
    - {region: 2, nc: 4, np: 20, lambda: [0.2]}
    - {region: 3, nc: 4, np: 20, lambda: [0.3]}
    - {region: 4, nc: 4, np: 20, lambda: [0.4]}
