name: adaptation
description: >
  The learning rates of the headline controller: the conclusion, centre and width gains F_W,
  F_c, F_r of eqs. 4.8-4.9 and the force-augmented gain gamma (force_gain; 0 = the paper's law).
base: ../headline.yaml
axes:
  - {path: controller.adaptation.F_W, values: "logspace(0.5, 1.5, 3)"}
  - {path: controller.adaptation.F_c, values: [0.5, 1.5, 5.0]}
  - {path: controller.adaptation.F_r, values: [0.02, 0.08, 0.3]}
  - {path: controller.adaptation.force_gain, values: [0.0, 10.0, 30.0]}
rank: force_err_rms_pct
