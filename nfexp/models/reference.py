"""The controller's references: the tip's polar angle phi_d(t) and the desired force lam_d(t).

Both read the controller's parameter block (:data:`nfexp.layout.PC`).  theta_d follows from
phi_d by the inverse kinematics on the constraint, analytically: with delta = q1 - q2 fixed
(eq. 2.7) the tip is l1 e^{i q1} + l2 e^{i (q1 - delta)}, so phi = q1 - theta_offset and

    theta_d = phi_d + theta_offset,  theta_d' = phi_d',  theta_d'' = phi_d''

(:func:`nfexp.models.geometry.elbow_geometry` gives the offset).
"""
import math

from ..jit import jit
from ..layout import FORCE_PROFILES, PATH_MOTIONS, PATH_PROFILES, PC

_FP = FORCE_PROFILES.code
_PP = PATH_PROFILES.code
_PM = PATH_MOTIONS.code


@jit
def profile(kind, tau, accel_fraction):
    """Normalised move p(tau) from 0 to 1 on tau in [0, 1], with dp/dtau and d2p/dtau2.

    quintic 10t^3 - 15t^4 + 6t^5; trapezoidal velocity (accelerating for a fraction
    ``accel_fraction`` of the move, coasting, decelerating as long); cycloidal t - sin(2 pi t)/(2 pi).
    """
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    if kind == _PP.quintic:
        t2 = tau * tau
        t3 = t2 * tau
        return (t3 * (10.0 - 15.0 * tau + 6.0 * t2),
                30.0 * t2 * (1.0 - 2.0 * tau + t2),
                60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2))
    if kind == _PP.trapezoidal:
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
    kind = int(P[PC.path_profile])
    phi0, phi1, T = P[PC.phi_start], P[PC.phi_end], P[PC.path_duration]
    tl = t - P[PC.path_t_start]
    if tl <= 0.0:
        return phi0, 0.0, 0.0
    if int(P[PC.path_motion]) == _PM.periodic:  # forward, dwell, back, dwell, repeat
        dw = P[PC.dwell]
        period = 2.0 * (T + dw)
        tl = tl - period * math.floor(tl / period)
        if tl <= T:
            p, dp, ddp = profile(kind, tl / T, P[PC.accel_fraction])
            sgn = 1.0
            base = phi0
        elif tl <= T + dw:
            return phi1, 0.0, 0.0
        elif tl <= 2.0 * T + dw:
            p, dp, ddp = profile(kind, (tl - T - dw) / T, P[PC.accel_fraction])
            sgn = -1.0
            base = phi1
        else:
            return phi0, 0.0, 0.0
        span = sgn * (phi1 - phi0)
        return base + span * p, span * dp / T, span * ddp / (T * T)
    p, dp, ddp = profile(kind, tl / T, P[PC.accel_fraction])
    span = phi1 - phi0
    return phi0 + span * p, span * dp / T, span * ddp / (T * T)


@jit
def force_ref(t, P):
    """lam_d(t) in lambda units (N/m): constant, quintic ramp (from lam_d_start), step or sine."""
    kind = int(P[PC.force_profile])
    val = P[PC.lam_d_value]
    if kind == _FP.constant:
        return val
    if kind == _FP.quintic_ramp:
        p, _, _ = profile(_PP.quintic, (t - P[PC.force_t_start]) / P[PC.rise_time], 0.25)
        lam0 = P[PC.lam_d_start]
        return lam0 + (val - lam0) * p
    if kind == _FP.step:
        return val if t >= P[PC.force_t_start] else 0.0
    return val + P[PC.force_amplitude] * math.sin(2.0 * math.pi * P[PC.force_frequency] * (t - P[PC.force_t_start]))
