"""The simulation loops: the controller and the plant side by side, integrated in time.

* ``continuous`` - controller and plant are one ODE in x = [q, dq, z] (4 + 5 NR states; 274 with
  the paper's rule base), integrated by fixed-step RK4 (:func:`run_continuous`, compiled) or by
  scipy's DOP853 (:mod:`nfexp.sim.ivp`).  The controller's outputs depend directly on the force it
  measures, and the force on the outputs: :func:`closed_loop` closes that loop exactly.
* ``sampled`` - the twin of a co-simulation (:func:`run_sampled`): every ``controller_dt`` the
  controller reads q, dq and the force measured just before (under the previous held u), computes
  its outputs u_k (held, zero-order) and takes one explicit Euler step of its laws; the plant is
  integrated by RK4 under the held u.

Every loop logs, for each output sample, the accelerations and lambda solved together at that
instant, so the signal table satisfies the equations of motion row by row; the rule-base table
logs the rule base the controller used at that instant.
"""
from __future__ import annotations

import math

import numpy as np

from ..jit import jit
from ..layout import (CO, CO_N, COMPENSATORS, CONTROLLER_OUTPUTS, DELAY_COMPENSATIONS, DIVERGENCE, LIMITS, LM,
                      NF as NFC, PC, PLANT_OUTPUTS, PO, PP, RULE_WORK, SC, SG, SG_N, SIG_FROM_CO, SIG_FROM_PO)
from ..models.arm import g_functions
from ..models.controller import (controller_derivative, controller_force, controller_motion,
                                 controller_outputs, force_feedthrough, force_lowpass, predict_inputs,
                                 tracking_signals)
from ..models.disturbances import disturbance, disturbance_on, step_piece
from ..models.plant import plant_outputs, plant_segment, plant_solve, plant_step, sensor_lowpass

_FIXED = (int(COMPENSATORS.code.none), int(COMPENSATORS.code.exact))
# DIVERGENCE codes as plain ints (a variable that holds several IntEnum members does not type in numba)
_OK, _NON_FINITE, _SPEED, _FORCE, _CONTROL, _RULE_BASE = (DIVERGENCE[n] for n in DIVERGENCE.names)
_CO_SRC = np.array([c for _, c in SIG_FROM_CO], dtype=np.int64)
_CO_DST = np.array([s for s, _ in SIG_FROM_CO], dtype=np.int64)
_PO_SRC = np.array([p for _, p in SIG_FROM_PO], dtype=np.int64)
_PO_DST = np.array([s for s, _ in SIG_FROM_PO], dtype=np.int64)
N_CO = len(CONTROLLER_OUTPUTS)
N_PO = len(PLANT_OUTPUTS)
_APPROACH, _CONTACT, _LOST = 0.0, 1.0, 2.0
_PREDICTOR = float(DELAY_COMPENSATIONS["predictor"])


@jit
def approach_lam(t, q1, q2, dq1, dq2, Pc, yc):
    """The approach law's force term in lam units: a radial spring-damper towards r_d(t) = r0 - v t,

    lam_a = (K_a (r - r_d) + D_a (r' + v)) / (2 r),   u = ... - J_c^T lam_a   (pushes inward for r > r_d)

    with r, r' = J_c q' / (2 r) from the controller's nominal geometry (our law; docs/model.md)."""
    l1, l2 = Pc[PC.l1], Pc[PC.l2]
    r = math.sqrt(l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * math.cos(q1 - q2))
    dr = (yc[CO.J1] * dq1 + yc[CO.J2] * dq2) / (2.0 * r)
    v = Pc[PC.approach_speed]
    rd = Pc[PC.ap_r0] - v * t
    return (Pc[PC.approach_K] * (r - rd) + Pc[PC.approach_D] * (dr + v)) / (2.0 * r)


