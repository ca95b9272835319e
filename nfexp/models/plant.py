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
from .disturbances import disturbance_on, step_piece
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
def tangent_jacobian(q1, q2, l1, l2):
    """d s / d q of the tip's arc length along its circle |tip| = r: r d phi / d q (phi the polar angle), and r.

    With the tip p = (x, y) = (l1 cos q1 + l2 cos q2, l1 sin q1 + l2 sin q2) (eq. 2.1),
    d phi / d q_i = (x d y/d q_i - y d x/d q_i) / r^2, so the tangential generalised force of a
    force F_t along t = (-y, x) / r is F_t r d phi / d q (in N m); the sliding speed is v_t = T . dq.
    """
    x, y = tip(q1, q2, l1, l2)
    r = math.sqrt(x * x + y * y)
    T1 = l1 * (x * math.cos(q1) + y * math.sin(q1)) / r
    T2 = l2 * (x * math.cos(q2) + y * math.sin(q2)) / r
    return T1, T2, r


@jit
def normal_force(P, pen, dpen):
    """The compliant surface's normal force F_n >= 0 (N) from the penetration delta = R - r and its rate.

    linear:        F_n = max(0, k delta + c delta')                 (delta > 0, else 0)
    Hunt-Crossley: F_n = max(0, k delta^n (1 + 3/2 alpha delta'))   (delta > 0, else 0)
    """
    if pen <= 0.0:
        return 0.0
    if P[PP.contact_law] == 0.0:
        f = P[PP.stiffness] * pen + P[PP.damping] * dpen
    else:
        f = P[PP.stiffness] * pen ** P[PP.exponent] * (1.0 + 1.5 * P[PP.dissipation] * dpen)
    return f if f > 0.0 else 0.0


@jit
def plant_solve(a, P, q1, q2, dq1, dq2, u1, u2, td1, td2, D1, D2):
    """Solve the plant for (ddq1, ddq2, lam, h); lam in N/m (lam J^T is in N m).

    Rigid contact: the KKT system above, with friction F_t = -(mu F_n tanh(v_t / v_stick) +
    c_v v_t), F_n = 2 r |lam|, along the tip's tangent (the Coulomb part is linear in lam once its
    sign is known: solved with lam >= 0 assumed, again with lam < 0 if that was wrong).
    Compliant contact: the arm is free and the surface pushes with F_n(delta, delta') >= 0
    (:func:`normal_force`) along the outward normal, M q'' = b + F_n dr/dq + F_t T + D lam with
    dr/dq = J / (2 r) and lam = F_n / (2 R) (what the controller measures, in its unit).
    """
    M11, M12, M22, Cq1, Cq2, F1, F2, G1, G2 = dynamics_terms(a, q1, q2, dq1, dq2)
    h, J1, J2, Jdq = circle(q1, q2, dq1, dq2, P[PP.l1], P[PP.l2], P[PP.R])
    b1 = u1 - Cq1 - F1 - G1 - td1
    b2 = u2 - Cq2 - F2 - G2 - td2
    det = M11 * M22 - M12 * M12
    mu = P[PP.mu]
    cv = P[PP.viscous]
    friction = mu > 0.0 or cv > 0.0
    T1 = T2 = vt = 0.0
    r = P[PP.R]
    if friction or P[PP.contact] != 0.0:
        T1, T2, r = tangent_jacobian(q1, q2, P[PP.l1], P[PP.l2])
        vt = T1 * dq1 + T2 * dq2
    if P[PP.contact] != 0.0:
        R = P[PP.R]
        pen = R - r
        dpen = -(J1 * dq1 + J2 * dq2) / (2.0 * r)
        Fn = normal_force(P, pen, dpen)
        lam = Fn / (2.0 * R)
        Ft = 0.0
        if friction and Fn > 0.0:
            Ft = -(mu * Fn * math.tanh(vt / P[PP.v_stick]) + cv * vt)
        Q1 = b1 + Fn * J1 / (2.0 * r) + Ft * T1 + D1 * lam
        Q2 = b2 + Fn * J2 / (2.0 * r) + Ft * T2 + D2 * lam
        return (M22 * Q1 - M12 * Q2) / det, (M11 * Q2 - M12 * Q1) / det, lam, h
    al, be = P[PP.alpha], P[PP.beta]
    c = -Jdq - 2.0 * al * (J1 * dq1 + J2 * dq2) - be * be * h
    K1 = J1 + D1
    K2 = J2 + D2
    if friction:
        b1 -= cv * vt * T1
        b2 -= cv * vt * T2
    # y = M^-1 b, z = M^-1 (J^T + D - friction per unit lam)
    y1 = (M22 * b1 - M12 * b2) / det
    y2 = (M11 * b2 - M12 * b1) / det
    sg = 1.0
    for _ in range(2):
        if friction:
            w = 2.0 * r * mu * math.tanh(vt / P[PP.v_stick]) * sg
            K1 = J1 + D1 - w * T1
            K2 = J2 + D2 - w * T2
        z1 = (M22 * K1 - M12 * K2) / det
        z2 = (M11 * K2 - M12 * K1) / det
        lam = (c - (J1 * y1 + J2 * y2)) / (J1 * z1 + J2 * z2)
        if not friction or mu == 0.0 or lam * sg >= 0.0:
            break
        sg = -1.0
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
    yp[PO.lam_sensor] = lam    # an ideal sensor; its low-pass state is the loop's (run_sampled) or the FMU's


