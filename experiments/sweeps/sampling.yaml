name: sampling
description: >
  The force-loop limit of sampled control: the controller sampled with a zero-order hold at
  1000, 500, 200 and 100 Hz against the force gain K_F. With a rigid constraint the sampled force
  loop has a pole at z = -K_F, so K_F >= 1 rings or diverges; lower rates also ring through the
  robust term and the Euler-stepped learning laws.
base: ../headline.yaml
set: [simulation.controller=sampled]
axes:
  - {path: simulation.controller_dt, values: [0.001, 0.002, 0.005, 0.01]}
  - {path: controller.gains.K_F, values: [0.25, 0.5, 0.75, 1.0, 1.25]}
rank: force_err_rms_pct
