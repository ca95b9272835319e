"""The continuous closed loop by scipy's DOP853 (``integrator: solve_ivp``): an accuracy reference for RK4."""
from __future__ import annotations

import numpy as np

from .loops import STATUS_DIVERGED, STATUS_OK, rhs_continuous, workspace


def run_solve_ivp(x0, dt, n_steps, every, rb_every, rtol, atol, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, log, rb):
    """DOP853 over [0, n_steps dt], then the logged rows from its dense output at the sample times.

    Returns (rows, rb_rows, status, last step) as :func:`nfexp.sim.loops.run_continuous`.
    """
    from scipy.integrate import solve_ivp

    NR = (x0.shape[0] - 4) // 5
    a, Rw, yc, yp, _, _ = workspace(NR, NF.shape[0], x0.shape[0])
    dx = np.empty(x0.shape[0])
    dummy = np.empty((1, log.shape[1]))
    args = (Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, a, Rw, yc, yp)

    def fun(t, x):
        rhs_continuous(t, np.ascontiguousarray(x), *args, dx, dummy, -1)
        return dx.copy()

    t_end = n_steps * dt
    sol = solve_ivp(fun, (0.0, t_end), x0, method="DOP853", dense_output=True, rtol=rtol, atol=atol)
    t_ok = sol.t[-1]
    status = STATUS_OK if sol.success else STATUS_DIVERGED
    rows = 0
    for i, t in enumerate(np.arange(n_steps // every + 1) * (dt * every)):
        if t > t_ok + 1e-12:
            break
        rhs_continuous(t, np.ascontiguousarray(sol.sol(t)), *args, dx, log, i)
        rows = i + 1
    rrows = 0
    for i, t in enumerate(np.arange(n_steps // rb_every + 1) * (dt * rb_every)):
        if t > t_ok + 1e-12:
            break
        rb[i, 0] = t
        rb[i, 1:] = sol.sol(t)[4:]
        rrows = i + 1
    return rows, rrows, status, int(round(t_ok / dt))
