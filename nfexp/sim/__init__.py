"""Simulating a resolved experiment: the loops (:mod:`.loops`, :mod:`.ivp`) and the driver :func:`simulate`."""
from __future__ import annotations

import time

import numpy as np

from ..build.pack import Packed, pack
from ..layout import NF as NFC, SG_N, rulebase_names, signal_names
from .ivp import run_solve_ivp
from .loops import STATUS_OK, run_continuous, run_sampled, workspace
from .result import SimResult

__all__ = ["SimResult", "simulate"]


def simulate(exp, packed: Packed | None = None) -> SimResult:
    """Simulate a *resolved* experiment in memory; returns :class:`SimResult`."""
    import pandas as pd

    pk = packed if packed is not None else pack(exp)
    sim, out = exp.simulation, exp.output
    ctl, pl, di = pk.controller, pk.plant, pk.disturbances
    n_sub = ctl.n_sub
    log = np.full((pk.n_steps // out.every + 1, SG_N + 2 * n_sub), np.nan)
    rb = np.full((pk.n_steps // out.rulebase_every + 1, 1 + ctl.z0.shape[0]), np.nan)
    x0 = np.concatenate([pl.xp0, ctl.z0])
    blocks = (ctl.P, ctl.NF, pl.P, pl.SEG, di.DIST, di.NOISE, di.noise_dt)
    if sim.integrator == "solve_ivp":
        t0 = time.perf_counter()
        rows, rrows, status, last = run_solve_ivp(x0, pk.dt, pk.n_steps, out.every, out.rulebase_every,
                                                  sim.rtol, sim.atol, *blocks, log, rb)
        wall = time.perf_counter() - t0
    else:
        fn = run_sampled if sim.controller == "sampled" else run_continuous
        extra = (pk.ctrl_every, sim.delay) if sim.controller == "sampled" else ()
        ws = workspace(ctl.n_rules, n_sub, x0.shape[0])
        # warm-up call (JIT compile or cache load) on zero steps, excluded from the timing
        fn(x0, pk.dt, 0, *extra, 1, 1, sim.max_speed, *blocks, log[:1].copy(), rb[:1].copy(), *ws)
        t0 = time.perf_counter()
        rows, rrows, status, last = fn(x0, pk.dt, pk.n_steps, *extra, out.every, out.rulebase_every,
                                       sim.max_speed, *blocks, log, rb, *ws)
        wall = time.perf_counter() - t0
    sig = pd.DataFrame(log[:rows], columns=signal_names(n_sub))
    sizes = [int(r[NFC.n1] * r[NFC.n2]) for r in ctl.NF]
    rbt = pd.DataFrame(rb[:rrows], columns=rulebase_names(sizes))
    t_stop = last * sim.dt
    if status == STATUS_OK:
        st, msg = "ok", f"simulated {sim.t_end:g} s"
    else:
        st, msg = "diverged", (f"diverged at t = {t_stop:.6g} s (non-finite state or |dq| > "
                               f"{sim.max_speed:g} rad/s); the samples up to there are kept")
    return SimResult(sig, rbt, st, msg, t_stop, wall, int(last), pk)
