"""Simulation loops: the closed loop integrated in time, with every logged signal.

Controller modes (``simulation.controller``):

* ``continuous`` - controller and plant are one ODE; the algebraic loop through the measured
  lambda is solved exactly in the KKT system (:func:`nfexp.plant.kkt_solve` with kappa = K_F).
  The state is [q, dq, W, c, r] (4 + 5 NR values; 274 with the paper's rule base), integrated
  by fixed-step RK4 (compiled) or by scipy's DOP853 (``integrator: solve_ivp``, a reference).
* ``sampled`` - the twin of a co-simulation: every ``controller_dt`` the controller reads q, dq
  and the force lam measured just before the update (under the previous held u), computes u_k
  (held, zero-order) and takes one explicit Euler step of its adaptation laws; the plant is
  integrated by RK4 with u held.  The exchange of signals happens in :func:`run_sampled` only.

Every loop logs, for each output sample, the accelerations and lambda solved together at that
instant, so the Parquet file satisfies the equations of motion row by row.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .constraints import constraint, tip
from .controller import (SQRT2, adaptation_error, adaptation_rates, compensator, control_law,
                         controller_step, tracking_signals, weight_norm)
from .disturbances import disturbance
from .jit import jit
from .params import (CO_N, COMP, COS_D, DELTA, KF, MAX_SPEED, NQ, NSIG_BASE, RAD, SIN_D, TH_OFF, pack,
                     signal_names)
from .plant import g_functions, kkt_solve, true_params
from .reference import force_ref

@jit
def log_row(out, t, x, P, NF, sv, ddq1, ddq2, lam, lam_meas, lam_d, co, td1, td2, h, ghat, a_true):
    """Write one row of the signal table (layout: nfexp.params.SIG_BASE, then ghat_k, g_k)."""
    q1 = x[0]
    q2 = x[1]
    out[0] = t
    out[1] = q1
    out[2] = q2
    out[3] = x[2]
    out[4] = x[3]
    out[5] = ddq1
    out[6] = ddq2
    out[7] = sv[0]
    out[8] = sv[1]
    out[9] = sv[7]
    out[10] = sv[8]
    out[11] = sv[9]
    out[12] = sv[4]
    out[13] = sv[5]
    out[14] = sv[6]
    out[15] = sv[2]
    out[16] = sv[3]
    out[17] = lam
    out[18] = lam_meas
    out[19] = lam_d
    out[20] = lam_d - lam
    for i in range(10):          # u1, u2, uc1, uc2, upd1, upd2, uf1, uf2, ur1, ur2
        out[21 + i] = co[i]
    out[31] = td1
    out[32] = td2
    xt, yt = tip(q1, q2, P)
    out[33] = xt
    out[34] = yt
    out[35] = h
    out[36] = co[12]
    phi_d = sv[7] - P[TH_OFF]
    dphi = math.atan2(yt, xt) - phi_d       # the tip's polar angle on phi_d's branch (unwrapped)
    out[37] = phi_d + dphi - 2.0 * math.pi * math.floor(dphi / (2.0 * math.pi) + 0.5)
    out[38] = phi_d
    out[39] = 2.0 * P[RAD] * lam
    out[40] = co[10]
    out[41] = co[11]
    n_sub = NF.shape[0]
    g = g_functions(a_true, P[SIN_D], P[COS_D], P[DELTA], sv[0], sv[1], sv[2], sv[3])
    for k in range(n_sub):
        out[42 + k] = ghat[k]
        out[42 + n_sub + k] = g[NF[k, 3]]


@jit
def log_rulebase(out, t, x):
    """One row of the rule-base table: t, then W, c, r as laid out in the state vector."""
    out[0] = t
    for i in range(NQ, x.shape[0]):
        out[1 + i - NQ] = x[i]


@jit
def rhs_continuous(t, x, P, NF, NR, PLANT, DIST, NOISE, a_true, sv, ghat, phi, dphi_dc, dphi_dr,
                   co, dx, log, row):
    """dx/dt of the continuous closed loop; logs into log[row] when row >= 0."""
    q1 = x[0]
    q2 = x[1]
    dq1 = x[2]
    dq2 = x[3]
    tracking_signals(t, q1, dq1, P, sv)
    s = sv[6]
    lam_d = force_ref(t, P)
    td1, td2, noise = disturbance(t, DIST, NOISE, P)
    _, J1, J2, _ = constraint(q1, q2, dq1, dq2, P)
    f1, f2 = compensator(x, P, NF, NR, sv, ghat, phi, dphi_dc, dphi_dr)
    wn = weight_norm(x, NR)
    # u evaluated with lam_meas = noise only; the part K_F J^T lam goes to the KKT system
    u1, u2, upd1, upd2, uf1, uf2, ur1, ur2 = control_law(P, J1, J2, s, lam_d, noise, f1, f2, wn)
    true_params(t, PLANT, a_true)
    kf = P[KF]
    ddq1, ddq2, lam, h = kkt_solve(a_true, P, q1, q2, dq1, dq2, u1, u2, td1, td2, kf)
    u1 += kf * J1 * lam
    u2 += kf * J2 * lam
    uf1 -= kf * J1 * lam
    uf2 -= kf * J2 * lam
    lam_meas = lam + noise
    E1, E2 = adaptation_error(P, s, J1, J2, lam_d - lam_meas)
    dx[0] = dq1
    dx[1] = dq2
    dx[2] = ddq1
    dx[3] = ddq2
    if int(P[COMP]) == 2:
        adaptation_rates(x, P, NF, NR, E1, E2, SQRT2 * abs(s), phi, dphi_dc, dphi_dr, dx)
    else:
        for i in range(NQ, x.shape[0]):
            dx[i] = 0.0
    co[0] = u1
    co[1] = u2
    co[2] = f1
    co[3] = f2
    co[4] = upd1
    co[5] = upd2
    co[6] = uf1
    co[7] = uf2
    co[8] = ur1
    co[9] = ur2
    co[10] = E1
    co[11] = E2
    co[12] = wn
    if row >= 0:
        log_row(log[row], t, x, P, NF, sv, ddq1, ddq2, lam, lam_meas, lam_d, co, td1, td2, h, ghat, a_true)


@jit
def _diverged(x, P):
    """Non-finite joint state, or a joint speed above simulation.max_speed.

    Only q, dq are checked: a non-finite weight, centre or width reaches q'' (through f_hat)
    at the next evaluation, so it shows here one step later.
    """
    if not (math.isfinite(x[0]) and math.isfinite(x[1]) and math.isfinite(x[2]) and math.isfinite(x[3])):
        return True
    vmax = P[MAX_SPEED]
    return abs(x[2]) > vmax or abs(x[3]) > vmax


@jit
def run_continuous(x0, dt, n_steps, every, rb_every, P, NF, NR, PLANT, DIST, NOISE, log, rb):
    """Fixed-step RK4 of the continuous closed loop.  Returns (rows, rb_rows, status, last step).

    status 0: finished; 1: diverged (non-finite, or |dq| > simulation.max_speed) at step ``last``.
    The derivative at the start of each step (RK4's k1) is also the logged sample.
    """
    nx = x0.shape[0]
    x = x0.copy()
    xt = np.empty(nx)
    k1 = np.empty(nx)
    k2 = np.empty(nx)
    k3 = np.empty(nx)
    k4 = np.empty(nx)
    n_sub = NF.shape[0]
    a_true = np.empty(7)
    sv = np.empty(10)
    ghat = np.empty(max(n_sub, 1))
    phi = np.empty(max(NR, 1))
    dc = np.empty((max(NR, 1), 2))
    dr = np.empty((max(NR, 1), 2))
    co = np.empty(CO_N)
    # only the rule base evolves besides q, dq; with another compensator integrate q, dq alone
    # (the constant tail of the stage state is then copied once, here)
    ni = nx if int(P[COMP]) == 2 else NQ
    for i in range(ni, nx):
        xt[i] = x[i]
    row = 0
    rrow = 0
    for n in range(n_steps + 1):
        t = n * dt
        lr = row if n % every == 0 else -1
        rhs_continuous(t, x, P, NF, NR, PLANT, DIST, NOISE, a_true, sv, ghat, phi, dc, dr, co, k1, log, lr)
        if lr >= 0:
            row += 1
        if n % rb_every == 0:
            log_rulebase(rb[rrow], t, x)
            rrow += 1
        if _diverged(x, P):
            return row, rrow, 1, n
        if n == n_steps:
            break
        h2 = 0.5 * dt
        for i in range(ni):
            xt[i] = x[i] + h2 * k1[i]
        rhs_continuous(t + h2, xt, P, NF, NR, PLANT, DIST, NOISE, a_true, sv, ghat, phi, dc, dr, co, k2, log, -1)
        for i in range(ni):
            xt[i] = x[i] + h2 * k2[i]
        rhs_continuous(t + h2, xt, P, NF, NR, PLANT, DIST, NOISE, a_true, sv, ghat, phi, dc, dr, co, k3, log, -1)
        for i in range(ni):
            xt[i] = x[i] + dt * k3[i]
        rhs_continuous(t + dt, xt, P, NF, NR, PLANT, DIST, NOISE, a_true, sv, ghat, phi, dc, dr, co, k4, log, -1)
        for i in range(ni):
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return row, rrow, 0, n_steps


@jit
def plant_derivative(t, q1, q2, dq1, dq2, u1, u2, P, PLANT, DIST, NOISE, a_true):
    """(dq1, dq2, ddq1, ddq2, lam, h) of the plant alone under a held u (kappa = 0)."""
    true_params(t, PLANT, a_true)
    td1, td2, _ = disturbance(t, DIST, NOISE, P)
    ddq1, ddq2, lam, h = kkt_solve(a_true, P, q1, q2, dq1, dq2, u1, u2, td1, td2, 0.0)
    return dq1, dq2, ddq1, ddq2, lam, h


@jit
def plant_rk4_step(t, dt, y, u1, u2, P, PLANT, DIST, NOISE, a_true):
    """One RK4 step of the plant state y = [q1, q2, dq1, dq2] (in place) with u held."""
    a1, a2, a3, a4, _, _ = plant_derivative(t, y[0], y[1], y[2], y[3], u1, u2, P, PLANT, DIST, NOISE, a_true)
    h2 = 0.5 * dt
    b1, b2, b3, b4, _, _ = plant_derivative(t + h2, y[0] + h2 * a1, y[1] + h2 * a2, y[2] + h2 * a3,
                                            y[3] + h2 * a4, u1, u2, P, PLANT, DIST, NOISE, a_true)
    c1, c2, c3, c4, _, _ = plant_derivative(t + h2, y[0] + h2 * b1, y[1] + h2 * b2, y[2] + h2 * b3,
                                            y[3] + h2 * b4, u1, u2, P, PLANT, DIST, NOISE, a_true)
    d1, d2, d3, d4, _, _ = plant_derivative(t + dt, y[0] + dt * c1, y[1] + dt * c2, y[2] + dt * c3,
                                            y[3] + dt * c4, u1, u2, P, PLANT, DIST, NOISE, a_true)
    w = dt / 6.0
    y[0] += w * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
    y[1] += w * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
    y[2] += w * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
    y[3] += w * (a4 + 2.0 * b4 + 2.0 * c4 + d4)


@jit
def run_sampled(x0, dt, n_steps, m, every, rb_every, P, NF, NR, PLANT, DIST, NOISE, log, rb):
    """Sampled controller (period m*dt, zero-order hold) on the RK4-integrated plant.

    The exchange, in this order at each controller tick t_k:
      1. the plant reports q, dq and lam(t_k) under the u held since t_{k-1};
      2. the controller reads them (lam plus sensor noise), computes u_k and updates W, c, r;
      3. u_k is held on the plant for the period.
    Before the first tick the held u is the continuous-mode u at t = 0 (a consistent start, so
    that lam(0) is not a kick).  Returns (rows, rb_rows, status, last step) as run_continuous.
    """
    nx = x0.shape[0]
    x = x0.copy()
    n_sub = NF.shape[0]
    a_true = np.empty(7)
    sv = np.empty(10)
    ghat = np.zeros(max(n_sub, 1))
    phi = np.empty(max(NR, 1))
    dc = np.empty((max(NR, 1), 2))
    dr = np.empty((max(NR, 1), 2))
    co = np.zeros(CO_N)
    dxw = np.zeros(nx)
    y = np.empty(4)
    rhs_continuous(0.0, x, P, NF, NR, PLANT, DIST, NOISE, a_true, sv, ghat, phi, dc, dr, co, dxw, log, -1)
    u1 = co[0]
    u2 = co[1]
    T = m * dt
    lam_meas = 0.0
    row = 0
    rrow = 0
    for n in range(n_steps + 1):
        t = n * dt
        for i in range(4):
            y[i] = x[i]
        if n % m == 0:
            _, _, _, _, lam_prev, _ = plant_derivative(t, y[0], y[1], y[2], y[3], u1, u2, P, PLANT, DIST, NOISE, a_true)
            _, _, noise = disturbance(t, DIST, NOISE, P)
            lam_meas = lam_prev + noise
            controller_step(t, y[0], y[1], y[2], y[3], lam_meas, force_ref(t, P), x, P, NF, NR, T, sv,
                            ghat, phi, dc, dr, dxw, co)
            u1 = co[0]
            u2 = co[1]
        if n % every == 0:
            _, _, ddq1, ddq2, lam, h = plant_derivative(t, y[0], y[1], y[2], y[3], u1, u2, P, PLANT, DIST, NOISE, a_true)
            td1, td2, _ = disturbance(t, DIST, NOISE, P)
            tracking_signals(t, y[0], y[2], P, sv)
            log_row(log[row], t, x, P, NF, sv, ddq1, ddq2, lam, lam_meas, force_ref(t, P), co, td1, td2, h, ghat, a_true)
            row += 1
        if n % rb_every == 0:
            log_rulebase(rb[rrow], t, x)
            rrow += 1
        if _diverged(x, P):
            return row, rrow, 1, n
        if n == n_steps:
            break
        plant_rk4_step(t, dt, y, u1, u2, P, PLANT, DIST, NOISE, a_true)
        for i in range(4):
            x[i] = y[i]
    return row, rrow, 0, n_steps


# ----------------------------------------------------------------------------- driver


@dataclass
class SimResult:
    """What a simulation returns: tables (pandas), status and timing."""

    signals: "object"            # pandas DataFrame, one row per output sample
    rulebase: "object"           # pandas DataFrame: t, then W_j, c_j_i, r_j_i
    status: str                  # "ok" | "diverged"
    message: str
    t_stop: float                # last simulated time reached
    wall_s: float                # wall time of the integration loop (compile excluded)
    n_steps: int
    packed: object = field(repr=False, default=None)


def rulebase_names(NF) -> list[str]:
    names = ["t"]
    NR = int(sum(NF[:, 5] * NF[:, 6]))
    sub_of = []
    for k in range(NF.shape[0]):
        for jj in range(int(NF[k, 5] * NF[k, 6])):
            sub_of.append((k + 1, jj + 1))
    names += [f"W_{k}_{j}" for k, j in sub_of]
    names += [f"c_{k}_{j}_{i}" for k, j in sub_of for i in (1, 2)]
    names += [f"r_{k}_{j}_{i}" for k, j in sub_of for i in (1, 2)]
    assert len(names) == 1 + 5 * NR
    return names


def simulate(exp, packed=None) -> SimResult:
    """Simulate a *resolved* experiment in memory; returns :class:`SimResult`."""
    import pandas as pd

    pk = packed if packed is not None else pack(exp)
    sim, out = exp.simulation, exp.output
    n_sub = pk.n_sub
    names = signal_names(n_sub)
    n_rows = pk.n_steps // out.every + 1
    n_rb = pk.n_steps // out.rulebase_every + 1
    log = np.full((n_rows, NSIG_BASE + 2 * n_sub), np.nan)
    rb = np.full((n_rb, 1 + 5 * pk.n_rules), np.nan)
    args = (pk.P, pk.NF, pk.n_rules, pk.PLANT, pk.DIST, pk.NOISE)
    if sim.integrator == "solve_ivp":
        t0 = time.perf_counter()
        rows, rrows, status, last = _run_solve_ivp(pk, exp, log, rb)
        wall = time.perf_counter() - t0
    else:
        fn = run_sampled if sim.controller == "sampled" else run_continuous
        extra = (pk.ctrl_every,) if sim.controller == "sampled" else ()
        # warm-up call (JIT compile or cache load) on zero steps, excluded from the timing
        fn(pk.x0, sim.dt, 0, *extra, 1, 1, *args, log[:1].copy(), rb[:1].copy())
        t0 = time.perf_counter()
        rows, rrows, status, last = fn(pk.x0, sim.dt, pk.n_steps, *extra, out.every, out.rulebase_every,
                                       *args, log, rb)
        wall = time.perf_counter() - t0
    sig = pd.DataFrame(log[:rows], columns=names)
    rbt = pd.DataFrame(rb[:rrows], columns=rulebase_names(pk.NF))
    t_stop = last * sim.dt
    if status == 0:
        st, msg = "ok", f"simulated {sim.t_end:g} s"
    else:
        st, msg = "diverged", (f"diverged at t = {t_stop:.6g} s (non-finite state or |dq| > "
                               f"{sim.max_speed:g} rad/s); the samples up to there are kept")
    return SimResult(sig, rbt, st, msg, t_stop, wall, int(last), pk)


def _run_solve_ivp(pk, exp, log, rb):
    """The continuous closed loop by scipy DOP853 (an accuracy reference for RK4)."""
    from scipy.integrate import solve_ivp

    sim, out = exp.simulation, exp.output
    P, NF, NR, PLANT, DIST, NOISE = pk.P, pk.NF, pk.n_rules, pk.PLANT, pk.DIST, pk.NOISE
    n_sub = NF.shape[0]
    a_true, sv = np.empty(7), np.empty(10)
    ghat, phi = np.empty(max(n_sub, 1)), np.empty(max(NR, 1))
    dc, dr, co = np.empty((max(NR, 1), 2)), np.empty((max(NR, 1), 2)), np.empty(CO_N)
    dx = np.empty(pk.x0.shape[0])
    dummy = np.empty((1, log.shape[1]))

    def fun(t, x):
        rhs_continuous(t, np.ascontiguousarray(x), P, NF, NR, PLANT, DIST, NOISE, a_true, sv, ghat, phi,
                       dc, dr, co, dx, dummy, -1)
        return dx.copy()

    t_out = np.arange(pk.n_steps // out.every + 1) * (sim.dt * out.every)
    sol = solve_ivp(fun, (0.0, sim.t_end), pk.x0, method="DOP853", t_eval=None, dense_output=True,
                    rtol=sim.rtol, atol=sim.atol)
    t_ok = sol.t[-1]
    status = 0 if sol.success else 1
    rows = 0
    for i, t in enumerate(t_out):
        if t > t_ok + 1e-12:
            break
        x = np.ascontiguousarray(sol.sol(t))
        rhs_continuous(t, x, P, NF, NR, PLANT, DIST, NOISE, a_true, sv, ghat, phi, dc, dr, co, dx, log, i)
        rows = i + 1
    t_rb = np.arange(pk.n_steps // out.rulebase_every + 1) * (sim.dt * out.rulebase_every)
    rrows = 0
    for i, t in enumerate(t_rb):
        if t > t_ok + 1e-12:
            break
        rb[i, 0] = t
        rb[i, 1:] = sol.sol(t)[NQ:]
        rrows = i + 1
    last = int(round(t_ok / sim.dt))
    return rows, rrows, status, last
