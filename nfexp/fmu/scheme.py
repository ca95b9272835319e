"""The sampled force loop's limit (docs/fmu.md "The force loop").

With the controller sampled at T and a rigid constraint, the force obeys
lam_k ~ lam_free - K_F lam_(k-1) with no delay (a pole at z = -K_F) and
lam_k ~ lam_free - K_F lam_(k-2) with one period of delay (z^2 = -K_F, |z| = sqrt(K_F)):
both are marginal at K_F = 1, where lam rings at half (delay 0) or a quarter (delay 1) of the
sampling rate and never decays.
"""
from __future__ import annotations

#: K_F from which a sampled or co-simulated loop is reported as sitting on the limit
MARGINAL_K_F = 0.95


def force_loop_poles(K_F: float, delay: int) -> float:
    """|z| of the sampled force loop's poles: K_F (delay 0) or sqrt(K_F) (delay 1)."""
    return K_F if delay == 0 else K_F ** 0.5


def force_loop_warnings(exp, cosim: bool = False) -> list[str]:
    """Warnings for a sampled (or co-simulated) experiment whose force loop is on the limit."""
    sim = exp.simulation
    if sim.controller != "sampled" and not cosim:
        return []
    kf = exp.controller.gains.K_F
    ff = exp.controller.force_filter
    if ff > 0:   # the force law's filter (docs/model.md): poles of z^(1+d) - b z^d + (1 - b) K_F = 0
        import numpy as np

        T = sim.controller_dt or sim.dt
        b = np.exp(-2.0 * np.pi * ff * T)
        lim = (1.0 + b) / (1.0 - b) if sim.delay == 0 else 1.0 / (1.0 - b)
        if kf < MARGINAL_K_F * lim:
            return []
        poly = np.zeros(sim.delay + 2)            # z^(1+d), z^d, ..., 1
        poly[0] = 1.0
        poly[1] -= b
        poly[-1] += (1.0 - b) * kf
        z = float(np.max(np.abs(np.roots(poly))))
        return [f"controller.gains.K_F = {kf:g}: with controller.force_filter = {ff:g} Hz the sampled force loop "
                f"against a stiff surface has |z| = {z:.3g} (its limit is K_F = {lim:.3g} with delay {sim.delay}); "
                f"use a smaller K_F (docs/model.md: the stability map)"]
    if kf < MARGINAL_K_F:
        return []
    z = force_loop_poles(kf, sim.delay)
    ring = "half" if sim.delay == 0 else "a quarter"
    return [f"controller.gains.K_F = {kf:g}: the sampled force loop has |z| = {z:.3g} "
            f"({'on' if abs(z - 1) < 1e-12 else ('beyond' if z > 1 else 'next to')} the unit circle) with "
            f"delay {sim.delay}; lam rings at {ring} of the sampling rate instead of settling; use K_F < 1 "
            f"(docs/fmu.md: the force-loop table)"]
