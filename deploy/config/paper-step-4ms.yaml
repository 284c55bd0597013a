# The default scenario ("paper step") sampled at 4 ms (250 Hz, PX4's attitude loop rate) for the
# realtime mode at --period 0.004 (the plant refuses a realtime period that differs from Ts).
# Same vehicle, reference, constraints and solver as paper-step-1ms.yaml, for the reasons it
# gives (rate limits du per sample, a short control horizon), except:
#  - Ts = 0.004 s, 2500 samples (10 s of real time; scripts/soak.sh and bench/capacity.sh set
#    their own length);
#  - Np = 75: the same 0.3 s prediction horizon as the 1 ms file's Np = 300.
model: qtw   # the quad-tilt-wing's attitude, deploy/models/qtw.yaml as built in (docs/models.md)
scenario:
  name: paper-step-4ms
  Ts: 0.004
  steps: 2500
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
integrator: {rtol: 1.0e-10, atol: 1.0e-12, max_steps: 6000000}
# lambda = 1.0 for every move until a tuner sets it (tsmpc-tune writes a file for `tuning: {file: ...}`)
tuning:
  method: manual
  regions:
    - {region: 1, nc: 3, np: 75, lambda: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]}
    - {region: 2, nc: 3, np: 75, lambda: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]}
    - {region: 3, nc: 3, np: 75, lambda: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]}
    - {region: 4, nc: 3, np: 75, lambda: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]}
