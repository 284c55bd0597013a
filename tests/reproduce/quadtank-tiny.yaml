# tsmpc-reproduce's robustness section for the quadruple tank on a test budget
# (tests/reproduce/test_reproduce.cpp): two manual tunings, +-10 % on outlet a1, the P- scenario.
name: quadtank-tiny
base: ../../deploy/config/quadtank-min-phase.yaml
seed: 3
samples: 2
factors:
  plant.scale.a1: {range: [0.9, 1.1]}
tunings:
  - {name: lambda1, lambda: 1.0, nc: 3, np: 30}
  - {name: lambda10, lambda: 10.0, nc: 3, np: 30}
failure:
  divergence_rad: 2.0   # V, the outputs' unit
  saturation_samples: 20
metrics:
  settle_window_s: 300.0
