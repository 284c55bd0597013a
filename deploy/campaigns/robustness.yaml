# The robustness study (docs/robustness.md; scripts/robustness-study.sh runs and analyses it):
# the analytical tuning, a seeded PSO and lambda = 1 on the same samples of +-30 % inertia
# mismatch, a gust of 0 to 2 times the base's sigma and sensor noise of 0 to 2 times the base's.
# (An actuator delay is the subject of robustness-delay.yaml: one sample of it makes most runs of
# the fast tunings fail, which would hide what the inertia mismatch does here.)
name: robustness
base: robustness-base.yaml
seed: 1
sampling: lhs
samples: 200
factors:
  plant.scale.Ixx: {range: [0.7, 1.3]}
  plant.scale.Iyy: {range: [0.7, 1.3]}
  plant.scale.Izz: {range: [0.7, 1.3]}
  disturbances[0].sigma: {range: [0.0, 2.0]}
  sensors.noise_sigma: {range: [0.0, 2.0]}
tunings:
  # The paper's tuner (sec. III): its own Nc, Np and lambda = 1/2 diag(Phi'Phi).
  - {name: analytical, method: analytical}
  # The metaheuristic baseline at Table I's horizons (Nc 5, Np 29), seeded; a modest budget.
  - {name: pso, method: pso, seed: 1, population: 12, iterations: 20}
  # lambda = 1 on every move, Table I's horizons.
  - {name: lambda1, lambda: 1.0}
failure:
  divergence_rad: 1.5707963267948966
  saturation_samples: 20
metrics:
  settle_window_s: 10.0