@jit
def approach_law(t, q1, q2, dq1, dq2, Pc, yc):
    """The approach phase on top of the controller's outputs (nothing when it has none).

    Approach: the force part J_c^T lam_f of eq. 3.5 is the approach law's (:func:`approach_lam`) and the
    learning signal is L s (no force error to learn from off the surface). After contact: the hybrid
    law plus J_c^T ell exp(-(t - t_c) / blend), ell the difference at the transfer (bumpless).
    The output ``phase`` is the phase these outputs come from (1, contact, when the run has no approach)."""
    yc[CO.phase] = Pc[PC.ap_phase]
    if Pc[PC.approach] == 0.0:
        return
    lam_h = yc[CO.lam_d] + Pc[PC.K_F] * yc[CO.lam_tilde]
    if Pc[PC.ap_phase] == _APPROACH:
        lam_new = approach_lam(t, q1, q2, dq1, dq2, Pc, yc)
        yc[CO.E1] = yc[CO.s]
        yc[CO.E2] = yc[CO.s]
    else:
        lam_new = lam_h + Pc[PC.ap_ell] * math.exp(-(t - Pc[PC.ap_t_contact]) / Pc[PC.blend])
    d = lam_new - lam_h
    yc[CO.uf1] += yc[CO.J1] * d
    yc[CO.uf2] += yc[CO.J2] * d
    yc[CO.u1] -= yc[CO.J1] * d
    yc[CO.u2] -= yc[CO.J2] * d


@jit
def approach_start(xp, Pc):
    """Reset the approach state at t = 0 (the phase: approach when the run starts off the surface)."""
    if Pc[PC.approach] == 0.0:
        return
    l1, l2 = Pc[PC.l1], Pc[PC.l2]
    Pc[PC.ap_phase] = _APPROACH
    Pc[PC.ap_timer] = 0.0
    Pc[PC.ap_ell] = 0.0
    Pc[PC.ap_t_contact] = 0.0
    Pc[PC.ap_r0] = math.sqrt(l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * math.cos(xp[0] - xp[1]))


@jit
def approach_detect(t, h, xp, Pc, yc):
    """Contact detection from the measured force (threshold, debounce) after a step of length h; returns
    True when contact was just detected out of the approach (the law changed: re-evaluate)."""
    if Pc[PC.approach] == 0.0:
        return False
    ph = Pc[PC.ap_phase]
    lam_meas = yc[CO.lam_d] - yc[CO.lam_tilde]
    above = lam_meas >= Pc[PC.contact_threshold]
    pending = above if ph != _CONTACT else not above
    if not pending:
        Pc[PC.ap_timer] = 0.0
        return False
    if Pc[PC.ap_timer] + 1e-12 < Pc[PC.contact_debounce]:
        Pc[PC.ap_timer] += h
        return False
    Pc[PC.ap_timer] = 0.0
    if ph == _APPROACH:
        lam_h = yc[CO.lam_d] + Pc[PC.K_F] * yc[CO.lam_tilde]
        Pc[PC.ap_ell] = approach_lam(t, xp[0], xp[1], xp[2], xp[3], Pc, yc) - lam_h
        Pc[PC.ap_t_contact] = t
        Pc[PC.ap_phase] = _CONTACT
        yc[CO.phase] = _CONTACT
        return True
    Pc[PC.ap_phase] = _CONTACT if above else _LOST
    yc[CO.phase] = Pc[PC.ap_phase]      # contact and lost share the law: only the phase output changes
    return False


@jit
def closed_loop(t, xp, z, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, noise_k0, a, Rw, yc, dz):
    """The continuous closed loop at (t, xp, z), right-continuous in the events (:func:`closed_loop_on`)."""
    return closed_loop_on(t, t, xp, z, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, noise_k0, a, Rw, yc, dz)


