"""The flat numeric layout every kernel reads: one float64 parameter vector ``P`` and a few tables.

This is the single place where a resolved :class:`~nfexp.config.Experiment` becomes numbers
(``pack``), and the single definition of the slot names the kernels (and a C port) use.
Integer codes are stored as floats in ``P``.

Tables
------
``NF``     int64 [n_sub, 7]: input-1 code, input-2 code, output (0/1), target g_k (0..5),
           first rule, n1, n2.  Rule j of a subsystem is (i1, i2) with i2 fastest.
``PLANT``  float64 [n_seg, 8]: switch time, then the true a1..a7 from that time on.
``DIST``   float64 [n_ev, 8]: kind, target, t_start, t_end, amplitude/rms, frequency, phase, noise row.
``NOISE``  float64 [n_noise, n_samples]: unit-RMS band-limited noise on the grid P[NOISE_DT].

State vector ``x`` = [q1, q2, dq1, dq2, W (NR), c (2 NR), r (2 NR)], with c[j, i] = x[OFF_C + 2j + i].
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# --- P slots -----------------------------------------------------------------------------
A_NOM = 0          # a1..a7 of the controller's nominal model: P[0:7]
L1, L2, RAD, DELTA, SIN_D, COS_D, TH_OFF = 7, 8, 9, 10, 11, 12, 13
KD1, KD2, LAM, KF = 14, 15, 16, 17
FW, FC, FR, KE, GAMMA, ON_W, ON_C, ON_R = 18, 19, 20, 21, 22, 23, 24, 25
KZ, WMAX, EPS = 26, 27, 28
ALPHA, BETA = 29, 30
PATH_PROFILE, PATH_MOTION, PHI0, PHI1, PT0, PDUR, PACC, PDWELL = 31, 32, 33, 34, 35, 36, 37, 38
F_PROFILE, F_VAL, F_T0, F_RISE, F_AMP, F_FREQ = 39, 40, 41, 42, 43, 44
COMP, CONSTRAINT, NOISE_DT, MAX_SPEED, KD_MEAN = 45, 46, 47, 48, 49
NP = 50

# --- codes -------------------------------------------------------------------------------
PROFILE_CODES = {"quintic": 0, "trapezoidal": 1, "cycloidal": 2}
MOTION_CODES = {"point_to_point": 0, "periodic": 1}
FORCE_CODES = {"constant": 0, "quintic_ramp": 1, "step": 2, "sine": 3}
COMP_CODES = {"none": 0, "exact": 1, "neuro_fuzzy": 2}
CONSTRAINT_CODES = {"circle": 0}
SIGNAL_CODES = {"theta": 0, "dtheta": 1, "v": 2, "dv": 3, "e": 4, "de": 5, "s": 6,
                "theta_d": 7, "dtheta_d": 8, "ddtheta_d": 9}
TARGET_CODES = {"g1": 0, "g2": 1, "g3": 2, "g4": 3, "g5": 4, "g6": 5}
DIST_STEP, DIST_SINE, DIST_NOISE = 0, 1, 2
TGT_JOINT1, TGT_JOINT2, TGT_FORCE = 0, 1, 2

# --- state ---------------------------------------------------------------------------------
NQ = 4   # q1, q2, dq1, dq2

# --- controller outputs ``co`` (both modes; the sampled controller's output vector) ----------
# [u1, u2, uc1, uc2, upd1, upd2, uf1, uf2, ur1, ur2, E1, E2, W_norm]
CO_N = 13

# --- logged signals (one row per output sample) --------------------------------------------
SIG_BASE = (
    "t", "q1", "q2", "dq1", "dq2", "ddq1", "ddq2", "theta", "dtheta", "theta_d", "dtheta_d",
    "ddtheta_d", "e", "de", "s", "v", "dv", "lam", "lam_meas", "lam_d", "lam_err",
    "u1", "u2", "uc1", "uc2", "upd1", "upd2", "uf1", "uf2", "ur1", "ur2", "tau_d1", "tau_d2",
    "x", "y", "h", "W_norm", "phi", "phi_d", "F_tip", "E1", "E2",
)
S = {name: i for i, name in enumerate(SIG_BASE)}
NSIG_BASE = len(SIG_BASE)


def signal_names(n_sub: int) -> list[str]:
    """Column names of the signal table: the base ones, then ghat_k and the true g_k."""
    return list(SIG_BASE) + [f"ghat_{k + 1}" for k in range(n_sub)] + [f"g_{k + 1}" for k in range(n_sub)]


@dataclass
class Packed:
    """Everything a kernel needs, as arrays, plus the initial state."""

    P: np.ndarray
    NF: np.ndarray
    PLANT: np.ndarray
    DIST: np.ndarray
    NOISE: np.ndarray
    x0: np.ndarray
    n_rules: int
    n_steps: int
    ctrl_every: int

    @property
    def n_sub(self) -> int:
        return self.NF.shape[0]


def elbow_delta(l1: float, l2: float, R: float, elbow: str) -> float:
    """q1 - q2 on the circle (eq. 2.7): +acos(hc) for the elbow-down branch."""
    hc = (R * R - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    d = math.acos(max(-1.0, min(1.0, hc)))
    return d if elbow == "down" else -d


def pack_reference_only(exp) -> np.ndarray:
    """The scalar slots of P (plant, geometry, gains, references); no tables, no rule base."""
    P = np.zeros(NP)
    pl, con, ctl, ref, sim = exp.plant, exp.constraint, exp.controller, exp.reference, exp.simulation
    a = np.array(pl.lumped(), dtype=float)
    P[A_NOM:A_NOM + 7] = a
    l1, l2, R = pl.l1, pl.l2, con.radius
    d = elbow_delta(l1, l2, R, con.elbow)
    P[L1], P[L2], P[RAD], P[DELTA] = l1, l2, R, d
    P[SIN_D], P[COS_D] = math.sin(d), math.cos(d)
    P[TH_OFF] = math.atan2(l2 * math.sin(d), l1 + l2 * math.cos(d))
    g = ctl.gains
    P[KD1], P[KD2], P[LAM], P[KF] = g.K_D[0], g.K_D[1], g.Lambda, g.K_F
    P[KD_MEAN] = 0.5 * (g.K_D[0] + g.K_D[1])
    ad = ctl.adaptation
    P[FW], P[FC], P[FR], P[KE], P[GAMMA] = ad.F_W, ad.F_c, ad.F_r, ad.k, ad.force_gain
    P[ON_W], P[ON_C], P[ON_R] = float(ad.weights), float(ad.centres), float(ad.widths)
    rb = ctl.robust
    P[KZ], P[WMAX], P[EPS] = rb.K_z, rb.W_max, rb.eps
    P[ALPHA], P[BETA] = sim.baumgarte.alpha, sim.baumgarte.beta
    pa = ref.path
    P[PATH_PROFILE], P[PATH_MOTION] = PROFILE_CODES[pa.profile], MOTION_CODES[pa.motion]
    P[PHI0], P[PHI1], P[PT0], P[PDUR], P[PACC], P[PDWELL] = (
        pa.phi0, pa.phi1, pa.t_start, pa.duration, pa.accel_fraction, pa.dwell)
    fo = ref.force
    to_lam = 1.0 / (2.0 * R) if fo.unit == "N" else 1.0
    P[F_PROFILE] = FORCE_CODES[fo.profile]
    P[F_VAL], P[F_T0], P[F_RISE] = fo.value * to_lam, fo.t_start, fo.rise_time
    P[F_AMP], P[F_FREQ] = fo.amplitude * to_lam, fo.frequency
    P[COMP] = COMP_CODES[ctl.compensator.type]
    P[CONSTRAINT] = CONSTRAINT_CODES[con.type]
    P[MAX_SPEED] = sim.max_speed
    if ctl.compensator.type != "neuro_fuzzy":
        P[ON_W] = P[ON_C] = P[ON_R] = 0.0

    return P


def pack(exp) -> Packed:
    """Turn a *resolved* experiment into the kernel arrays (SI units, lambda units for force)."""
    from .disturbances import build_tables
    from .fuzzy import initial_rule_base

    P = pack_reference_only(exp)
    ctl, sim = exp.controller, exp.simulation
    a = P[A_NOM:A_NOM + 7].copy()
    d = P[DELTA]
    PLANT, DIST, NOISE, noise_dt = build_tables(exp, a)
    P[NOISE_DT] = noise_dt

    subs = ctl.compensator.subsystems
    NF = np.zeros((len(subs), 7), dtype=np.int64)
    off = 0
    for k, sub in enumerate(subs):
        n1, n2 = sub.inputs[0].n, sub.inputs[1].n
        NF[k] = (SIGNAL_CODES[sub.inputs[0].signal], SIGNAL_CODES[sub.inputs[1].signal],
                 sub.output - 1, TARGET_CODES[sub.target], off, n1, n2)
        off += n1 * n2
    NR = off
    W0, C0, R0 = initial_rule_base(exp, NF, P)
    if ctl.compensator.type != "neuro_fuzzy":
        W0[:] = 0.0

    from .reference import path_ref
    phi_d, _, _ = path_ref(0.0, P)
    # theta = q1 (eq. 2.7); initial.theta_error is theta(0) - theta_d(0)
    theta0 = phi_d + P[TH_OFF] + sim.initial.theta_error
    x0 = np.zeros(NQ + 5 * NR)
    x0[0], x0[1] = theta0, theta0 - d
    x0[2] = x0[3] = sim.initial.dtheta
    x0[NQ:NQ + NR] = W0
    x0[NQ + NR:NQ + 3 * NR] = C0.ravel()
    x0[NQ + 3 * NR:] = R0.ravel()
    n_steps = int(round(sim.t_end / sim.dt))
    cdt = sim.controller_dt if sim.controller_dt is not None else sim.dt
    ctrl_every = max(1, int(round(cdt / sim.dt)))
    return Packed(P, NF, PLANT, DIST, NOISE, x0, NR, n_steps, ctrl_every)


# --- documentation of the signal table (README "results files"; kept true by a test) ------
SIG_DOC = {
    "t": ("s", "time"),
    "q1": ("rad", "absolute angle of link 1"),
    "q2": ("rad", "absolute angle of link 2"),
    "dq1": ("rad/s", "joint velocity 1"),
    "dq2": ("rad/s", "joint velocity 2"),
    "ddq1": ("rad/s^2", "acceleration 1, solved together with lam at this instant"),
    "ddq2": ("rad/s^2", "acceleration 2, solved together with lam at this instant"),
    "theta": ("rad", "reduced coordinate theta = q1 (eq. 2.7)"),
    "dtheta": ("rad/s", "its rate"),
    "theta_d": ("rad", "desired theta (inverse kinematics of phi_d)"),
    "dtheta_d": ("rad/s", "desired rate"),
    "ddtheta_d": ("rad/s^2", "desired acceleration"),
    "e": ("rad", "motion error theta_d - theta (eq. 3.1)"),
    "de": ("rad/s", "its rate"),
    "s": ("rad/s", "filtered error de + Lambda e"),
    "v": ("rad/s", "upsilon = dtheta_d + Lambda e"),
    "dv": ("rad/s^2", "its rate"),
    "lam": ("N/m", "Lagrange multiplier: the contact force (tip force 2 R lam)"),
    "lam_meas": ("N/m", "force the controller measured (lam plus sensor noise; sampled mode: at the last tick)"),
    "lam_d": ("N/m", "desired lambda"),
    "lam_err": ("N/m", "lam_d - lam"),
    "u1": ("N m", "applied generalised force 1 = uc1 + upd1 - uf1 - ur1 (eq. 3.5)"),
    "u2": ("N m", "applied generalised force 2"),
    "uc1": ("N m", "compensator f_hat, component 1"),
    "uc2": ("N m", "compensator f_hat, component 2"),
    "upd1": ("N m", "PD part K_D L s, 1"),
    "upd2": ("N m", "PD part K_D L s, 2"),
    "uf1": ("N m", "force part J^T (lam_d + K_F lam_err), 1 (subtracted)"),
    "uf2": ("N m", "force part, 2 (subtracted)"),
    "ur1": ("N m", "robust term sigma, 1 (subtracted)"),
    "ur2": ("N m", "robust term sigma, 2 (subtracted)"),
    "tau_d1": ("N m", "disturbance torque on q1"),
    "tau_d2": ("N m", "disturbance torque on q2"),
    "x": ("m", "tip x"),
    "y": ("m", "tip y"),
    "h": ("m^2", "constraint residual h(q) (drift)"),
    "W_norm": ("N m", "norm of all conclusions W"),
    "phi": ("rad", "tip polar angle"),
    "phi_d": ("rad", "desired tip polar angle"),
    "F_tip": ("N", "tip normal force 2 R lam"),
    "E1": ("rad/s", "learning signal, component 1 (L s, or force-augmented)"),
    "E2": ("rad/s", "learning signal, component 2"),
}


def signals_markdown() -> str:
    """The signal-table reference as Markdown (for the README)."""
    rows = ["| column | unit | meaning |", "|---|---|---|"]
    rows += [f"| `{k}` | {u} | {m} |" for k, (u, m) in SIG_DOC.items()]
    rows.append("| `ghat_k` | N m | output of neuro-fuzzy subsystem k (k = 1..n_sub; exact compensator: its g_k) |")
    rows.append("| `g_k` | N m | the true g_k (eq. 3.7) of the plant as it is at that time |")
    return "\n".join(rows) + "\n"
