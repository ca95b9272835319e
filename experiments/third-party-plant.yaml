name: third-party-plant
description: >
  The headline-cosim recipe against a plant written elsewhere, in its conventions (a Modelica
  MultiBody arm, say): shoulder angle from the vertical and relative elbow angle in degrees,
  motor torques, the contact force in newtons pulling. The cosim.plant section maps it without
  code: names, angles relative, torques motor, a unit, scale and offset per signal, our arm's
  parameters and initial state into theirs. nfexp cosim with --plant THEIR.fmu runs it (the
  tests build such an FMU, tests/_thirdparty.py); without --plant it co-simulates our own plant
  FMU (the mapping is for a foreign one), and nfexp run ignores the section.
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
disturbances:
  - {type: torque_step, joint: 2, t_start: 4.0, amplitude: 0.3}   # reaches their load.tau inputs as motor torques
simulation: {t_end: 10.0, dt: 0.001, integrator: rk4, controller: sampled, controller_dt: 0.001, delay: 1}
output: {dir: results}
cosim:
  plant:
    variables:
      q1: joint.q1
      q2: joint.q2rel
      dq1: joint.w1
      dq2: joint.w2rel
      lam: contact.Fn
      u1: motor.tau1
      u2: motor.tau2
      tau_d1: load.tau1
      tau_d2: load.tau2
    angles: relative                   # q2 = q1 + q_rel2, dq2 = dq1 + dq_rel2
    torques: motor                     # u1 = tau1 - tau2, u2 = tau2 (tau_d too)
    signals:
      q1: {unit: deg, offset: -90.0}   # from the vertical
      q2: {unit: deg}
      dq1: {unit: deg/s}
      dq2: {unit: deg/s}
      lam: {unit: N, scale: -1.0}      # F = 2 R lam, positive pulling
    parameters:
      {l1: arm.l1, l2: arm.l2, R: arm.R, a1: arm.a1, a2: arm.a2, a3: arm.a3, a4: arm.a4, a5: arm.a5, a6: arm.a6,
       a7: arm.a7, q1_0: arm.q1_start, q2_0: arm.q2rel_start, dq1_0: arm.w1_start, dq2_0: arm.w2rel_start}
