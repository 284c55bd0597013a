# One sample of actuator delay (0.1 s) on top of robustness.yaml's inertia mismatch, with the base
# scenario's gust and sensor noise as they are (docs/robustness.md, scripts/robustness-study.sh).
name: robustness-delay
base: robustness-base.yaml
seed: 2
sampling: lhs
samples: 60
factors:
  plant.actuator.delay_steps: {values: [0, 1]}
  plant.scale.Ixx: {range: [0.7, 1.3]}
  plant.scale.Iyy: {range: [0.7, 1.3]}
  plant.scale.Izz: {range: [0.7, 1.3]}
tunings:
  - {name: analytical, method: analytical}
  - {name: pso, method: pso, seed: 1, population: 12, iterations: 20}
  - {name: lambda1, lambda: 1.0}
failure:
  divergence_rad: 1.5707963267948966
  saturation_samples: 20
metrics:
  settle_window_s: 10.0
