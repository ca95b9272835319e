name: baseline-pd
description: >
  Baseline: the headline gains with no compensator (PD on s plus the force loop, eq. 3.5 with
  f_hat = 0 and no robust term).
seed: 0
plant: {m1: 1.0, m2: 0.8, l1: 0.4, l2: 0.3, b1: 0.2, b2: 0.2, g: 9.81}
constraint: {type: circle, radius: 0.5, elbow: down}
reference:
  path: {start_deg: 30, end_deg: 120, profile: quintic, duration: 8.0}
  force: {value: 10.0, unit: lambda, profile: quintic_ramp, rise_time: 1.0}
controller:
  gains: {K_D: [20.0, 20.0], Lambda: 5.0, K_F: 1.0}
  compensator: {type: none}
  robust: {K_z: 0.0}
disturbances: []
simulation: {t_end: 10.0, dt: 0.001, integrator: rk4, controller: continuous}
output: {dir: results}