@jit
def closed_loop_on(t, tb, xp, z, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, noise_k0, a, Rw, yc, dz):
    """The continuous closed loop at (t, xp, z): outputs yc, dz/dt and (ddq1, ddq2, lam, h, td1, td2, noise),
    with the disturbances and the plant segment on the side of the events that time tb is on (an RK4
    piece's midpoint: its end stage sees the left limit of an event at its end).

    The one adapter that closes the algebraic loop through the measured force.  The controller's
    outputs are affine in what it measures, u(lam_meas) = u(noise) + D lam with D = K_F J_c^T
    (:func:`nfexp.models.controller.force_feedthrough`), so:
      1. the controller's motion stage, then its force stage at lam_meas = noise (u with lam = 0);
      2. the plant's KKT system with that u and the feedthrough D, which solves q'' and lam together;
      3. the controller's force stage again at lam_meas = lam + noise: the outputs at the solution;
      4. the learning laws at that point.
    """
    td1, td2, noise = disturbance_on(t, tb, DIST, NOISE, noise_dt, noise_k0)
    controller_motion(t, xp[0], xp[1], xp[2], xp[3], z, Pc, NF, Rw, yc)
    controller_force(noise, Pc, yc)
    approach_law(t, xp[0], xp[1], xp[2], xp[3], Pc, yc)
    D1, D2 = force_feedthrough(Pc, yc)
    if Pc[PC.approach] != 0.0 and Pc[PC.ap_phase] == _APPROACH:   # the approach law does not read lam
        D1 = D2 = 0.0
    plant_segment(tb, SEG, a)
    ddq1, ddq2, lam, h = plant_solve(a, Pp, xp[0], xp[1], xp[2], xp[3], yc[CO.u1], yc[CO.u2], td1, td2, D1, D2)
    controller_force(lam + noise, Pc, yc)
    approach_law(t, xp[0], xp[1], xp[2], xp[3], Pc, yc)
    controller_derivative(z, Pc, NF, Rw, yc, dz)
    return ddq1, ddq2, lam, h, td1, td2, noise


@jit
def log_row(out, t, yp, yc, lam_meas, td1, td2, NF, Pp, a):
    """One row of the signal table (layout SG, then ghat_k, then the true g_k).

    Columns the signal table shares with the controller's or the plant's outputs are copied by
    name (:data:`nfexp.layout.SIG_FROM_CO`, ``SIG_FROM_PO``); ``phi`` is put on phi_d's branch.
    """
    out[SG.t] = t
    for i in range(_CO_SRC.shape[0]):
        out[_CO_DST[i]] = yc[_CO_SRC[i]]
    for i in range(_PO_SRC.shape[0]):
        out[_PO_DST[i]] = yp[_PO_SRC[i]]
    out[SG.lam_meas] = lam_meas
    out[SG.lam_err] = yc[CO.lam_d] - yp[PO.lam]
    out[SG.tau_d1] = td1
    out[SG.tau_d2] = td2
    R = Pp[PP.R]
    out[SG.penetration] = R - math.sqrt(max(yp[PO.h] + R * R, 0.0))
    out[SG.contact] = 1.0 if yp[PO.lam] > 0.0 else 0.0
    phi_d = yc[CO.phi_d]
    dphi = yp[PO.phi] - phi_d
    out[SG.phi] = phi_d + dphi - 2.0 * math.pi * math.floor(dphi / (2.0 * math.pi) + 0.5)
    n_sub = NF.shape[0]
    g = g_functions(a, Pp[PP.sin_delta], Pp[PP.cos_delta], Pp[PP.delta],
                    yc[CO.theta], yc[CO.dtheta], yc[CO.v], yc[CO.dv])
    for k in range(n_sub):
        out[SG_N + k] = yc[CO_N + k]
        out[SG_N + n_sub + k] = g[NF[k, NFC.target]]


@jit
def log_rulebase(out, t, z):
    """One row of the rule-base table: t, then W, c, r as laid out in the controller state."""
    out[0] = t
    for i in range(z.shape[0]):
        out[1 + i] = z[i]


