"""The models, each a set of compiled per-step functions on scalars and flat arrays.

* :mod:`.geometry`     - kinematics and the holonomic constraint (eqs. 2.1-2.4, 2.7);
* :mod:`.lumped`       - the lumped parameters a1..a7 of the physical data and a payload (eq. 2.5), their
  checks; plain Python, no kernel (the config schema validates with it);
* :mod:`.arm`          - the two-link arm's dynamics terms and the split g1..g6 of f (eqs. 2.5, 3.7);
* :mod:`.plant`        - the constrained plant: KKT solve with Baumgarte stabilisation, RK4 step;
* :mod:`.reference`    - the desired tip motion and contact force (the controller's references);
* :mod:`.fuzzy`        - zero-order Sugeno subsystems with Gaussian premises (eqs. 4.1-4.6);
* :mod:`.controller`   - the hybrid position/force controller (eqs. 3.1, 3.5, 4.6-4.10);
* :mod:`.disturbances` - disturbance torques, force-sensor noise, noise streams.

Models import only :mod:`nfexp.layout` and :mod:`nfexp.jit` (and each other, downwards; :mod:`.lumped`
imports nothing); the C
FMU sources in ``fmu/`` mirror the controller and plant functions one to one.
"""
