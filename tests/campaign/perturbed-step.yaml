# The default scenario of the campaign tests and bench/campaign_bench: the paper step (100 samples,
# deploy/config/paper-step.yaml) on a plant that is not the model: 20 % more roll inertia, a gust
# on every axis and noisy sensors (../shared/reference/model-and-scenario.md sec. 6).
model: qtw   # the quad-tilt-wing's attitude, deploy/models/qtw.yaml as built in (docs/models.md)
scenario:
  name: perturbed-step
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
tuning:
  method: manual
  regions:
    - {region: 1, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}
    - {region: 2, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}
    - {region: 3, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}
    - {region: 4, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}
plant:
  scale: {Ixx: 1.2}
disturbances:
  - {kind: gust, sigma: [0.005, 0.005, 0.0025], tau_s: 0.5, seed: 1}   # N m, 5 % of the input bounds
sensors:
  noise_sigma: [0.001, 0.005, 0.001, 0.005, 0.001, 0.005]              # rad, rad/s
  seed: 2
