# duffing-pair.yaml from near rest to q1 = 0.5, q2 = -0.3: 16 vertices, 16 workers distributed
# (tests/integration).
model: duffing-pair.yaml
scenario:
  name: duffing-pair-step
  Ts: 0.1
  steps: 60
  x0: [0.1, 0, -0.05, 0]
  u_prev0: [0.25, 0]
  references:
    - {t: 0.0, y_des: [0.5, -0.3]}
constraints:
  u_min: [-2, -2]
  u_max: [2, 2]
  du_min: [-0.5, -0.5]
  du_max: [0.5, 0.5]
mpc:
  output_weight: 1.0
  soft_constraints: {linear: 1000.0, quadratic: 100.0}
  qp: {max_iterations: 500, tolerance: 1.0e-10, warm_start: true}
integrator: {rtol: 1.0e-10, atol: 1.0e-12, max_steps: 100000}
tuning:
  method: manual
  regions:
    - {region: 1, nc: 4, np: 20, lambda: [0.11, 0.21]}
    - {region: 2, nc: 4, np: 20, lambda: [0.12, 0.22]}
    - {region: 3, nc: 4, np: 20, lambda: [0.13, 0.23]}
    - {region: 4, nc: 4, np: 20, lambda: [0.14, 0.24]}
    - {region: 5, nc: 4, np: 20, lambda: [0.15, 0.25]}
    - {region: 6, nc: 4, np: 20, lambda: [0.16, 0.26]}
    - {region: 7, nc: 4, np: 20, lambda: [0.17, 0.27]}
    - {region: 8, nc: 4, np: 20, lambda: [0.18, 0.28]}
    - {region: 9, nc: 4, np: 20, lambda: [0.19, 0.29]}
    - {region: 10, nc: 4, np: 20, lambda: [0.20, 0.30]}
    - {region: 11, nc: 4, np: 20, lambda: [0.21, 0.31]}
    - {region: 12, nc: 4, np: 20, lambda: [0.22, 0.32]}
    - {region: 13, nc: 4, np: 20, lambda: [0.23, 0.33]}
    - {region: 14, nc: 4, np: 20, lambda: [0.24, 0.34]}
    - {region: 15, nc: 4, np: 20, lambda: [0.25, 0.35]}
    - {region: 16, nc: 4, np: 20, lambda: [0.26, 0.36]}
