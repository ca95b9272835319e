"""The constrained two-link arm as a model of its own: M q'' + C q' + F + G + tau_d = u + J^T lam, h(q) = 0.

Parameters: the block ``P`` (layout :data:`nfexp.layout.PP`: geometry, Baumgarte constants) and
the segment table ``SEG`` (:data:`nfexp.layout.PLANT_SEGMENTS`: the true a1..a7 from each switch
time on, which is how payloads and parameter changes act).  State q1, q2, dq1, dq2 (rad, rad/s);
inputs u1, u2 (the generalised force in absolute coordinates, N m) and tau_d1, tau_d2; outputs
:data:`nfexp.layout.PO`.

The accelerations and the multiplier are solved *together* at every evaluation from the KKT
system with Baumgarte stabilisation of the constraint (our choice over reduced coordinates:
it is general in the constraint, and its h is an honest measure of drift):

    [ M    -(J^T + D) ] [q''] = [ u - C q' - F - G - tau_d          ]
    [ J     0         ] [lam]   [ -J'q' - 2 alpha J q' - beta^2 h    ]

``D`` is the part of the input that is proportional to lam itself (u = u_0 + D lam).  For the
plant alone D = 0; the continuous closed loop passes the controller's force feedthrough
D = K_F J_c^T, which solves the algebraic loop through the measured force exactly
(:func:`nfexp.sim.loops.closed_loop`).
"""
import math

from ..jit import jit
from ..layout import PO, PP
from .arm import dynamics_terms
from .geometry import circle, elbow_geometry, tip


@jit
def plant_segment(t, SEG, a):
    """The true a1..a7 in force at time t (payloads and parameter changes switch them), into a."""
    row = 0
    for i in range(SEG.shape[0]):
        if t >= SEG[i, 0]:
            row = i
    for j in range(7):
        a[j] = SEG[row, 1 + j]


@jit
def plant_solve(a, P, q1, q2, dq1, dq2, u1, u2, td1, td2, D1, D2):
    """Solve the KKT system above for (ddq1, ddq2, lam, h); lam in N/m (lam J^T is in N m)."""
    M11, M12, M22, Cq1, Cq2, F1, F2, G1, G2 = dynamics_terms(a, q1, q2, dq1, dq2)
    h, J1, J2, Jdq = circle(q1, q2, dq1, dq2, P[PP.l1], P[PP.l2], P[PP.R])
    b1 = u1 - Cq1 - F1 - G1 - td1
    b2 = u2 - Cq2 - F2 - G2 - td2
    al, be = P[PP.alpha], P[PP.beta]
    c = -Jdq - 2.0 * al * (J1 * dq1 + J2 * dq2) - be * be * h
    det = M11 * M22 - M12 * M12
    # y = M^-1 b, z = M^-1 (J^T + D)
    y1 = (M22 * b1 - M12 * b2) / det
    y2 = (M11 * b2 - M12 * b1) / det
    K1 = J1 + D1
    K2 = J2 + D2
    z1 = (M22 * K1 - M12 * K2) / det
    z2 = (M11 * K2 - M12 * K1) / det
    lam = (c - (J1 * y1 + J2 * y2)) / (J1 * z1 + J2 * z2)
    return y1 + lam * z1, y2 + lam * z2, lam, h


@jit
def plant_outputs(xp, P, ddq1, ddq2, lam, h, yp):
    """The plant's outputs (layout PO) at state xp with the solved ddq, lam and h."""
    q1 = xp[0]
    q2 = xp[1]
    yp[PO.q1] = q1
    yp[PO.q2] = q2
    yp[PO.dq1] = xp[2]
    yp[PO.dq2] = xp[3]
    yp[PO.ddq1] = ddq1
    yp[PO.ddq2] = ddq2
    yp[PO.lam] = lam
    xt, yt = tip(q1, q2, P[PP.l1], P[PP.l2])
    yp[PO.x] = xt
    yp[PO.y] = yt
    yp[PO.h] = h
    yp[PO.phi] = math.atan2(yt, xt)
    yp[PO.F_tip] = 2.0 * P[PP.R] * lam


@jit
def plant_derivative(t, xp, u1, u2, td1, td2, P, SEG, a, dxp):
    """dxp = [dq1, dq2, ddq1, ddq2] of the plant alone (D = 0); returns (lam, h)."""
    plant_segment(t, SEG, a)
    ddq1, ddq2, lam, h = plant_solve(a, P, xp[0], xp[1], xp[2], xp[3], u1, u2, td1, td2, 0.0, 0.0)
    dxp[0] = xp[2]
    dxp[1] = xp[3]
    dxp[2] = ddq1
    dxp[3] = ddq2
    return lam, h


@jit
def plant_rk4_step(t, dt, xp, u1, u2, td, P, SEG, a, work):
    """One RK4 step of the plant state xp (in place) under u held; td = tau_d at t, t + dt/2, t + dt.

    ``td`` is a (3, 2) array of the disturbance torques at the three stage times; ``work`` a
    (5, 4) scratch array (stage derivatives and the stage state).
    """
    k1, k2, k3, k4, xs = work[0], work[1], work[2], work[3], work[4]
    h2 = 0.5 * dt
    plant_derivative(t, xp, u1, u2, td[0, 0], td[0, 1], P, SEG, a, k1)
    for i in range(4):
        xs[i] = xp[i] + h2 * k1[i]
    plant_derivative(t + h2, xs, u1, u2, td[1, 0], td[1, 1], P, SEG, a, k2)
    for i in range(4):
        xs[i] = xp[i] + h2 * k2[i]
    plant_derivative(t + h2, xs, u1, u2, td[1, 0], td[1, 1], P, SEG, a, k3)
    for i in range(4):
        xs[i] = xp[i] + dt * k3[i]
    plant_derivative(t + dt, xs, u1, u2, td[2, 0], td[2, 1], P, SEG, a, k4)
    w = dt / 6.0
    for i in range(4):
        xp[i] += w * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@jit
def plant_calculated_parameters(P):
    """Fill the calculatedParameter slots of a plant block (delta, sin/cos, offset; eq. 2.7)."""
    d, sd, cd, off = elbow_geometry(P[PP.l1], P[PP.l2], P[PP.R], P[PP.elbow])
    P[PP.delta] = d
    P[PP.sin_delta] = sd
    P[PP.cos_delta] = cd
    P[PP.theta_offset] = off
