"""Reference trajectories: the tip's polar angle phi_d(t) and the desired force lam_d(t).

theta_d follows from phi_d by the inverse kinematics on the constraint, analytically: with
delta = q1 - q2 fixed (eq. 2.7) the tip is l1 e^{i q1} + l2 e^{i (q1 - delta)}, so
phi = q1 - atan2(l2 sin delta, l1 + l2 cos delta) and

    theta_d = phi_d + atan2(l2 sin delta, l1 + l2 cos delta),  theta_d' = phi_d',  theta_d'' = phi_d''.
"""
import math

import numpy as np

from .jit import jit
from .params import (F_AMP, F_FREQ, F_PROFILE, F_RISE, F_T0, F_VAL, PACC, PATH_MOTION,
                     PATH_PROFILE, PDUR, PDWELL, PHI0, PHI1, PT0, TH_OFF)


@jit
def profile(kind, tau, accel_fraction):
    """Normalised move p(tau) from 0 to 1 on tau in [0, 1], with dp/dtau and d2p/dtau2.

    kind 0 quintic 10t^3 - 15t^4 + 6t^5; 1 trapezoidal velocity (accelerating for a fraction
    ``accel_fraction`` of the move, coasting, decelerating as long); 2 cycloidal t - sin(2 pi t)/(2 pi).
    """
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    if kind == 0:
        t2 = tau * tau
        t3 = t2 * tau
        return (t3 * (10.0 - 15.0 * tau + 6.0 * t2),
                30.0 * t2 * (1.0 - 2.0 * tau + t2),
                60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2))
    if kind == 1:
        fa = accel_fraction
        vmax = 1.0 / (1.0 - fa)
        acc = vmax / fa
        if tau < fa:
            return 0.5 * acc * tau * tau, acc * tau, acc
        if tau <= 1.0 - fa:
            return 0.5 * acc * fa * fa + vmax * (tau - fa), vmax, 0.0
        r = 1.0 - tau
        return 1.0 - 0.5 * acc * r * r, acc * r, -acc
    w = 2.0 * math.pi
    return tau - math.sin(w * tau) / w, 1.0 - math.cos(w * tau), w * math.sin(w * tau)


@jit
def path_ref(t, P):
    """phi_d, phi_d', phi_d'' (rad, rad/s, rad/s^2) of the tip's polar angle at time t."""
    kind = int(P[PATH_PROFILE])
    phi0, phi1, T = P[PHI0], P[PHI1], P[PDUR]
    tl = t - P[PT0]
    if tl <= 0.0:
        return phi0, 0.0, 0.0
    if int(P[PATH_MOTION]) == 1:  # periodic: forward, dwell, back, dwell, repeat
        dw = P[PDWELL]
        period = 2.0 * (T + dw)
        tl = tl - period * math.floor(tl / period)
        if tl <= T:
            p, dp, ddp = profile(kind, tl / T, P[PACC])
            sgn = 1.0
            base = phi0
        elif tl <= T + dw:
            return phi1, 0.0, 0.0
        elif tl <= 2.0 * T + dw:
            p, dp, ddp = profile(kind, (tl - T - dw) / T, P[PACC])
            sgn = -1.0
            base = phi1
        else:
            return phi0, 0.0, 0.0
        span = sgn * (phi1 - phi0)
        return base + span * p, span * dp / T, span * ddp / (T * T)
    p, dp, ddp = profile(kind, tl / T, P[PACC])
    span = phi1 - phi0
    return phi0 + span * p, span * dp / T, span * ddp / (T * T)


@jit
def theta_ref(t, P):
    """theta_d, theta_d', theta_d'' by the analytic inverse kinematics above."""
    phi, dphi, ddphi = path_ref(t, P)
    return phi + P[TH_OFF], dphi, ddphi


@jit
def force_ref(t, P):
    """lam_d(t) in lambda units (N/m): constant, quintic ramp, step or sine."""
    kind = int(P[F_PROFILE])
    val = P[F_VAL]
    if kind == 0:
        return val
    if kind == 1:
        p, _, _ = profile(0, (t - P[F_T0]) / P[F_RISE], 0.25)
        return val * p
    if kind == 2:
        return val if t >= P[F_T0] else 0.0
    return val + P[F_AMP] * math.sin(2.0 * math.pi * P[F_FREQ] * (t - P[F_T0]))


def reference_table(P: np.ndarray, t: np.ndarray) -> np.ndarray:
    """theta_d, theta_d', theta_d'', lam_d at the times t (rows), for tables and plots."""
    out = np.empty((len(t), 4))
    for i, ti in enumerate(t):
        out[i, :3] = theta_ref(float(ti), P)
        out[i, 3] = force_ref(float(ti), P)
    return out


def signal_ranges(exp) -> dict[str, tuple[float, float]]:
    """Default spread of the membership-function centres for each input signal.

    Spans are taken over the whole move (one period for periodic motion), independent of
    simulation.t_end.  theta (and theta_d) span the reference's theta_d; velocities (dtheta, v,
    dtheta_d) span +-max|theta_d'|; accelerations (dv, ddtheta_d) +-max|theta_d''|; e: +-0.05 rad;
    de, s: +-0.2 rad/s.  Degenerate spans get a floor (0.1 rad, 0.05 rad/s, 0.05 rad/s^2).
    """
    from .params import pack_reference_only

    P = pack_reference_only(exp)
    pa = exp.reference.path
    # the whole move (one period if periodic), whatever simulation.t_end: the rule base of a
    # shortened run is the rule base of the full one
    t_span = pa.t_start + (pa.duration if pa.motion == "point_to_point" else 2.0 * (pa.duration + pa.dwell))
    t = np.linspace(0.0, t_span, max(201, int(t_span * 200) + 1))
    tab = reference_table(P, t)
    th_lo, th_hi = float(tab[:, 0].min()), float(tab[:, 0].max())
    if th_hi - th_lo < 0.2:
        mid = 0.5 * (th_lo + th_hi)
        th_lo, th_hi = mid - 0.1, mid + 0.1
    vmax = max(float(np.abs(tab[:, 1]).max()), 0.05)
    amax = max(float(np.abs(tab[:, 2]).max()), 0.05)
    r = lambda x: round(x, 6)  # noqa: E731 - keep the resolved file readable
    th = (r(th_lo), r(th_hi))
    vel = (r(-vmax), r(vmax))
    acc = (r(-amax), r(amax))
    return {"theta": th, "theta_d": th, "dtheta": vel, "v": vel, "dtheta_d": vel,
            "dv": acc, "ddtheta_d": acc, "e": (-0.05, 0.05), "de": (-0.2, 0.2), "s": (-0.2, 0.2)}
