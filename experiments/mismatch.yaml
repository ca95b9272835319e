name: mismatch
description: >
  The headline controller with a wrong model of the arm: the plant carries a 0.24 kg tool at
  the tip; the controller believes link 1 is 5 % longer (0.42 m instead of 0.40 m) and the tool
  20 % lighter (0.192 kg). Its inverse kinematics, its constraint Jacobian (force law) and its
  nominal g_k use the belief; the rule base starts from zero and learns online.
seed: 0
plant: {m1: 1.0, m2: 0.8, l1: 0.4, l2: 0.3, b1: 0.2, b2: 0.2, g: 9.81, payload: 0.24}
constraint: {type: circle, radius: 0.5, elbow: down}
reference:
  path: {start_deg: 30, end_deg: 120, profile: quintic, duration: 8.0}
  force: {value: 10.0, unit: lambda, profile: quintic_ramp, rise_time: 1.0}
controller:
  model: {l1: 0.42, payload: 0.192}
  gains: {K_D: [20.0, 20.0], Lambda: 5.0, K_F: 1.0}
  compensator: {type: neuro_fuzzy, initial_weights: zeros}
  adaptation: {F_W: 20.0, F_c: 1.5, F_r: 0.08, k: 0.01, force_gain: 30.0}
  robust: {K_z: 0.05, W_max: 1.0, eps: 0.01}
disturbances: []
simulation: {t_end: 10.0, dt: 0.001, integrator: rk4, controller: continuous}
output: {dir: results}
