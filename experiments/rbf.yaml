name: rbf
description: >
  The headline set-up with a Gaussian RBF network instead of the neuro-fuzzy compensator: the
  same subsystems, inputs and 3 x 3 grids (the neuro-fuzzy code's Gaussian basis), centres and
  widths held, the weights adapted with the headline's rate F_W, e-modification k and
  force-augmented learning signal; unnormalised (compensator.normalise: false).
seed: 0
plant: {m1: 1.0, m2: 0.8, l1: 0.4, l2: 0.3, b1: 0.2, b2: 0.2, g: 9.81}
constraint: {type: circle, radius: 0.5, elbow: down}
reference:
  path: {start_deg: 30, end_deg: 120, profile: quintic, duration: 8.0}
  force: {value: 10.0, unit: lambda, profile: quintic_ramp, rise_time: 1.0}
controller:
  gains: {K_D: [20.0, 20.0], Lambda: 5.0, K_F: 1.0}
  compensator: {type: rbf, normalise: false, initial_weights: zeros}
  adaptation: {F_W: 20.0, k: 0.01, force_gain: 30.0}
  robust: {K_z: 0.05, W_max: 1.0, eps: 0.01}
disturbances: []
simulation: {t_end: 10.0, dt: 0.001, integrator: rk4, controller: continuous}
output: {dir: results}
