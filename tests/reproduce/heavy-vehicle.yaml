# A second vehicle for the reproduction report test (tests/reproduce): the paper-step scenario on a
# vehicle with 100 times the inertias, so the analytical lambda (proportional to B squared) fall
# by 1e4 and the conclusions that compare them must follow.
model: qtw   # the quad-tilt-wing's attitude, deploy/models/qtw.yaml as built in (docs/models.md)
vehicle: {Ixx: 3.504, Iyy: 2.011, Izz: 5.504, k: 5.0e-6, l: 0.2, lambda_tr: 0.1}
premises:
  theta1: [-1.0, 1.0]   # phi_dot, rad/s
  theta2: [-1.0, 1.0]   # psi_dot, rad/s
scenario:
  name: paper-step
  Ts: 0.1
  steps: 100
  x0: [0, 0, 0, 0, 0, 0]
  u_prev0: [0, 0, 0]
  references:
    - {t: 0.0, y_des: [0.6, 0.5, 1.0]}
constraints:
  u_min: [-0.1, -0.1, -0.05]
  u_max: [0.1, 0.1, 0.05]
  du_min: [-0.02, -0.02, -0.01]
  du_max: [0.02, 0.02, 0.01]
  # soft state boxes; .inf = unbounded. |phi|,|theta| <= pi/2; |phi_dot|,|psi_dot| <= 1 (premise region)
  x_min: [-1.5707963267948966, -1.0, -1.5707963267948966, -.inf, -.inf, -1.0]
  x_max: [1.5707963267948966, 1.0, 1.5707963267948966, .inf, .inf, 1.0]
mpc:
  output_weight: 1.0          # R1 = I
  soft_constraints: {linear: 1000.0, quadratic: 100.0}
  qp: {max_iterations: 500, tolerance: 1.0e-10, warm_start: true}
integrator: {rtol: 1.0e-10, atol: 1.0e-12, max_steps: 100000}
# lambda = 1.0 for every move until a tuner sets it (tsmpc-tune writes a file for `tuning: {file: ...}`)
tuning:
  method: manual
  regions:
    - {region: 1, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}
    - {region: 2, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}
    - {region: 3, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}
    - {region: 4, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}
