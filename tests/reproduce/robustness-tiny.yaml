# tsmpc-reproduce's robustness section on a test budget (tests/reproduce/test_reproduce.cpp): two
# manual tunings, +-20 % roll inertia, the default scenario.
name: robustness-tiny
base: ../../deploy/config/paper-step.yaml
seed: 5
samples: 3
factors:
  plant.scale.Ixx: {range: [0.8, 1.2]}
tunings:
  - {name: lambda1, lambda: 1.0}
  - {name: lambda01, lambda: 0.1}
