# The default battery of `nfexp disturb`: scenarios x controllers, each a YAML fragment of
# overrides of the base experiment (nested sections, or a list of path=value items as --set takes
# them). A run is the base, then the controller's fragment, then the scenario's (a scenario's list
# of disturbances replaces the base's). Copy this file, edit it, and pass it with --scenarios.
# Times suit the 10 s headline experiment (the move lasts 8 s; metrics: last 2 s, force from 2 s).
description: >
  The headline experiment under torque steps, a sinusoidal torque, torque noise, force-sensor
  noise, a payload, a +-20 % error of the nominal model, a link-length calibration error, and on
  real contact (a compliant one-sided surface, friction, an approach with impact), for
  PD + force control, the exact model, three neuro-fuzzy laws at the headline's gains, the
  force-augmented one at its tuned gains too, and the two competitors (Slotine and Li's regressor
  law, a Gaussian RBF network) at their tuned gains (regressor.yaml, rbf.yaml), each with the
  paper's and the force-augmented signal.
baseline: pd
scenarios:
  none: {}
  torque-step-q1:                    # 0.5 N m on the first generalised force from 4 s
    disturbances: [{type: torque_step, joint: 1, t_start: 4.0, amplitude: 0.5}]
  torque-step-q2:
    disturbances: [{type: torque_step, joint: 2, t_start: 4.0, amplitude: 0.5}]
  torque-sine:                       # 0.3 N m at 1 Hz on joint 1 from 2 s
    disturbances: [{type: torque_sine, joint: 1, t_start: 2.0, amplitude: 0.3, frequency: 1.0}]
  torque-noise:                      # seeded band-limited noise on both generalised forces
    disturbances:
      - {type: torque_noise, joint: 1, rms: 0.2, bandwidth: 20.0}
      - {type: torque_noise, joint: 2, rms: 0.2, bandwidth: 20.0}
  force-noise:                       # noise on the measured force: 5 % of lambda_d
    disturbances: [{type: force_noise, rms: 0.5, unit: lambda, bandwidth: 100.0}]
  payload-30pct:                     # 0.24 kg (+30 % of m2) picked up at the tip at 5 s
    disturbances: [{type: payload, t: 5.0, mass: 0.24}]
  model-plus20:                      # the controller believes every a_i is 20 % larger
    controller: {model: {scale: {a1: 1.2, a2: 1.2, a3: 1.2, a4: 1.2, a5: 1.2, a6: 1.2, a7: 1.2}}}
  model-minus20:                     # ... or 20 % smaller
    controller: {model: {scale: {a1: 0.8, a2: 0.8, a3: 0.8, a4: 0.8, a5: 0.8, a6: 0.8, a7: 0.8}}}
  link-calibration:                  # the controller believes link 1 is 0.42 m (5 % long)
    controller: {model: {l1: 0.42}}
  compliant-1e5:                     # a one-sided compliant surface (k = 1e5 N/m, c = 200 N s/m); the force
    constraint: {contact: compliant, compliant: {stiffness: 1.0e+5, damping: 200.0}}   # ramps from a
    reference: {force: {start_value: 2.0}}    # 2 N/m preload so that the surface carries the arm from t = 0
  friction-0.2:                      # Coulomb friction mu = 0.2 along the (rigid) surface
    constraint: {friction: {mu: 0.2}}
  approach-impact:                   # 5 mm off a compliant surface (k = 1e5, c = 100) at rest: approach at
    constraint: {contact: compliant, compliant: {stiffness: 1.0e+5, damping: 100.0}}   # 20 mm/s, impact,
    simulation: {initial: {gap: 0.005}}      # transfer; the force held at lam_d, the path from 1 s
    reference: {force: {profile: constant}, path: {t_start: 1.0, duration: 7.0}}
controllers:
  pd:                                # PD on s and the force loop, no compensator (eq. 3.5, f_hat = 0)
    controller: {compensator: {type: none}, robust: {K_z: 0.0}}
  exact:                             # computed torque with the controller's nominal model (eq. 3.4)
    controller: {compensator: {type: exact}, robust: {K_z: 0.0}}
  nf-paper:                          # the paper's online law (eqs. 4.8-4.9), zero initial weights
    controller: {compensator: {type: neuro_fuzzy, initial_weights: zeros}, adaptation: {force_gain: 0.0}}
  nf-pretrained:                     # the paper's law from a rule base fitted offline to the nominal g_k
    controller: {compensator: {type: neuro_fuzzy, initial_weights: fit}, adaptation: {force_gain: 0.0}}
  nf-force:                          # the force-augmented law (gamma = 30, the headline's)
    controller: {compensator: {type: neuro_fuzzy, initial_weights: zeros}, adaptation: {force_gain: 30.0}}
  nf-force-tuned:                    # ... at the best gains of experiments/sweeps/tune-neuro-fuzzy.yaml (trial 26
    controller:                      # of 40, issue 19's per-law study; headline.yaml keeps the paper's set-up)
      compensator: {type: neuro_fuzzy, initial_weights: zeros}
      gains: {K_D: [6.714, 6.714], Lambda: 2.798, K_F: 1.029}
      adaptation: {F_W: 59.99, force_gain: 27.39}
      robust: {K_z: 0.06641}
  # The competitors at their tuned gains, those of experiments/regressor.yaml and rbf.yaml (the best
  # trials of tune-regressor.yaml and tune-rbf.yaml; tests/test_studies_disturb.py checks they agree),
  # the plain variant with the paper's signal (force_gain 0) at the same gains.
  regressor:                         # Slotine-Li, f_hat = Y a_hat, a_hat from zeros, the paper's signal
    controller:
      compensator: {type: regressor}
      gains: {K_D: [18.22, 18.22], Lambda: 5.882, K_F: 0.1023}
      regressor: {Gamma: 872.3, initial: zeros}
      adaptation: {force_gain: 0.0}
      robust: {K_z: 0.02738}
  regressor-force:                   # ... with the force-augmented signal: experiments/regressor.yaml
    controller:
      compensator: {type: regressor}
      gains: {K_D: [18.22, 18.22], Lambda: 5.882, K_F: 0.1023}
      regressor: {Gamma: 872.3, initial: zeros}
      adaptation: {force_gain: 35.56}
      robust: {K_z: 0.02738}
  rbf:                               # Gaussian RBF network on the subsystems' grids, centres and widths held
    controller:
      compensator: {type: rbf, initial_weights: zeros}
      gains: {K_D: [7.909, 7.909], Lambda: 5.204, K_F: 1.270}
      adaptation: {F_W: 51.04, force_gain: 0.0}
      robust: {K_z: 0.01303}
  rbf-force:                         # ... with the force-augmented signal: experiments/rbf.yaml
    controller:
      compensator: {type: rbf, initial_weights: zeros}
      gains: {K_D: [7.909, 7.909], Lambda: 5.204, K_F: 1.270}
      adaptation: {F_W: 51.04, force_gain: 52.39}
      robust: {K_z: 0.01303}
