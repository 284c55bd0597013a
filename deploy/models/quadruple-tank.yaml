# The quadruple-tank process (K. H. Johansson, IEEE TCST 8(3), 2000, eq. 1 and Tables I-II;
# docs/models.md), at the minimum-phase operating point P- (k1, k2, gamma1, gamma2 of Table II;
# for P+ set k1 = 3.14, k2 = 3.29, gamma1 = 0.43, gamma2 = 0.34).
#
# Levels h in cm between h_min = 1 and the tanks' 20 cm height (Bequette). h_min is ours: the
# premises sqrt(2 g / h) grow without bound as h -> 0, so the sector needs h_min > 0, and every
# centimetre lower widens it (the local models drift apart); 1 cm stays below P-'s upper tanks
# (1.4 and 1.8 cm) with room for a transient to dip, at a sector ratio of sqrt(20) = 4.5.
name: quadruple-tank
states:
  - {name: h1, unit: cm, min: 1, max: 20}
  - {name: h2, unit: cm, min: 1, max: 20}
  - {name: h3, unit: cm, min: 1, max: 20}
  - {name: h4, unit: cm, min: 1, max: 20}
inputs: [{name: v1, unit: V}, {name: v2, unit: V}]
outputs: [{name: y1, unit: V, expr: "kc*h1"}, {name: y2, unit: V, expr: "kc*h2"}]
parameters:
  A1: 28        # tank cross-sections, cm^2
  A2: 32
  A3: 28
  A4: 32
  a1: 0.071     # outlet cross-sections, cm^2
  a2: 0.057
  a3: 0.071
  a4: 0.057
  kc: 0.5       # level sensors, V/cm
  g: 981        # cm/s^2
  k1: 3.33      # pump gains, cm^3/(V s)
  k2: 3.35
  gamma1: 0.7   # valve splits: pump 1 to tank 1 (the rest to tank 4), pump 2 to tank 2 (the rest to 3)
  gamma2: 0.6
dynamics:
  h1: "-a1/A1*sqrt(2*g*h1) + a3/A1*sqrt(2*g*h3) + gamma1*k1/A1*v1"
  h2: "-a2/A2*sqrt(2*g*h2) + a4/A2*sqrt(2*g*h4) + gamma2*k2/A2*v2"
  h3: "-a3/A3*sqrt(2*g*h3) + (1 - gamma2)*k2/A3*v2"
  h4: "-a4/A4*sqrt(2*g*h4) + (1 - gamma1)*k1/A4*v1"
# sqrt(2 g h) = sqrt(2 g / h) h; over h in [1, 20] each z lies in [sqrt(1962/20), sqrt(1962)]
# = [9.90454, 44.29447], written here rounded outwards.
premises:
  - {name: z1, expr: "sqrt(2*g/h1)", min: 9.9045, max: 44.2945}
  - {name: z2, expr: "sqrt(2*g/h2)", min: 9.9045, max: 44.2945}
  - {name: z3, expr: "sqrt(2*g/h3)", min: 9.9045, max: 44.2945}
  - {name: z4, expr: "sqrt(2*g/h4)", min: 9.9045, max: 44.2945}
quasi_lpv:
  A:
    - ["-a1/A1*z1", "0", "a3/A1*z3", "0"]
    - ["0", "-a2/A2*z2", "0", "a4/A2*z4"]
    - ["0", "0", "-a3/A3*z3", "0"]
    - ["0", "0", "0", "-a4/A4*z4"]
  B:
    - ["gamma1*k1/A1", "0"]
    - ["0", "gamma2*k2/A2"]
    - ["0", "(1 - gamma2)*k2/A3"]
    - ["(1 - gamma1)*k1/A4", "0"]
