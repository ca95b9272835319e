name: regressor
description: >
  The headline set-up with Slotine and Li's regressor law instead of the neuro-fuzzy compensator:
  f_hat = Y a_hat (eq. 2.5, Y derived in docs/model.md), a_hat from zeros, the force-augmented
  learning signal and the headline's robust term. The gains are the best trial (15 of 40) of
  experiments/sweeps/tune-regressor.yaml, the same study and budget as tune-neuro-fuzzy.yaml and
  tune-rbf.yaml (docs/studies.md, "One tuning study per control law"), to 4 significant digits.
seed: 0
plant: {m1: 1.0, m2: 0.8, l1: 0.4, l2: 0.3, b1: 0.2, b2: 0.2, g: 9.81}
constraint: {type: circle, radius: 0.5, elbow: down}
reference:
  path: {start_deg: 30, end_deg: 120, profile: quintic, duration: 8.0}
  force: {value: 10.0, unit: lambda, profile: quintic_ramp, rise_time: 1.0}
controller:
  gains: {K_D: [18.22, 18.22], Lambda: 5.882, K_F: 0.1023}
  compensator: {type: regressor}
  adaptation: {force_gain: 35.56}
  regressor: {Gamma: 872.3, initial: zeros, sigma: 0.0}
  robust: {K_z: 0.02738, W_max: 1.0, eps: 0.01}
disturbances: []
simulation: {t_end: 10.0, dt: 0.001, integrator: rk4, controller: continuous}
output: {dir: results}