def limit_array(limits) -> np.ndarray:
    """The divergence limits of ``simulation.limits`` as the kernels read them (layout LIMITS)."""
    return np.array([float(getattr(limits, v.name)) for v in LIMITS])


@jit(inline=True)
def state_divergence(xp, LIM):
    """The plant's state xp = [q1, q2, dq1, dq2] [rad, rad/s]: non-finite, or a joint speed above
    LIM[speed] (a DIVERGENCE code; 0: neither)."""
    for i in range(4):
        if not math.isfinite(xp[i]):
            return _NON_FINITE
    if abs(xp[2]) > LIM[LM.speed] or abs(xp[3]) > LIM[LM.speed]:
        return _SPEED
    return _OK


@jit(inline=True)
def force_divergence(lam, LIM):
    """The contact force lam [N/m] above LIM[force] or NaN (a DIVERGENCE code; 0: neither)."""
    if not abs(lam) <= LIM[LM.force]:                # (also catches NaN)
        return _FORCE
    return _OK


@jit(inline=True)
def control_divergence(yc, LIM):
    """The controller's outputs yc (layout CO): a control |u_i| [N m] above LIM[control], or the
    conclusions' norm ||W|| above LIM[weights], or either NaN (a DIVERGENCE code; 0: none)."""
    if not (abs(yc[CO.u1]) <= LIM[LM.control] and abs(yc[CO.u2]) <= LIM[LM.control]):
        return _CONTROL
    if not yc[CO.W_norm] <= LIM[LM.weights]:
        return _RULE_BASE
    return _OK


@jit
def divergence(xp, lam, yc, LIM):
    """Why the run must stop now (a DIVERGENCE code; 0: it need not): the state, then the force,
    then the controller's outputs.  Every Python check of a limit calls these three (the
    co-simulation's Python sides too, :mod:`nfexp.fmu.sides`).

    The constraint holds the arm, so the contact force, the control and the rule base can grow
    without bound while the joints look calm: all are checked against simulation.limits.
    """
    code = state_divergence(xp, LIM)
    if code == _OK:
        code = force_divergence(lam, LIM)
    if code == _OK:
        code = control_divergence(yc, LIM)
    return code


@jit
def rhs_continuous(t, x, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, noise_k0, a, Rw, yc, yp, dx, log, row):
    """dx/dt of the continuous closed loop in x = [q, dq, z]; logs into log[row] when row >= 0.

    Returns the contact force lam solved at (t, x).  Right-continuous in the events (:func:`rhs_on`).
    """
    return rhs_on(t, t, x, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, noise_k0, a, Rw, yc, yp, dx, log, row)


@jit
def rhs_on(t, tb, x, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, noise_k0, a, Rw, yc, yp, dx, log, row):
    """:func:`rhs_continuous` with the events on the side that time tb is on (:func:`closed_loop_on`)."""
    xp = x[:4]
    ddq1, ddq2, lam, h, td1, td2, noise = closed_loop_on(t, tb, xp, x[4:], Pc, NF, Pp, SEG, DIST, NOISE, noise_dt,
                                                         noise_k0, a, Rw, yc, dx[4:])
    dx[0] = xp[2]
    dx[1] = xp[3]
    dx[2] = ddq1
    dx[3] = ddq2
    if row >= 0:
        plant_outputs(xp, Pp, ddq1, ddq2, lam, h, yp)
        log_row(log[row], t, yp, yc, lam + noise, td1, td2, NF, Pp, a)
    return lam


