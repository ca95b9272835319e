"""The planar two-link arm in absolute joint angles (eq. 2.5) and the split of f (eqs. 3.4, 3.7).

Lumped parameters a1..a7 (defined from the physical data in :func:`nfexp.models.lumped.lumped_parameters`):
a1 = m1 lc1^2 + I1 + m2 l1^2, a2 = m2 l1 lc2, a3 = m2 lc2^2 + I2, a4 = b1, a5 = b2,
a6 = (m1 lc1 + m2 l1) g, a7 = m2 lc2 g.  The plant uses the true a, the controller its nominal model.
"""
import math

from ..jit import jit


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
def regressor(q1, q2, dq1, dq2, dqr1, dqr2, ddqr1, ddqr2):
    """Slotine and Li's regressor Y(q, q', q'_r, q''_r) of eq. 2.5: M q''_r + C(q, q') q'_r + F(q') + G(q) = Y a.

    With c21 = cos(q2 - q1), s21 = sin(q2 - q1) and the factorisation C(q, q') = [[0, -a2 s21 dq2],
    [a2 s21 dq1, 0]] of C q' (:func:`dynamics_terms`), the rows over a1..a7 are
    Y1 = [q''_r1, c21 q''_r2 - s21 dq2 q'_r2, 0, dq1, 0, cos q1, 0],
    Y2 = [0, c21 q''_r1 + s21 dq1 q'_r1, q''_r2, 0, dq2, 0, cos q2]; returned as (Y1, Y2).
    """
    c21 = math.cos(q2 - q1)
    s21 = math.sin(q2 - q1)
    Y1 = (ddqr1, c21 * ddqr2 - s21 * dq2 * dqr2, 0.0, dq1, 0.0, math.cos(q1), 0.0)
    Y2 = (0.0, c21 * ddqr1 + s21 * dq1 * dqr1, ddqr2, 0.0, dq2, 0.0, math.cos(q2))
    return Y1, Y2
