# A Duffing oscillator with a nonlinear spring and a nonlinear damper, in sector form: the tests'
# plant of other sizes than the quad-tilt-wing's (2 states, 1 input, 1 output, 2 premises, 4 vertices).
# m q'' = -(k + k3 q^2) q - (c + c3 w^2) w + f: z1 = q^2 in [0, 1], z2 = w^2 in [0, 4].
name: duffing2
states:
  - {name: q, unit: m, min: -1, max: 1}
  - {name: w, unit: m/s, min: -2, max: 2}
inputs: [{name: f, unit: N}]
outputs: [{name: position, unit: m, expr: "q"}]
parameters: {m: 1.0, k: 1.0, k3: 2.0, c: 0.5, c3: 0.1}
dynamics:
  q: "w"
  w: "(-k*q - k3*q^3 - c*w - c3*w^3 + f)/m"
premises:
  - {name: z1, expr: "q^2", min: 0, max: 1}
  - {name: z2, expr: "w^2", min: 0, max: 4}
quasi_lpv:
  A: [["0", "1"], ["-(k + k3*z1)/m", "-(c + c3*z2)/m"]]
  B: [["0"], ["1/m"]]
