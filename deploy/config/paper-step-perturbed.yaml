# The paper step on a plant that is not the model (../shared/reference/model-and-scenario.md sec. 6,
# docs/robustness.md): +30 % roll and -30 % pitch inertia, a 20 ms torque lag, a torque step inside
# sample 30, a sine and a gust, noisy gyros. The controllers, the estimator and the tuners read only
# `vehicle:` (nominal); the plant simulates the rest. With `delay_steps: 1` the lambda = 1 tuning
# no longer settles: roll enters a limit cycle of about +-0.3 rad.
model: qtw   # the quad-tilt-wing's attitude, deploy/models/qtw.yaml as built in (docs/models.md)
scenario:
  name: paper-step-perturbed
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
plant:
  scale: {Ixx: 1.3, Iyy: 0.7, Izz: 1.0}
  actuator: {delay_steps: 0, lag_s: 0.02}
disturbances:                 # N m, added to the control torques
  - {kind: step, t: 3.05, torque: [0.008, -0.006, 0.003]}
  - {kind: sine, t: 0.0, amplitude: [0.002, 0.001, 0.0005], frequency_hz: 0.4, phase: 0.3}
  - {kind: gust, sigma: [0.002, 0.002, 0.001], tau_s: 0.5, seed: 7}
sensors:                      # x_meas = x + bias + N(0, sigma^2), per state
  noise_sigma: [0.001, 0.002, 0.001, 0.002, 0.001, 0.002]
  bias: [0, 0, 0, 0, 0, 0]
  seed: 3
