# Robustness of the quadruple tank at its minimum-phase point P- (deploy/config/quadtank-min-phase.yaml,
# docs/models.md): the analytical tuning and a seeded PSO on the same samples of a plant whose
# outlets and valves are not the model's, with noisy level sensors.
#
# The outlet areas a1..a4 set the tanks' outflows (and so their time constants and the operating
# levels the pumps hold): +-15 % each, independently. The valve splits are set absolutely (the
# model's are 0.7 and 0.6): gamma1 + gamma2 = 1 is where the linearised plant's zero crosses into
# the right half plane, so the ranges stop at 0.65 + 0.55 = 1.2 and every sample stays on P-'s
# (minimum-phase) side; quadtank-nonmin-phase.yaml is the other side.
name: quadtank-min-phase
base: ../config/quadtank-min-phase.yaml
seed: 1
sampling: lhs
samples: 100
factors:
  plant.scale.a1: {range: [0.85, 1.15]}
  plant.scale.a2: {range: [0.85, 1.15]}
  plant.scale.a3: {range: [0.85, 1.15]}
  plant.scale.a4: {range: [0.85, 1.15]}
  plant.parameters.gamma1: {range: [0.65, 0.75]}
  plant.parameters.gamma2: {range: [0.55, 0.65]}
  # Level sensors: 0.05 cm of white noise on each level (the controllers read every level; the
  # base scenario has ideal sensors, so the levels are set one by one, in cm).
  sensors.noise_sigma[0]: {values: [0.05]}
  sensors.noise_sigma[1]: {values: [0.05]}
  sensors.noise_sigma[2]: {values: [0.05]}
  sensors.noise_sigma[3]: {values: [0.05]}
tunings:
  # The paper's tuner (sec. III): its own Nc, Np and lambda = 1/2 diag(Phi'Phi) per vertex.
  - {name: analytical, method: analytical}
  # The metaheuristic at the paper's horizons (Nc 5, Np 29), seeded; a modest budget.
  - {name: pso, method: pso, seed: 1, population: 12, iterations: 20}
failure:
  # In the outputs' unit, V (the key is named after the quad-tilt-wing's rad): 2 V is 4 cm of
  # level, four times a reference step.
  divergence_rad: 2.0
  # 20 samples = 100 s on a pump's 0 or 10 V bound, longer than the slowest tank's time constant.
  saturation_samples: 20
metrics:
  # The last reference change is at 1500 s of the 2000 s run: the error counts from 1800 s on.
  settle_window_s: 300.0
