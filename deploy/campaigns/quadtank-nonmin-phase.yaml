# Robustness of the quadruple tank at its non-minimum-phase point P+
# (deploy/config/quadtank-nonmin-phase.yaml, docs/models.md): the factors of quadtank-min-phase.yaml
# around P+'s valve splits.
#
# The valve splits are set absolutely (P+'s are 0.43 and 0.34): gamma1 + gamma2 = 1 is where the
# linearised plant's zero leaves the right half plane, so the ranges stop at 0.48 + 0.39 = 0.87
# and every sample keeps P+'s non-minimum-phase zero.
name: quadtank-nonmin-phase
base: ../config/quadtank-nonmin-phase.yaml
seed: 1
sampling: lhs
samples: 100
factors:
  plant.scale.a1: {range: [0.85, 1.15]}
  plant.scale.a2: {range: [0.85, 1.15]}
  plant.scale.a3: {range: [0.85, 1.15]}
  plant.scale.a4: {range: [0.85, 1.15]}
  plant.parameters.gamma1: {range: [0.38, 0.48]}
  plant.parameters.gamma2: {range: [0.29, 0.39]}
  # Level sensors: 0.05 cm of white noise on each level, in cm (the base has ideal sensors).
  sensors.noise_sigma[0]: {values: [0.05]}
  sensors.noise_sigma[1]: {values: [0.05]}
  sensors.noise_sigma[2]: {values: [0.05]}
  sensors.noise_sigma[3]: {values: [0.05]}
tunings:
  - {name: analytical, method: analytical}
  - {name: pso, method: pso, seed: 1, population: 12, iterations: 20}
failure:
  divergence_rad: 2.0       # V, the outputs' unit: 4 cm of level
  saturation_samples: 20    # 100 s on a pump's bound
metrics:
  settle_window_s: 300.0    # the error counts from 1800 s of the 2000 s run
