# The quadruple-tank process at its non-minimum-phase operating point P+ (Johansson 2000, Table II;
# deploy/models/quadruple-tank.yaml, docs/models.md): the valves send most of each pump's water to
# the upper tank on the other side (gamma1 + gamma2 = 0.77 < 1), which puts a zero of the
# linearised plant in the right half plane. Start at h0 = (12.6, 13.0, 4.8, 4.9) cm with the pumps
# at v0 = (3.15, 3.15) V, then steps of each output of each sign by 0.5 V (1 cm of level) around
# y0 = kc h0 = (6.3, 6.5) V, each held 500 s.
#
# Ts = 5 s, the pumps' range and rate as in quadtank-min-phase.yaml (the time constants at P+ are
# 39-91 s).
model: ../models/quadruple-tank.yaml
parameters: {k1: 3.14, k2: 3.29, gamma1: 0.43, gamma2: 0.34}
scenario:
  name: quadtank-nonmin-phase
  Ts: 5.0
  steps: 400
  x0: [12.6, 13.0, 4.8, 4.9]
  u_prev0: [3.15, 3.15]
  references:
    - {t: 0.0, y_des: [6.8, 6.5]}
    - {t: 500.0, y_des: [6.8, 6.0]}
    - {t: 1000.0, y_des: [5.8, 6.0]}
    - {t: 1500.0, y_des: [6.3, 7.0]}
constraints:
  u_min: [0.0, 0.0]
  u_max: [10.0, 10.0]
  du_min: [-1.0, -1.0]
  du_max: [1.0, 1.0]
  # soft level boxes: the sector [1, 20] cm the T-S model is exact in
  x_min: [1.0, 1.0, 1.0, 1.0]
  x_max: [20.0, 20.0, 20.0, 20.0]
mpc:
  output_weight: 1.0          # R1 = I (outputs in V)
  soft_constraints: {linear: 1000.0, quadratic: 100.0}
  qp: {max_iterations: 500, tolerance: 1.0e-10, warm_start: true}
integrator: {rtol: 1.0e-10, atol: 1.0e-12, max_steps: 100000}
# lambda = 1.0 (V^2 per V^2 of move) for every vertex until a tuner sets it
tuning:
  method: manual
  regions:
    - {region: 1, nc: 3, np: 30, lambda: [1.0, 1.0]}
    - {region: 2, nc: 3, np: 30, lambda: [1.0, 1.0]}
    - {region: 3, nc: 3, np: 30, lambda: [1.0, 1.0]}
    - {region: 4, nc: 3, np: 30, lambda: [1.0, 1.0]}
    - {region: 5, nc: 3, np: 30, lambda: [1.0, 1.0]}
    - {region: 6, nc: 3, np: 30, lambda: [1.0, 1.0]}
    - {region: 7, nc: 3, np: 30, lambda: [1.0, 1.0]}
    - {region: 8, nc: 3, np: 30, lambda: [1.0, 1.0]}
    - {region: 9, nc: 3, np: 30, lambda: [1.0, 1.0]}
    - {region: 10, nc: 3, np: 30, lambda: [1.0, 1.0]}
    - {region: 11, nc: 3, np: 30, lambda: [1.0, 1.0]}
    - {region: 12, nc: 3, np: 30, lambda: [1.0, 1.0]}
    - {region: 13, nc: 3, np: 30, lambda: [1.0, 1.0]}
    - {region: 14, nc: 3, np: 30, lambda: [1.0, 1.0]}
    - {region: 15, nc: 3, np: 30, lambda: [1.0, 1.0]}
    - {region: 16, nc: 3, np: 30, lambda: [1.0, 1.0]}
