# The default scenario ("paper step") sampled at 1 ms for the realtime mode at --period 0.001
# (the plant refuses a realtime period that differs from the scenario's Ts: the controllers are
# discretised at Ts). Same vehicle, reference, constraints and solver as paper-step.yaml except:
#  - Ts = 0.001 s, 6000 samples (6 s of real time);
#  - rate limits du kept per SAMPLE (0.02/0.01 N m per step, i.e. 100x the paper's slew rate):
#    with the paper's slew (0.2 N m/s) the torque needs ~1 s to reverse, so the horizon would
#    have to span ~3 s = 3000 samples to see the braking, far beyond a 1 ms QP budget;
#  - Nc = 3, Np = 300 (a 0.3 s horizon), lambda = 1: in-process (tsmpc-sim) phi/theta settle
#    (2 %) in ~1.2 s with 4 %/10 % overshoot, psi in ~4.3 s with ~35 % overshoot (its torque limit
#    is half the others'), final error < 2e-5 rad; ~60 us per QP on this machine.
# Measured numbers: docs/performance.md.
model: qtw   # the quad-tilt-wing's attitude, deploy/models/qtw.yaml as built in (docs/models.md)
scenario:
  name: paper-step-1ms
  Ts: 0.001
  steps: 6000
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
    - {region: 1, nc: 3, np: 300, lambda: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]}
    - {region: 2, nc: 3, np: 300, lambda: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]}
    - {region: 3, nc: 3, np: 300, lambda: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]}
    - {region: 4, nc: 3, np: 300, lambda: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]}
