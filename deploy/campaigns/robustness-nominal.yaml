# The reference point of the robustness study: robustness.yaml's tunings on the nominal plant
# (the base scenario with its gust and sensor noise multiplied by 0, no mismatch): one sample.
name: robustness-nominal
base: robustness-base.yaml
seed: 1
sampling: lhs
samples: 1
factors:
  disturbances[0].sigma: {range: [0.0, 0.0]}
  sensors.noise_sigma: {range: [0.0, 0.0]}
tunings:
  - {name: analytical, method: analytical}
  - {name: pso, method: pso, seed: 1, population: 12, iterations: 20}
  - {name: lambda1, lambda: 1.0}
failure:
  divergence_rad: 1.5707963267948966
  saturation_samples: 20
metrics:
  settle_window_s: 10.0
