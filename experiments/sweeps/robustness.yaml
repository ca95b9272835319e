name: robustness
description: >
  Robustness of the headline controller to plant-parameter mismatch: the controller's nominal
  model is pinned to the nominal arm (m1 = 1.0 kg, m2 = 0.8 kg, b = 0.2 N m s, no payload,
  I = m l^2 / 12) while the plant's masses, friction and a tip payload are drawn at random
  (seeded): m1, m2 within +-20 %, b1, b2 log-uniform within a factor 2, payload up to 0.24 kg.
base: ../headline.yaml
set:
  - controller.model.m1=1.0
  - controller.model.m2=0.8
  - controller.model.I1=0.013333333333333334
  - controller.model.I2=0.006
  - controller.model.b1=0.2
  - controller.model.b2=0.2
  - controller.model.payload=0.0
axes:
  - type: random
    n: 32
    seed: 2026
    params:
      - {path: plant.m1, low: 0.8, high: 1.2}
      - {path: plant.m2, low: 0.64, high: 0.96}
      - {path: plant.b1, low: 0.1, high: 0.4, scale: log}
      - {path: plant.b2, low: 0.1, high: 0.4, scale: log}
      - {path: plant.payload, low: 0.0, high: 0.24}
rank: tip_err_rms_last