@jit(inline=True)
def sample_continuous(n, t, x, every, rb_every, row, rrow, LIM, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, noise_k0,
                      a, Rw, yc, yp, dx, log, rb):
    """Step n (time t, state x) of a continuous loop: dx/dt into ``dx``, the signal row log[row] when n
    is a multiple of ``every``, the rule-base row rb[rrow] when of ``rb_every``, then the divergence
    check.  Returns (row, rrow, code): the next free rows and a DIVERGENCE code (the RK4 loop and
    DOP853's dense samples, :mod:`nfexp.sim.ivp`, both log and check through it)."""
    lr = row if n % every == 0 else -1
    lam = rhs_continuous(t, x, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, noise_k0, a, Rw, yc, yp, dx, log, lr)
    if lr >= 0:
        row += 1
    if n % rb_every == 0:
        log_rulebase(rb[rrow], t, x[4:])
        rrow += 1
    return row, rrow, divergence(x, lam, yc, LIM)


def workspace(NR: int, n_sub: int, nx: int):
    """Scratch arrays of a loop, allocated here so that no kernel allocates (or reference-counts).

    a (7: the plant's a1..a7 now), Rw (the controller's per-rule workspace, layout RW), yc (controller
    outputs), yp (plant outputs), ylog (a copy of yc), X (12 rows: RK4 stage vectors, or the sampled
    loop's xp, z, dz, tau_d, plant RK4 rows, the delayed outputs and the force behind them).
    """
    n = max(NR, 1)
    ny = N_CO + max(n_sub, 1)
    return (np.zeros(7), np.zeros((len(RULE_WORK), n)), np.zeros(ny),
            np.zeros(N_PO), np.zeros(ny), np.zeros((12, max(nx, 6, ny))))


@jit
def run_continuous(x, n0, n1, n_steps, dt, every, rb_every, LIM, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt,
                   log, rb, a, Rw, yc, yp, ylog, X):
    """Fixed-step RK4 of the continuous closed loop, steps n0 <= n < n1 of n_steps, state x in place.

    At each step n (time n dt) the derivative (RK4's k1) is also the logged sample (when n is a
    multiple of ``every``); then the divergence check; then, unless n = n_steps, the step to n + 1.
    Returns (rows, rb_rows, code, n): the rows written to log and rb from row 0, a DIVERGENCE code
    (0: none), and the next step to process (n1, or n_steps + 1 when finished, or the step where
    the run diverged).  The noise table starts at time n0 dt.  The scratch arrays from a (on) are
    :func:`workspace`'s; X must not change between the chunks of a run.
    """
    nx = x.shape[0]
    xt = X[1, :nx]
    k1 = X[2, :nx]
    k2 = X[3, :nx]
    k3 = X[4, :nx]
    k4 = X[5, :nx]
    # only the rule base (or a_hat) evolves besides q, dq; with none or exact integrate q, dq alone
    # (the constant tail of the stage state is then copied once, here)
    cmp_ = int(Pc[PC.compensator])
    ni = 4 if (cmp_ == _FIXED[0] or cmp_ == _FIXED[1]) else nx
    for i in range(ni, nx):
        xt[i] = x[i]
    noise_k0 = 2.0 * n0
    if n0 == 0:
        approach_start(x, Pc)
    row = 0
    rrow = 0
    n_end = min(n1, n_steps + 1)
    for n in range(n0, n_end):
        t = n * dt
        row, rrow, code = sample_continuous(n, t, x, every, rb_every, row, rrow, LIM, Pc, NF, Pp, SEG, DIST, NOISE,
                                            noise_dt, noise_k0, a, Rw, yc, yp, k1, log, rb)
        if code != _OK:
            return row, rrow, code, n
        if n == n_steps:
            return row, rrow, code, n_steps + 1
        # constraint.compliant.substeps RK4 steps of dt / ns (one, dt, unless the contact is stiff), each
        # cut into pieces at the events inside it (step_piece), each piece on its interior's side of them
        ns = int(Pp[PP.contact_substeps])
        hs = dt / ns if ns > 1 else dt
        for j in range(ns):
            tj = t + j * hs
            if j > 0:
                rhs_continuous(tj, x, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, noise_k0, a, Rw, yc, yp, k1, log, -1)
            if approach_detect(tj, hs, x, Pc, yc):       # the law changed at tj: its derivative again
                rhs_continuous(tj, x, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, noise_k0, a, Rw, yc, yp, k1, log, -1)
            s = tj
            while True:
                e, h, tb, last = step_piece(s, tj, hs, DIST, SEG, False)
                if s != tj:   # a piece after an event: its first stage on the event's right side
                    rhs_on(s, tb, x, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, noise_k0, a, Rw, yc, yp, k1, log, -1)
                h2 = 0.5 * h
                for i in range(ni):
                    xt[i] = x[i] + h2 * k1[i]
                rhs_on(s + h2, tb, xt, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, noise_k0, a, Rw, yc, yp, k2, log, -1)
                for i in range(ni):
                    xt[i] = x[i] + h2 * k2[i]
                rhs_on(s + h2, tb, xt, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, noise_k0, a, Rw, yc, yp, k3, log, -1)
                for i in range(ni):
                    xt[i] = x[i] + h * k3[i]
                rhs_on(s + h, tb, xt, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, noise_k0, a, Rw, yc, yp, k4, log, -1)
                for i in range(ni):
                    x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                if last:
                    break
                s = e
    return row, rrow, _OK, n_end


