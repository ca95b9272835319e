name: paper-pretrained
description: >
  The paper's gains, with the rule base pretrained offline (initial_weights: fit): ridge
  least squares of each subsystem's conclusions to the nominal g_k, as MATLAB's anfis would
  initialise it; centres and widths start on their grid and all three still adapt online.
seed: 0
plant: {m1: 1.0, m2: 0.8, l1: 0.4, l2: 0.3, b1: 0.2, b2: 0.2, g: 9.81}
constraint: {type: circle, radius: 0.5, elbow: down}
reference:
  path: {start_deg: 30, end_deg: 120, profile: quintic, duration: 8.0}
  force: {value: 10.0, unit: lambda, profile: quintic_ramp, rise_time: 1.0}
controller:
  gains: {K_D: [1.0, 1.0], Lambda: 1.0, K_F: 1.0}
  compensator: {type: neuro_fuzzy, initial_weights: fit}
  adaptation: {F_W: 0.05, F_c: 1.5, F_r: 0.08, k: 0.01, force_gain: 0.0}
  robust: {K_z: 0.05, W_max: 1.0, eps: 0.01}
disturbances: []
simulation: {t_end: 10.0, dt: 0.001, integrator: rk4, controller: continuous}
output: {dir: results}
