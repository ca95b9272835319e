"""The continuous closed loop by scipy's DOP853 (``integrator: solve_ivp``): an accuracy reference for RK4.

Run chunk by chunk like the RK4 loop (each chunk restarts DOP853 from the state the last one
reached; chunks are a fixed stretch of simulated time, so a run is still a pure function of its
config).  The logged rows come from the dense output at the sample times, and each is checked
against the divergence limits as the RK4 loop checks them.  A solver that needs more than
``MAX_EVALS_PER_STEP`` right-hand-side evaluations per step of dt has stalled (an explicit method on
a stiff system: high gains take it to tiny steps for ever): it stops with :class:`IvpStalled`.
"""
from __future__ import annotations

import numpy as np

from ..layout import DIVERGENCE
from .loops import rhs_continuous, sample_continuous

#: DOP853 takes 12 evaluations a step; the headline experiment at rtol 1e-10 needs about 40 per dt
MAX_EVALS_PER_STEP = 2000


class IvpStalled(RuntimeError):
    """DOP853 stopped making progress; carries the rows made before."""

    def __init__(self, msg, rows, rb_rows, n):
        super().__init__(msg)
        self.rows, self.rb_rows, self.n = rows, rb_rows, n


def run_solve_ivp(x, n0, n1, n_steps, dt, every, rb_every, rtol, atol, LIM, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt,
                  log, rb, ws):
    """DOP853 over steps n0 <= n < n1 (state x in place); returns (rows, rb_rows, code, n) as
    :func:`nfexp.sim.loops.run_continuous`."""
    from scipy.integrate import solve_ivp

    a, Rw, yc, yp, _, _ = ws
    dx = np.empty(x.shape[0])
    dummy = np.empty((1, log.shape[1]))
    noise_k0 = 2.0 * n0
    args = (Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, noise_k0, a, Rw, yc, yp)
    n_end = min(n1, n_steps + 1)
    n_last = min(n_end, n_steps)               # the chunk integrates to this step's time
    budget = MAX_EVALS_PER_STEP * max(1, n_last - n0) + 1000
    evals = [0]

    def fun(t, xx):
        evals[0] += 1
        if evals[0] > budget:
            raise _Budget()
        rhs_continuous(t, np.ascontiguousarray(xx), *args, dx, dummy, -1)
        return dx.copy()

    sol = None
    if n_last > n0:
        try:
            sol = solve_ivp(fun, (n0 * dt, n_last * dt), x, method="DOP853", dense_output=True, rtol=rtol, atol=atol)
        except _Budget:
            raise IvpStalled(f"solve_ivp stalled: more than {MAX_EVALS_PER_STEP} evaluations a step between "
                             f"t = {n0 * dt:.6g} and {n_last * dt:.6g} s (too stiff for DOP853: use rk4, a smaller "
                             f"dt, or lower gains); the samples up to there are kept", 0, 0, n0) from None
    t_ok = sol.t[-1] if sol is not None else n0 * dt
    row = 0
    rrow = 0
    for n in range(n0, n_end):
        t = n * dt
        if t > t_ok + 1e-12 * max(1.0, t):
            break
        xx = np.ascontiguousarray(sol.sol(t)) if (sol is not None and n > n0) else x.copy()
        row, rrow, code = sample_continuous(n, t, xx, every, rb_every, row, rrow, LIM, *args, dx, log, rb)
        if code != 0:
            x[:] = xx
            return row, rrow, code, n
        if n == n_steps:
            return row, rrow, 0, n_steps + 1
    if sol is not None and not sol.success:
        # the solver gave up inside the chunk (a step size below round-off): the state blew up
        x[:] = sol.y[:, -1]
        return row, rrow, DIVERGENCE["non_finite"], n
    if sol is not None:
        x[:] = sol.y[:, -1]
    return row, rrow, 0, n_last


class _Budget(Exception):
    pass
