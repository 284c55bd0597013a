# The default-scenario campaign of the tests and bench/campaign_bench: inertia mismatch, gust and
# sensor noise on the paper step, one manual tuning (lambda = 1, Table I horizons).
#   build/bin/tsmpc-campaign run tests/campaign/default-campaign.yaml --out campaign.db
name: default
base: perturbed-step.yaml
seed: 1
sampling: lhs
samples: 1000
factors:
  plant.scale.Ixx: {range: [0.7, 1.3]}
  plant.scale.Iyy: {range: [0.7, 1.3]}
  plant.scale.Izz: {range: [0.7, 1.3]}
  disturbances[0].sigma: {range: [0.5, 2.0]}    # multiplier of the base gust's sigma
  sensors.noise_sigma: {range: [0.5, 2.0]}      # multiplier of the base noise
tunings:
  - {name: manual, lambda: 1.0}
