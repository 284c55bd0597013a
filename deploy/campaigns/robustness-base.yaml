# Base scenario of the robustness study (robustness.yaml, docs/robustness.md): the paper step of
# deploy/config/paper-step.yaml run for 20 s instead of 10 s (so that the slow analytical tunings
# can settle within the record), with a torque gust on every axis and sensor noise on every
# state. The campaign's factors multiply the gust's sigma and the noise's sigma and scale the
# plant's inertias; the controllers always use the nominal `vehicle:`.
model: qtw   # the quad-tilt-wing's attitude, deploy/models/qtw.yaml as built in (docs/models.md)
scenario:
  name: robustness-step
  Ts: 0.1
  steps: 200
  x0: [0, 0, 0, 0, 0, 0]
  u_prev0: [0, 0, 0]
  references:
    - {t: 0.0, y_des: [0.6, 0.5, 1.0]}
constraints:
  u_min: [-0.1, -0.1, -0.05]
  u_max: [0.1, 0.1, 0.05]
  du_min: [-0.02, -0.02, -0.01]
  du_max: [0.02, 0.02, 0.01]
  x_min: [-1.5707963267948966, -1.0, -1.5707963267948966, -.inf, -.inf, -1.0]
  x_max: [1.5707963267948966, 1.0, 1.5707963267948966, .inf, .inf, 1.0]
mpc:
  output_weight: 1.0
  soft_constraints: {linear: 1000.0, quadratic: 100.0}
  qp: {max_iterations: 500, tolerance: 1.0e-10, warm_start: true}
integrator: {rtol: 1.0e-10, atol: 1.0e-12, max_steps: 100000}
# Gust: sigma 2 % of each input bound (N m), correlation time 0.5 s. The campaign reseeds it per run.
disturbances:
  - {kind: gust, sigma: [0.002, 0.002, 0.001], tau_s: 0.5, seed: 1}
# Sensor noise: 1 mrad on the angles, 5 mrad/s on the rates (x = phi, phi_dot, theta, theta_dot, psi, psi_dot).
sensors:
  noise_sigma: [0.001, 0.005, 0.001, 0.005, 0.001, 0.005]
  seed: 2
tuning:
  method: manual
  regions:
    - {region: 1, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}
    - {region: 2, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}
    - {region: 3, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}
    - {region: 4, nc: 5, np: 29, lambda: [1.0, 1.0, 1.0]}
