# The inertia mismatch alone (docs/robustness.md): robustness.yaml's tunings on +-60 % of each
# inertia with the base's gust and sensor noise multiplied by 0, so that a failure is caused by
# the mismatch and "the largest mismatch survived" is the mismatch's own.
name: robustness-inertia
base: robustness-base.yaml
seed: 3
sampling: lhs
samples: 150
factors:
  plant.scale.Ixx: {range: [0.4, 1.6]}
  plant.scale.Iyy: {range: [0.4, 1.6]}
  plant.scale.Izz: {range: [0.4, 1.6]}
  disturbances[0].sigma: {values: [0.0]}
  sensors.noise_sigma: {values: [0.0]}
tunings:
  - {name: analytical, method: analytical}
  - {name: pso, method: pso, seed: 1, population: 12, iterations: 20}
  - {name: lambda1, lambda: 1.0}
failure:
  divergence_rad: 1.5707963267948966
  saturation_samples: 20
metrics:
  settle_window_s: 10.0
