name: headline-cosim
description: >
  The headline recipe as a co-simulation: the controller sampled at 1 kHz with one period of
  computational delay (simulation.delay: 1; its FMU computes u in doStep and holds it, which is
  what any master, Jacobi (libcosim, Ecos) or Gauss-Seidel, then gives). The delay turns the
  force loop's pole z = -K_F into z^2 = -K_F, |z| = sqrt(K_F), so K_F = 1 rings at a quarter of
  the sampling rate; the force gain is chosen for the delayed loop: K_F = 0.7 (|z| = 0.84).
seed: 0
plant: {m1: 1.0, m2: 0.8, l1: 0.4, l2: 0.3, b1: 0.2, b2: 0.2, g: 9.81}
constraint: {type: circle, radius: 0.5, elbow: down}
reference:
  path: {start_deg: 30, end_deg: 120, profile: quintic, duration: 8.0}
  force: {value: 10.0, unit: lambda, profile: quintic_ramp, rise_time: 1.0}
controller:
  gains: {K_D: [20.0, 20.0], Lambda: 5.0, K_F: 0.7}
  compensator: {type: neuro_fuzzy, initial_weights: zeros}
  adaptation: {F_W: 20.0, F_c: 1.5, F_r: 0.08, k: 0.01, force_gain: 30.0}
  robust: {K_z: 0.05, W_max: 1.0, eps: 0.01}
disturbances: []
simulation: {t_end: 10.0, dt: 0.001, integrator: rk4, controller: sampled, controller_dt: 0.001, delay: 1}
output: {dir: results}
