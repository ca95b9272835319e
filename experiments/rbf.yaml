name: rbf
description: >
  The headline set-up with a Gaussian RBF network instead of the neuro-fuzzy compensator: the
  same subsystems, inputs and 3 x 3 grids (the neuro-fuzzy code's Gaussian basis), centres and
  widths held, the weights adapted with the headline's e-modification k and the force-augmented
  learning signal; unnormalised (compensator.normalise: false). The gains and the rate F_W are
  the best trial (34 of 40) of experiments/sweeps/tune-rbf.yaml, the same study and budget as
  tune-neuro-fuzzy.yaml and tune-regressor.yaml (docs/studies.md), to 4 significant digits.
seed: 0
plant: {m1: 1.0, m2: 0.8, l1: 0.4, l2: 0.3, b1: 0.2, b2: 0.2, g: 9.81}
constraint: {type: circle, radius: 0.5, elbow: down}
reference:
  path: {start_deg: 30, end_deg: 120, profile: quintic, duration: 8.0}
  force: {value: 10.0, unit: lambda, profile: quintic_ramp, rise_time: 1.0}
controller:
  gains: {K_D: [7.909, 7.909], Lambda: 5.204, K_F: 1.270}
  compensator: {type: rbf, normalise: false, initial_weights: zeros}
  adaptation: {F_W: 51.04, k: 0.01, force_gain: 52.39}
  robust: {K_z: 0.01303, W_max: 1.0, eps: 0.01}
disturbances: []
simulation: {t_end: 10.0, dt: 0.001, integrator: rk4, controller: continuous}
output: {dir: results}