@jit(inline=True)
def tick_outputs(t, xp, lam_meas, z, Pc, NF, Rw, y):
    """The sampled controller's outputs at a tick t into ``y``: the hybrid law, the approach law on top."""
    controller_outputs(t, xp[0], xp[1], xp[2], xp[3], lam_meas, z, Pc, NF, Rw, y)
    approach_law(t, xp[0], xp[1], xp[2], xp[3], Pc, y)


@jit(inline=True)
def tick_laws(t, T, xp, lam_meas, z, Pc, NF, Rw, y, dz):
    """A tick of the sampled controller (period T): :func:`tick_outputs` (again when contact was just
    detected, the law changed), then the derivative dz of its laws at (t, y, z)."""
    tick_outputs(t, xp, lam_meas, z, Pc, NF, Rw, y)
    if approach_detect(t, T, xp, Pc, y):
        tick_outputs(t, xp, lam_meas, z, Pc, NF, Rw, y)
    controller_derivative(z, Pc, NF, Rw, y, dz)


@jit
def run_sampled(x, carry, n0, n1, n_steps, m, delay, dt, every, rb_every, LIM, Pc, NF, Pp, SEG, DIST, NOISE,
                noise_dt, log, rb, a, Rw, yc, yp, ylog, X):
    """Sampled controller (period m dt, zero-order hold) on the RK4-integrated plant, steps n0 <= n < n1.

    ``x`` = [q, dq, z] holds both models' states and ``carry`` (layout SC) the held control and the
    last measured force; both persist between chunks, like X.  At each controller tick t_k, in
    this order:
      1. the plant reports y_k = (q, dq, lam(t_k)) under the u held since t_{k-1};
      2. the controller computes its outputs from y_k (lam plus sensor noise), its reference at t_k
         and its z_k; they are applied at once (``delay`` 0: what a Gauss-Seidel co-simulation
         master that honours the controller's feedthrough gives) or one period later (``delay`` 1:
         one period of computational delay, u_k = outputs(t_{k-1}, y_{k-1}, z_{k-1}); what any
         master gives with a controller FMU exported with delay 1, which computes its outputs in
         doStep; at t_0 the first outputs are applied at once; with controller.delay_compensation
         predictor, u_k = outputs(t_k, y_hat_k, z_{k-1}), y_hat_k predicted at t_{k-1} from y_{k-1}
         under the u held over [t_{k-1}, t_k): :func:`nfexp.models.controller.predict_inputs`);
      3. the rows of t_k are logged (the rule base the controller used at t_k);
      4. the controller takes one Euler step of its laws, z += T dz, with dz at (t_k, y_k, z_k),
         and u_k is held for the period.
    The time of step n = k m + i is t_k + i dt with t_k = k T, T = m dt (one grid for this loop and
    the co-simulation: a master's communication point k T, the plant FMU's RK4 steps from it; with
    m = 1 it is n dt).  Before the first tick the held u is the continuous-mode u at t = 0 (a consistent start, so
    lam(0) gets no kick).  Between ticks the logged tracking signals are the current ones (the
    error really made), the control and its parts those held.  Returns as :func:`run_continuous`.
    """
    nx = x.shape[0]
    NR = (nx - 4) // 5
    xp = x[:4]
    z = x[4:]
    dz = X[2, :5 * NR]
    td = X[3, :6].reshape((3, 2))    # plant_step's scratch (it takes tau_d at its own stage times)
    work = X[5:10, :4]
    yd = X[10, :yc.shape[0]]   # delay 1: the outputs computed at this tick, applied at the next
    ym = X[11, :1]             # delay 1: the force the law read at the previous tick (logged as lam_meas)
    xh = X[11, 1:6]            # delay 1 with the predictor: q, dq, lam predicted for the next tick
    predictor = delay == 1 and Pc[PC.delay_compensation] == _PREDICTOR
    noise_k0 = 2.0 * n0
    if n0 == 0:
        approach_start(xp, Pc)
        closed_loop(0.0, xp, z, Pc, NF, Pp, SEG, DIST, NOISE, noise_dt, noise_k0, a, Rw, yc, dz)
        carry[SC.u1] = yc[CO.u1]
        carry[SC.u2] = yc[CO.u2]
        carry[SC.lam_meas] = 0.0
        # the force sensor starts settled on the force at t = 0
        plant_segment(0.0, SEG, a)
        td1, td2, _ = disturbance(0.0, DIST, NOISE, noise_dt, noise_k0)
        carry[SC.lam_sensor] = plant_solve(a, Pp, xp[0], xp[1], xp[2], xp[3], carry[SC.u1], carry[SC.u2],
                                           td1, td2, 0.0, 0.0)[2]
    fb = Pp[PP.sensor_bandwidth]
    lam_s = carry[SC.lam_sensor]
    ff = Pc[PC.force_filter]                       # the force law's own low-pass, at the ticks (T = m dt)
    lam_f = carry[SC.lam_filter]
    u1 = carry[SC.u1]
    u2 = carry[SC.u2]
    lam_meas = carry[SC.lam_meas]
    T = m * dt
    row = 0
    rrow = 0
    code = _OK
    n_end = min(n1, n_steps + 1)
    for n in range(n0, n_end):
        t = (n // m) * T + (n % m) * dt      # the time grid (docs/fmu.md): tick t_k = k T, then t_k + i dt
        tick = n % m == 0
        if tick:
            td1, td2, noise = disturbance(t, DIST, NOISE, noise_dt, noise_k0)
            plant_segment(t, SEG, a)
            lam_prev = plant_solve(a, Pp, xp[0], xp[1], xp[2], xp[3], u1, u2, td1, td2, 0.0, 0.0)[2]
            lam_now = (lam_s if fb > 0.0 else lam_prev) + noise
            if ff > 0.0:   # f_k = beta f_(k-1) + (1 - beta) lam_meas,k (started settled): what the law reads
                lam_f = lam_now if n == 0 else force_lowpass(Pc, T, lam_f, lam_now)
                lam_now = lam_f
            if delay == 0:
                lam_meas = lam_now
                tick_laws(t, T, xp, lam_meas, z, Pc, NF, Rw, yc, dz)
            else:  # apply what was computed at the previous tick (at t_0: the first outputs)
                if n == 0:
                    tick_outputs(t, xp, lam_now, z, Pc, NF, Rw, yd)
                    ym[0] = lam_now
                    u1, u2 = yd[CO.u1], yd[CO.u2]   # (the predictor's v at t_0: the held control)
                for i in range(yc.shape[0]):
                    yc[i] = yd[i]
                lam_meas = ym[0]
                if predictor:   # the law at t_k+1, when it acts, on its inputs predicted from u held till then
                    predict_inputs(Pc, T, xp[0], xp[1], xp[2], xp[3], lam_now, yc[CO.u1], yc[CO.u2], u1, u2, xh)
                    tick_laws(t + T, T, xh, xh[4], z, Pc, NF, Rw, yd, dz)
                    ym[0] = xh[4]
                else:
                    tick_laws(t, T, xp, lam_now, z, Pc, NF, Rw, yd, dz)
                    ym[0] = lam_now
            u1 = yc[CO.u1]
            u2 = yc[CO.u2]
            code = divergence(xp, lam_prev, yc, LIM)
        logged = n % every == 0
        if logged or code == _OK:   # the force under the u now applied: logged, and checked at every
            td1, td2, _ = disturbance(t, DIST, NOISE, noise_dt, noise_k0)   # step (a plant FMU checks
            plant_segment(t, SEG, a)                                        # lam whenever it is read)
            ddq1, ddq2, lam, h = plant_solve(a, Pp, xp[0], xp[1], xp[2], xp[3], u1, u2, td1, td2, 0.0, 0.0)
            if code == _OK:
                code = divergence(xp, lam, yc, LIM)
        if logged:
            plant_outputs(xp, Pp, ddq1, ddq2, lam, h, yp)
            for i in range(yc.shape[0]):
                ylog[i] = yc[i]
            tracking_signals(t, xp[0], xp[2], Pc, ylog)
            log_row(log[row], t, yp, ylog, lam_meas, td1, td2, NF, Pp, a)
            row += 1
        if n % rb_every == 0:
            log_rulebase(rb[rrow], t, z)
            rrow += 1
        if tick:
            for i in range(5 * NR):
                z[i] += T * dz[i]
        if code == _OK:
            code = divergence(xp, 0.0, yc, LIM)
        if code != _OK:
            return row, rrow, code, n
        if n == n_steps:
            carry[SC.u1], carry[SC.u2], carry[SC.lam_meas], carry[SC.lam_sensor] = u1, u2, lam_meas, lam_s
            carry[SC.lam_filter] = lam_f
            return row, rrow, code, n_steps + 1
        if fb > 0.0:   # the sensor sees lam at the step's start under the u applied over it
            td1, td2, _ = disturbance(t, DIST, NOISE, noise_dt, noise_k0)
            plant_segment(t, SEG, a)
            lam_s = sensor_lowpass(Pp, dt, lam_s, plant_solve(a, Pp, xp[0], xp[1], xp[2], xp[3], u1, u2,
                                                              td1, td2, 0.0, 0.0)[2])
        plant_step(t, dt, xp, u1, u2, td, Pp, SEG, a, work, DIST, NOISE, noise_dt, noise_k0, 0.0, 0.0)
    carry[SC.u1] = u1
    carry[SC.u2] = u2
    carry[SC.lam_meas] = lam_meas
    carry[SC.lam_sensor] = lam_s
    carry[SC.lam_filter] = lam_f
    return row, rrow, code, n_end


def cold_kernels(exp) -> list:
    """The kernels a run of the (validated) experiment ``exp`` needs that are not compiled yet:
    the ones the packing always calls and the loop of its mode (``nfexp run`` says so before the
    wait).  Empty when everything loads from numba's cache."""
    from ..jit import uncached
    from ..models.controller import controller_calculated_parameters
    from ..models.plant import plant_calculated_parameters
    from ..models.reference import path_ref

    sim = exp.simulation
    loop = rhs_on if sim.integrator == "solve_ivp" else run_sampled if sim.controller == "sampled" else run_continuous
    return uncached(path_ref, controller_calculated_parameters, plant_calculated_parameters, loop)
