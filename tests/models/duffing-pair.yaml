# Two Duffing oscillators (nonlinear springs and dampers) coupled by a linear spring, in sector
# form: the tests' plant with 16 vertices (4 states, 2 inputs, 2 outputs, 4 premises), one worker
# per vertex in a distributed run.
# m qi'' = -(k + k3 qi^2) qi - (c + c3 wi^2) wi - kc (qi - qj) + fi:
# z1 = q1^2, z3 = q2^2 in [0, 1]; z2 = w1^2, z4 = w2^2 in [0, 4].
name: duffing-pair
states:
  - {name: q1, unit: m, min: -1, max: 1}
  - {name: w1, unit: m/s, min: -2, max: 2}
  - {name: q2, unit: m, min: -1, max: 1}
  - {name: w2, unit: m/s, min: -2, max: 2}
inputs: [{name: f1, unit: N}, {name: f2, unit: N}]
outputs: [{name: position1, unit: m, expr: "q1"}, {name: position2, unit: m, expr: "q2"}]
parameters: {m: 1.0, k: 1.0, k3: 2.0, c: 0.5, c3: 0.1, kc: 0.3}
dynamics:
  q1: "w1"
  w1: "(-k*q1 - k3*q1^3 - c*w1 - c3*w1^3 - kc*(q1 - q2) + f1)/m"
  q2: "w2"
  w2: "(-k*q2 - k3*q2^3 - c*w2 - c3*w2^3 - kc*(q2 - q1) + f2)/m"
premises:
  - {name: z1, expr: "q1^2", min: 0, max: 1}
  - {name: z2, expr: "w1^2", min: 0, max: 4}
  - {name: z3, expr: "q2^2", min: 0, max: 1}
  - {name: z4, expr: "w2^2", min: 0, max: 4}
quasi_lpv:
  A: [["0", "1", "0", "0"],
      ["-(k + kc + k3*z1)/m", "-(c + c3*z2)/m", "kc/m", "0"],
      ["0", "0", "0", "1"],
      ["kc/m", "0", "-(k + kc + k3*z3)/m", "-(c + c3*z4)/m"]]
  B: [["0", "0"], ["1/m", "0"], ["0", "0"], ["0", "1/m"]]
