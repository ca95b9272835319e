name: tune-neuro-fuzzy
description: >
  Issue 19's fair tuning of the neuro-fuzzy law (base ../headline.yaml): the same budget, search space,
  objective and constraint as tune-neuro-fuzzy.yaml, tune-regressor.yaml and tune-rbf.yaml,
  which differ only in the law's own adaptation rate (F_W for the neuro-fuzzy and RBF laws,
  Gamma for the regressor law). Minimise the force error RMS; a trial must end ok and keep the
  motion error within 5 mrad RMS over the last 2 s. 40 trials, the first 10 random.
base: ../headline.yaml
params:
  - {path: controller.gains.K_F, low: 0.02, high: 1.5, scale: log}
  - {path: controller.adaptation.force_gain, low: 0.0, high: 60.0}
  - name: K_D
    path:
      - controller.gains.K_D[0]
      - controller.gains.K_D[1]
    low: 5.0
    high: 60.0
    scale: log
  - {path: controller.gains.Lambda, low: 1.0, high: 20.0, scale: log}
  - {path: controller.adaptation.F_W, low: 1.0, high: 60.0, scale: log}
  - {path: controller.robust.K_z, low: 0.0, high: 0.1}
objective: {force_err_rms_pct: 1.0}
require_ok: true
limits: {e_rms_last: 0.005}
trials: 40
startup_trials: 10
seed: 0