@jit
def plant_derivative(xp, u1, u2, td1, td2, P, a, dxp):
    """dxp = [dq1, dq2, ddq1, ddq2] of the plant alone (D = 0) with the true a1..a7 in a; returns (lam, h)."""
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
    (5, 4) scratch array (stage derivatives and the stage state).  The step is one piece without
    events inside (:func:`plant_step` cuts a step at them): the plant segment is the one in force at
    its midpoint t + dt/2, for all four stages (so the end stage sees the left limit of a switch at
    t + dt); ``td`` must be taken on the same side (:func:`nfexp.models.disturbances.disturbance_on`).
    """
    k1, k2, k3, k4, xs = work[0], work[1], work[2], work[3], work[4]
    h2 = 0.5 * dt
    plant_segment(t + h2, SEG, a)
    plant_derivative(xp, u1, u2, td[0, 0], td[0, 1], P, a, k1)
    for i in range(4):
        xs[i] = xp[i] + h2 * k1[i]
    plant_derivative(xs, u1, u2, td[1, 0], td[1, 1], P, a, k2)
    for i in range(4):
        xs[i] = xp[i] + h2 * k2[i]
    plant_derivative(xs, u1, u2, td[1, 0], td[1, 1], P, a, k3)
    for i in range(4):
        xs[i] = xp[i] + dt * k3[i]
    plant_derivative(xs, u1, u2, td[2, 0], td[2, 1], P, a, k4)
    w = dt / 6.0
    for i in range(4):
        xp[i] += w * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@jit
def plant_step(t, dt, xp, u1, u2, td, P, SEG, a, work, DIST, NOISE, noise_dt, noise_k0, tdh1, tdh2):
    """The plant's step over dt under u held: one RK4 step, or constraint.compliant.substeps RK4 steps
    of dt / substeps (a stiff contact), each cut into pieces at the events inside it
    (:func:`nfexp.models.disturbances.step_piece`: torque events switching, plant segments starting).
    Each piece's stages take tau_d (the disturbances of DIST, NOISE plus the held tau_d inputs tdh1,
    tdh2: a co-simulation plant's; 0 in nfexp run) and the segment on its interior's side of the
    events, so its end stage sees the left limit.  ``td`` is scratch ((3, 2))."""
    ns = int(P[PP.contact_substeps])
    if ns < 1:
        ns = 1
    hs = dt / ns
    for j in range(ns):
        tj = t + j * hs
        s = tj
        while True:
            e, h, tb, last = step_piece(s, tj, hs, DIST, SEG, True)
            for k in range(3):
                td1, td2, _ = disturbance_on(s + 0.5 * k * h, tb, DIST, NOISE, noise_dt, noise_k0)
                td[k, 0] = td1 + tdh1
                td[k, 1] = td2 + tdh2
            plant_rk4_step(s, h, xp, u1, u2, td, P, SEG, a, work)
            if last:
                break
            s = e


@jit
def sensor_lowpass(P, dt, lam_s, lam):
    """The force sensor over one step dt with lam held (exact for a first-order low-pass of bandwidth
    f_b = constraint.sensor_bandwidth, Hz): lam_s' = a lam_s + (1 - a) lam, a = exp(-2 pi f_b dt)."""
    a_s = math.exp(-2.0 * math.pi * P[PP.sensor_bandwidth] * dt)
    return a_s * lam_s + (1.0 - a_s) * lam


@jit
def plant_calculated_parameters(P):
    """Fill the calculatedParameter slots of a plant block (delta, sin/cos, offset; eq. 2.7)."""
    d, sd, cd, off = elbow_geometry(P[PP.l1], P[PP.l2], P[PP.R], P[PP.elbow])
    P[PP.delta] = d
    P[PP.sin_delta] = sd
    P[PP.cos_delta] = cd
    P[PP.theta_offset] = off
