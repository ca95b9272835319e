"""The stability map of the sampled force loop against a compliant surface (issue 18 §3).

For an experiment (the headline's gains by default), a contact stiffness k, a delay and a force
filter, two answers to "up to which K_F is the loop stable?":

* :func:`predicted_limit` - the linearised discrete-time model of :mod:`nfexp.models.forceloop`
  (the derivation is in docs/model.md);
* :func:`measured_limit` - by simulation: bisection in K_F on :func:`verdict`, which runs the
  sampled loop for 1 s and says whether it stayed in contact with a bounded force ripple.

The map's runs (:func:`map_sets`): the headline recipe with the exact compensator and no robust
term (so that the loop is the one the model describes: the learning and the relay-like robust term
are not in it), the force ramped in 0.2 s, a small broadband force-sensor noise (0.01 N/m RMS,
400 Hz) that excites every mode, the contact damping c = sqrt(0.4 k) (about half of critical for the
0.37 kg the arm weighs along the normal) and N = ceil(sqrt(k / 0.4) dt / 0.6) sub-steps.
"""
from __future__ import annotations

import math

import numpy as np

#: the verdict's windows (s): the force deviation's RMS over the second may grow at most by GROWTH
EARLY, LATE, T_END, GROWTH = (0.5, 0.75), (0.75, 1.0), 1.0, 1.5


def damping(k: float) -> float:
    """The map's contact damping c = sqrt(0.4 k) (N s/m)."""
    return math.sqrt(0.4 * k)


def substeps(k: float, dt: float = 1e-3) -> int:
    """The map's RK4 sub-steps: sqrt(k / 0.4) dt / N <= 0.6."""
    return max(1, math.ceil(math.sqrt(k / 0.4) * dt / 0.6))


def map_sets(k: float, K_F: float, delay: int, force_filter: float = 0.0, controller_dt: float = 1e-3,
             delay_compensation: str = "none") -> list[str]:
    """The --set overrides of one run of the map (on experiments/headline.yaml)."""
    return ["reference.force.profile=constant", f"simulation.t_end={T_END}", "simulation.controller=sampled",
            f"simulation.controller_dt={controller_dt}", f"simulation.delay={delay}",
            "controller.compensator.type=exact", "controller.robust.K_z=0",
            "disturbances=[{type: force_noise, rms: 0.01, bandwidth: 400}]",
            "constraint.contact=compliant", f"constraint.compliant.stiffness={k}",
            f"constraint.compliant.damping={damping(k):.6g}", f"constraint.compliant.substeps={substeps(k)}",
            f"controller.gains.K_F={K_F}", f"controller.force_filter={force_filter}",
            f"controller.delay_compensation={delay_compensation}"]


def experiment(path, sets):
    from ..prepare import resolve
    from ..config import load_experiment
    return resolve(load_experiment(path, sets=sets))


def predicted_limit(exp, K_max: float = 10.0) -> float:
    """The linearised model's K_F limit for the (resolved) experiment, at the start of its path."""
    from ..models.forceloop import arm_contact_model, stability_limit
    from ..models.geometry import elbow_geometry

    p, c, cm = exp.plant, exp.constraint, exp.constraint.compliant
    elbow = 1.0 if c.elbow == "down" else -1.0
    d, _, _, off = elbow_geometry(p.l1, p.l2, c.radius, elbow)
    q1 = exp.reference.path.phi0 + off
    g = exp.controller.gains
    A, B, C, _ = arm_contact_model(p.lumped(), p.l1, p.l2, q1, q1 - d, g.K_D, g.Lambda, cm.stiffness, cm.damping,
                                   c.radius)
    s = exp.simulation
    return stability_limit(K_max=K_max, A=A, B=B, C=C, T=s.controller_dt or s.dt, delay=s.delay,
                           sensor_bandwidth=c.sensor_bandwidth, force_filter=exp.controller.force_filter)


def verdict(exp) -> tuple[bool, dict]:
    """Run the sampled loop and say whether it was stable: it ran to the end, never lost contact after
    the early window's start, and the RMS of lam - lam_d over the late window is at most GROWTH times
    the early one's.  Returns (stable, the numbers)."""
    import pandas as pd

    from ..sim.engine import run_in_memory

    s, sig, _ = run_in_memory(exp)
    df = pd.DataFrame(sig, columns=s.columns)
    t = df.t.to_numpy()
    dev = (df.lam - df.lam_d).to_numpy()
    after = t >= EARLY[0]
    losses = int(np.sum((df.contact.to_numpy()[:-1] > 0.5) & (df.contact.to_numpy()[1:] < 0.5) & after[1:]))

    def rms(w):
        m = (t >= w[0]) & (t < w[1])
        return float(np.sqrt(np.mean(dev[m] ** 2))) if m.sum() > 10 else math.inf

    a1, a2 = rms(EARLY), rms(LATE)
    ok = s.status == "ok" and losses == 0 and a2 <= GROWTH * a1
    return ok, {"status": s.status, "losses": losses, "rms_early": a1, "rms_late": a2}


def measured_limit(path, k: float, delay: int, force_filter: float = 0.0, lo: float = 0.0, hi: float = 2.0,
                   tol: float = 0.02, delay_compensation: str = "none") -> float:
    """The K_F limit found by simulation in [lo, hi] (bisection on :func:`verdict` to tol relative;
    hi when the loop is stable at hi, lo when it is unstable at lo > 0)."""
    def stable(kf):
        return verdict(experiment(path, map_sets(k, kf, delay, force_filter,
                                                 delay_compensation=delay_compensation)))[0]

    if stable(hi):
        return hi
    if lo > 0 and not stable(lo):
        return lo
    while hi - lo > tol * hi:
        mid = 0.5 * (lo + hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
