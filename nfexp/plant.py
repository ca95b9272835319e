"""The constrained two-link arm: M q'' + C q' + F + G + tau_d = u + J^T lam, h(q) = 0 (eqs. 2.5-2.6).

Absolute joint angles q1, q2 (rad); u is the generalised force in those coordinates (N m).
Lumped parameters a1..a7 (see :meth:`nfexp.config.Plant.lumped`).

The accelerations and the multiplier are solved *together* at every evaluation from the KKT
system with Baumgarte stabilisation of the constraint (our choice over reduced coordinates:
it is general in the constraint, and its h is an honest measure of drift):

    [ M            -(1 + kappa) J^T ] [q''] = [ u0 - C q' - F - G - tau_d            ]
    [ J             0               ] [lam]   [ -J'q' - 2 alpha J q' - beta^2 h       ]

``kappa`` is the part of the control that is proportional to the *measured* lambda: in the
continuous controller mode u = u0 + K_F J^T lam, so kappa = K_F and the algebraic loop is
solved exactly (../shared/NOTES.md); with a sampled controller the held u is known and kappa = 0.
"""
import math

from .constraints import constraint
from .jit import jit
from .params import ALPHA, BETA


@jit
def dynamics_terms(a, q1, q2, dq1, dq2):
    """M(q) entries and the bias terms C q', F(q'), G(q) of eq. 2.5.

    Returns (M11, M12, M22, Cq1, Cq2, F1, F2, G1, G2) with
    M = [[a1, a2 cos(q2-q1)], [a2 cos(q2-q1), a3]],
    C q' = [-a2 sin(q2-q1) dq2^2, a2 sin(q2-q1) dq1^2], F = [a4 dq1, a5 dq2],
    G = [a6 cos q1, a7 cos q2].
    """
    c21 = math.cos(q2 - q1)
    s21 = math.sin(q2 - q1)
    return (a[0], a[1] * c21, a[2],
            -a[1] * s21 * dq2 * dq2, a[1] * s21 * dq1 * dq1,
            a[3] * dq1, a[4] * dq2,
            a[5] * math.cos(q1), a[6] * math.cos(q2))


@jit
def kkt_solve(a, P, q1, q2, dq1, dq2, u1, u2, td1, td2, kappa):
    """Solve the KKT system above for (ddq1, ddq2, lam, h); lam in N/m (lam J^T is in N m)."""
    M11, M12, M22, Cq1, Cq2, F1, F2, G1, G2 = dynamics_terms(a, q1, q2, dq1, dq2)
    h, J1, J2, Jdq = constraint(q1, q2, dq1, dq2, P)
    b1 = u1 - Cq1 - F1 - G1 - td1
    b2 = u2 - Cq2 - F2 - G2 - td2
    al, be = P[ALPHA], P[BETA]
    c = -Jdq - 2.0 * al * (J1 * dq1 + J2 * dq2) - be * be * h
    det = M11 * M22 - M12 * M12
    # y = M^-1 b, z = M^-1 J^T
    y1 = (M22 * b1 - M12 * b2) / det
    y2 = (M11 * b2 - M12 * b1) / det
    z1 = (M22 * J1 - M12 * J2) / det
    z2 = (M11 * J2 - M12 * J1) / det
    k = 1.0 + kappa
    lam = (c - (J1 * y1 + J2 * y2)) / (k * (J1 * z1 + J2 * z2))
    return y1 + k * lam * z1, y2 + k * lam * z2, lam, h


@jit
def g_functions(a, sin_d, cos_d, delta, theta, dtheta, v, dv):
    """The six components g1..g6 of f (eqs. 3.4, 3.6, 3.7) on the constraint.

    sin_d, cos_d = sin, cos of delta = q1 - q2 (for elbow down, sin_d = sqrt(1 - hc^2), cos_d = hc):
    g1 = (a1 + a2 hc) dv,  g2 = a2 sqrt(1-hc^2) dtheta v,  g3 = a4 dtheta + a6 cos theta,
    g4 = (a2 hc + a3) dv,  g5 = -a2 sqrt(1-hc^2) dtheta v, g6 = a5 dtheta + a7 cos(theta - acos hc).
    """
    return ((a[0] + a[1] * cos_d) * dv,
            a[1] * sin_d * dtheta * v,
            a[3] * dtheta + a[5] * math.cos(theta),
            (a[1] * cos_d + a[2]) * dv,
            -a[1] * sin_d * dtheta * v,
            a[4] * dtheta + a[6] * math.cos(theta - delta))


@jit
def true_params(t, PLANT, out):
    """The plant's a1..a7 in force at time t (payload / parameter changes switch them)."""
    row = 0
    for i in range(PLANT.shape[0]):
        if t >= PLANT[i, 0]:
            row = i
    for j in range(7):
        out[j] = PLANT[row, 1 + j]
