name: tune-sampled
description: >
  The headline controller's gains and rates under sampled control at 200 Hz (zero-order hold,
  the force measured just before each update), where the default gains ring (157 % force error).
  Minimise the force error RMS; a trial must end ok and keep the motion error within 5 mrad RMS
  over the last 2 s. Other rates: --set simulation.controller_dt=0.002 (500 Hz) or 0.001 (1 kHz);
  one period of delay between measurement and actuation: --set simulation.delay=1.
base: ../headline.yaml
set:
  - simulation.controller=sampled
  - simulation.controller_dt=0.005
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
trials: 100
startup_trials: 20
seed: 0
