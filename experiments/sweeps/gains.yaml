name: gains
description: >
  The headline controller's PD gain K_D (both joints) against Lambda of s = de + Lambda e
  (eq. 3.1): motion and force errors, and the effort they cost.
base: ../headline.yaml
axes:
  - name: K_D
    path:
      - controller.gains.K_D[0]
      - controller.gains.K_D[1]
    values: [5.0, 10.0, 20.0, 40.0]
  - path: controller.gains.Lambda
    values: [1.0, 2.0, 5.0, 10.0]
rank: e_rms_last
