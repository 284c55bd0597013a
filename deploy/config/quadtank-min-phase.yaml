# The quadruple-tank process at its minimum-phase operating point P- (Johansson 2000, Table II;
# deploy/models/quadruple-tank.yaml, docs/models.md): start at h0 = (12.4, 12.7, 1.8, 1.4) cm with
# the pumps at v0 = (3.00, 3.00) V, then steps of each output of each sign by 0.5 V (1 cm of
# level) around y0 = kc h0 = (6.2, 6.35) V, each held 500 s.
#
# Ts = 5 s: the tanks' time constants at P- are 23-90 s, so the fastest (tank 3) spans 4.6 samples
# and the slowest (tank 2) 18; a 30-sample horizon (150 s) sees most of a step's response.
# Pumps within 0-10 V (the amplifiers' range) and at most 1 V per sample (0.2 V/s): the whole
# range in 10 samples (50 s), faster than all but the fastest tank, so the bound shapes a
# controller's first moves without capping what the loop can reach.
model: ../models/quadruple-tank.yaml
scenario:
  name: quadtank-min-phase
  Ts: 5.0
  steps: 400
  x0: [12.4, 12.7, 1.8, 1.4]
  u_prev0: [3.0, 3.0]
  references:
    - {t: 0.0, y_des: [6.7, 6.35]}
    - {t: 500.0, y_des: [6.7, 5.85]}
    - {t: 1000.0, y_des: [5.7, 5.85]}
    - {t: 1500.0, y_des: [6.2, 6.85]}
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
