name: contact-approach
description: >
  The headline controller on a real surface (issue 18 §2): a compliant one-sided contact
  (k = 1e5 N/m, c = 100 N s/m), the arm starting at rest 5 mm off it, an approach at 20 mm/s under
  radial position control, contact detected from the measured force, a bumpless transfer to the
  hybrid law, then the headline's path (from 1 s) and force (held at lam_d from the transfer on).
seed: 0
plant: {m1: 1.0, m2: 0.8, l1: 0.4, l2: 0.3, b1: 0.2, b2: 0.2, g: 9.81}
constraint:
  type: circle
  radius: 0.5
  elbow: down
  contact: compliant
  compliant: {law: linear, stiffness: 1.0e+5, damping: 100.0}
reference:
  path: {start_deg: 30, end_deg: 120, profile: quintic, t_start: 1.0, duration: 7.0}
  force: {value: 10.0, unit: lambda, profile: constant}
controller:
  gains: {K_D: [20.0, 20.0], Lambda: 5.0, K_F: 1.0}
  compensator: {type: neuro_fuzzy, initial_weights: zeros}
  adaptation: {F_W: 20.0, F_c: 1.5, F_r: 0.08, k: 0.01, force_gain: 30.0}
  robust: {K_z: 0.05, W_max: 1.0, eps: 0.01}
  approach: {speed: 0.02, stiffness: 2000.0, damping: 60.0, threshold: 1.0, debounce: 0.003, blend: 0.05}
disturbances: []
simulation:
  t_end: 10.0
  dt: 0.001
  integrator: rk4
  controller: continuous
  initial: {gap: 0.005}
output: {dir: results}
