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
from ..models.disturbances import event_in
from .loops import rhs_on, sample_continuous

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
    tb = [0.0]                                 # the piece's midpoint: which side of the events

    def fun(t, xx):
        evals[0] += 1
        if evals[0] > budget:
            raise _Budget()
        rhs_on(t, tb[0], np.ascontiguousarray(xx), *args, dx, dummy, -1)
        return dx.copy()

    # DOP853 stops at every event (event_in: a disturbance switching, a plant segment starting) and
    # restarts from the state there: one solve per piece, each on its interior's side of the events
    pieces = []                                # (t0, t1, solution) of each piece, in time order
    ok = True
    if n_last > n0:
        t0, t_stop = n0 * dt, n_last * dt
        while ok:
            t1 = event_in(t0, t_stop, DIST, SEG, False)
            tb[0] = 0.5 * (t0 + t1)
            x0 = x if not pieces else pieces[-1][2].y[:, -1]
            try:
                sol = solve_ivp(fun, (t0, t1), x0, method="DOP853", dense_output=True, rtol=rtol, atol=atol)
            except _Budget:
                raise IvpStalled(f"solve_ivp stalled: more than {MAX_EVALS_PER_STEP} evaluations a step between "
                                 f"t = {n0 * dt:.6g} and {n_last * dt:.6g} s (too stiff for DOP853: use rk4, a smaller "
                                 f"dt, or lower gains); the samples up to there are kept", 0, 0, n0) from None
            pieces.append((t0, t1, sol))
            ok = sol.success
            if t1 >= t_stop:
                break
            t0 = t1
    t_ok = pieces[-1][2].t[-1] if pieces else n0 * dt
    row = 0
    rrow = 0
    p = 0
    for n in range(n0, n_end):
        t = n * dt
        if t > t_ok + 1e-12 * max(1.0, t):
            break
        while p + 1 < len(pieces) and t > pieces[p][1]:
            p += 1
        xx = np.ascontiguousarray(pieces[p][2].sol(t)) if (pieces and n > n0) else x.copy()
        row, rrow, code = sample_continuous(n, t, xx, every, rb_every, row, rrow, LIM, *args, dx, log, rb)
        if code != 0:
            x[:] = xx
            return row, rrow, code, n
        if n == n_steps:
            return row, rrow, 0, n_steps + 1
    if pieces and not ok:
        # the solver gave up inside the chunk (a step size below round-off): the state blew up
        x[:] = pieces[-1][2].y[:, -1]
        return row, rrow, DIVERGENCE["non_finite"], n
    if pieces:
        x[:] = pieces[-1][2].y[:, -1]
    return row, rrow, 0, n_last


class _Budget(Exception):
    pass
