name: sampled-200hz-predictor
description: >
  The headline recipe sampled at 200 Hz with one period of delay between measurement and actuation,
  with the delay-compensated law (controller.delay_compensation: predictor: the law reads q, dq and
  lam predicted one period ahead by its nominal model under the control it holds) and the gains a
  100-trial tuning study (experiments/sweeps/tune-sampled.yaml with simulation.delay=1 and the
  predictor on) found, rounded. Without the predictor the best the same study found is 2.9 % force
  error RMS (docs/studies.md); with it the delayed loop reaches what the undelayed one does (docs/model.md).
seed: 0
plant: {m1: 1.0, m2: 0.8, l1: 0.4, l2: 0.3, b1: 0.2, b2: 0.2, g: 9.81}
constraint: {type: circle, radius: 0.5, elbow: down}
reference:
  path: {start_deg: 30, end_deg: 120, profile: quintic, duration: 8.0}
  force: {value: 10.0, unit: lambda, profile: quintic_ramp, rise_time: 1.0}
controller:
  gains: {K_D: [14.0, 14.0], Lambda: 1.14, K_F: 0.0437}
  compensator: {type: neuro_fuzzy, initial_weights: zeros}
  adaptation: {F_W: 9.22, F_c: 1.5, F_r: 0.08, k: 0.01, force_gain: 13.3}
  robust: {K_z: 0.0041, W_max: 1.0, eps: 0.01}
  delay_compensation: predictor
disturbances: []
simulation: {t_end: 10.0, dt: 0.001, integrator: rk4, controller: sampled, controller_dt: 0.005, delay: 1}
output: {dir: results}
