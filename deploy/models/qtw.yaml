# The quad-tilt-wing's attitude in VTOL mode (paper eq. 23; docs/models.md): the vehicle the
# built-in model in common/control describes, as a model file. The premise bounds are the default
# scenario's: the state bounds of deploy/config/paper-step.yaml keep phi_dot and psi_dot in them.
name: qtw
states:
  - {name: phi, unit: rad, min: -1.5707963267948966, max: 1.5707963267948966}
  - {name: phi_dot, unit: rad/s, min: -1, max: 1}
  - {name: theta, unit: rad, min: -1.5707963267948966, max: 1.5707963267948966}
  - {name: theta_dot, unit: rad/s, min: -3, max: 3}
  - {name: psi, unit: rad, min: -3.14, max: 3.14}
  - {name: psi_dot, unit: rad/s, min: -1, max: 1}
inputs: [{name: tau_phi, unit: N m}, {name: tau_theta, unit: N m}, {name: tau_psi, unit: N m}]
outputs: [{name: phi, unit: rad, expr: "phi"}, {name: theta, unit: rad, expr: "theta"}, {name: psi, unit: rad, expr: "psi"}]
# Inertias in kg m^2. k (N s^2), l (m) and lambda_tr (m) appear in no equation here: they serve
# only the rotor mixer of eq. 24, a diagnostic (a parameter no expression names is allowed).
parameters: {Ixx: 0.03504, Iyy: 0.02011, Izz: 0.05504, k: 5.0e-6, l: 0.2, lambda_tr: 0.1}
dynamics:
  phi: "phi_dot"
  phi_dot: "tau_phi/Ixx + (Iyy - Izz)/Ixx*theta_dot*psi_dot"
  theta: "theta_dot"
  theta_dot: "tau_theta/Iyy + (Izz - Ixx)/Iyy*phi_dot*psi_dot"
  psi: "psi_dot"
  psi_dot: "tau_psi/Izz + (Ixx - Iyy)/Izz*phi_dot*theta_dot"
premises:
  - {name: theta1, expr: "phi_dot", min: -1, max: 1}
  - {name: theta2, expr: "psi_dot", min: -1, max: 1}
quasi_lpv:
  A:
    - ["0", "1", "0", "0", "0", "0"]
    - ["0", "0", "0", "(Iyy - Izz)/Ixx*theta2", "0", "0"]
    - ["0", "0", "0", "1", "0", "0"]
    - ["0", "0", "0", "0", "0", "(Izz - Ixx)/Iyy*theta1"]
    - ["0", "0", "0", "0", "0", "1"]
    - ["0", "0", "0", "(Ixx - Iyy)/Izz*theta1", "0", "0"]
  B:
    - ["0", "0", "0"]
    - ["1/Ixx", "0", "0"]
    - ["0", "0", "0"]
    - ["0", "1/Iyy", "0"]
    - ["0", "0", "0"]
    - ["0", "0", "1/Izz"]
