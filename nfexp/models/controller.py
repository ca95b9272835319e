"""The hybrid position/force controller as a model of its own (eqs. 3.1, 3.5, 4.6-4.10).

The controller has its own parameter block ``P`` (layout :data:`nfexp.layout.PC`: its nominal
model, gains, rates, robust constants and both references), its rule-base structure ``NF``
(:data:`nfexp.layout.NF`), its state ``z = [W, c, r]`` and its inputs q1, q2, dq1, dq2 and the
measured force lam.  Two functions are the whole model; every loop (continuous, sampled, the
co-simulation master, the C FMU) calls these and nothing else:

* :func:`controller_outputs`    - y = outputs(t, inputs, z): the references theta_d and lam_d,
  the tracking signals (eq. 3.1), the compensator f_hat (eq. 4.6), the control u and its parts
  (eq. 3.5, robust term eq. 4.10), the learning signal E; layout :data:`nfexp.layout.CO`, then
  one ghat_k per subsystem;
* :func:`controller_derivative` - dz/dt (eqs. 4.8-4.9) at the point of the last outputs call.

:func:`controller_outputs` runs in two stages, :func:`controller_motion` (everything that does not
depend on the measured force) and :func:`controller_force` (the force law and E, which do).  The
outputs are affine in the measured force, du/dlam = K_F J^T (:func:`force_feedthrough`); the
continuous loop uses the two stages to close that algebraic loop exactly
(:func:`nfexp.sim.loops.closed_loop`).

Sign conventions of the logged parts: u = uc + upd - uf - ur with uc = f_hat, upd = K_D L s,
uf = J^T (lam_d + K_F lam_tilde), ur = sigma, L = [1, 1]^T on the circle (eq. 2.8).

The robust term, whose D and Y the paper leaves open, is sigma = -K_z (||W|| + W_max) Ls /
(||Ls|| + eps) (our choice: a smoothed sliding term scaled by the current weight norm).
"""
import math

from ..jit import jit
from ..layout import CO, CO_N, COMPENSATORS, NF as NFC, PC, RW, TRACKING
from .arm import dynamics_terms, g_functions, regressor
from .fuzzy import premises, rule_blocks
from .geometry import circle, elbow_geometry
from .reference import force_ref, path_ref

SQRT2 = math.sqrt(2.0)
_COMP = COMPENSATORS.code
_TR = TRACKING.index


@jit
def tracking_signals(t, q1, dq1, P, y):
    """The references and eq. 3.1 with theta = q1 (eq. 2.7), into y (layout CO).

    e = theta_d - theta, s = de + Lambda e, v = dtheta_d + Lambda e, dv = ddtheta_d + Lambda de,
    theta_d = phi_d + theta_offset (the controller's inverse kinematics), lam_d = lam_d(t).
    """
    phi_d, dphi_d, ddphi_d = path_ref(t, P)
    theta_d = phi_d + P[PC.theta_offset]
    lam = P[PC.Lambda]
    e = theta_d - q1
    de = dphi_d - dq1
    y[CO.theta] = q1
    y[CO.dtheta] = dq1
    y[CO.v] = dphi_d + lam * e
    y[CO.dv] = ddphi_d + lam * de
    y[CO.e] = e
    y[CO.de] = de
    y[CO.s] = de + lam * e
    y[CO.theta_d] = theta_d
    y[CO.dtheta_d] = dphi_d
    y[CO.ddtheta_d] = ddphi_d
    y[CO.phi_d] = phi_d
    y[CO.lam_d] = force_ref(t, P)


@jit
def compensator(z, P, NF, Rw, y):
    """f_hat = [f_nf1, f_nf2] (eq. 4.6); writes each subsystem's ghat_k to y[CO_N + k].

    P[PC.compensator]: none (f_hat = 0), exact (the nominal f of eq. 3.4, split as g1..g6),
    neuro_fuzzy (each subsystem's W^T Phi on its two input signals, eq. 4.2), rbf (the same
    Gaussian basis, eq. 4.5, normalised per subsystem when P[PC.normalise] = 1).  The regressor law
    is :func:`regressor_compensator` (it reads q2, dq2 too).
    """
    comp = int(P[PC.compensator])
    n_sub = NF.shape[0]
    f1 = 0.0
    f2 = 0.0
    if comp == _COMP.none:
        for k in range(n_sub):
            y[CO_N + k] = 0.0
        return f1, f2
    if comp == _COMP.exact:
        g = g_functions(P[PC.a1:PC.a7 + 1], P[PC.sin_delta], P[PC.cos_delta], P[PC.delta],
                        y[_TR.theta], y[_TR.dtheta], y[_TR.v], y[_TR.dv])
        for k in range(n_sub):
            y[CO_N + k] = g[NF[k, NFC.target]]
        return g[0] + g[1] + g[2], g[3] + g[4] + g[5]
    for k in range(n_sub):
        first = NF[k, NFC.first]
        x1 = y[NF[k, NFC.input1]]
        x2 = y[NF[k, NFC.input2]]
        for j in range(first, first + NF[k, NFC.n1] * NF[k, NFC.n2]):
            Rw[RW.x1, j] = x1
            Rw[RW.x2, j] = x2
    premises(z, Rw)
    if comp == _COMP.rbf and P[PC.normalise] != 0.0:
        normalise_basis(NF, Rw)
    for k in range(n_sub):
        first = NF[k, NFC.first]
        gk = 0.0
        for j in range(first, first + NF[k, NFC.n1] * NF[k, NFC.n2]):
            gk += z[j] * Rw[RW.phi, j]
        y[CO_N + k] = gk
        if NF[k, NFC.output] == 0:
            f1 += gk
        else:
            f2 += gk
    return f1, f2


@jit
def normalise_basis(NF, Rw):
    """rbf with normalise: phi_j <- phi_j / sum_(rules of its subsystem) phi (fuzzy basis functions).

    A sum below 1e-300 leaves the subsystem's phi as they are (no basis function is active)."""
    for k in range(NF.shape[0]):
        first = NF[k, NFC.first]
        last = first + NF[k, NFC.n1] * NF[k, NFC.n2]
        acc = 0.0
        for j in range(first, last):
            acc += Rw[RW.phi, j]
        if acc > 1e-300:
            for j in range(first, last):
                Rw[RW.phi, j] = Rw[RW.phi, j] / acc


@jit
def regressor_compensator(q1, q2, dq1, dq2, z, P, NF, Rw, y):
    """Slotine-Li: f_hat = Y(q, q', q'_r, q''_r) a_hat with q'_r = L v, q''_r = L dv (eqs. 2.5, 3.1).

    a_hat is z[0:7] (the first seven slots of the W block); Y's rows go to the workspace,
    Rw[x1, i] = Y_1i and Rw[x2, i] = Y_2i (i = 0..6), for :func:`controller_derivative`.  ghat_k is
    the term group of Y a_hat that g_k (eq. 3.7) is on the constraint: g1 = a1 q''_r1 + a2 c21 q''_r2,
    g2 = -a2 s21 dq2 q'_r2, g3 = a4 dq1 + a6 cos q1, g4 = a2 c21 q''_r1 + a3 q''_r2, g5 = a2 s21 dq1 q'_r1,
    g6 = a5 dq2 + a7 cos q2.
    """
    v = y[_TR.v]
    dv = y[_TR.dv]
    Y1, Y2 = regressor(q1, q2, dq1, dq2, v, v, dv, dv)
    f1 = 0.0
    f2 = 0.0
    for i in range(7):
        Rw[RW.x1, i] = Y1[i]
        Rw[RW.x2, i] = Y2[i]
        f1 += Y1[i] * z[i]
        f2 += Y2[i] * z[i]
    c21 = math.cos(q2 - q1)
    s21 = math.sin(q2 - q1)
    g = (z[0] * dv + z[1] * c21 * dv, -z[1] * s21 * dq2 * v, z[3] * dq1 + z[5] * math.cos(q1),
         z[1] * c21 * dv + z[2] * dv, z[1] * s21 * dq1 * v, z[4] * dq2 + z[6] * math.cos(q2))
    for k in range(NF.shape[0]):
        y[CO_N + k] = g[NF[k, NFC.target]]
    return f1, f2


@jit
def weight_norm(z):
    """||W_hat|| (Frobenius norm of all conclusions: the W block of z)."""
    acc = 0.0
    for j in range(z.shape[0] // 5):
        acc += z[j] * z[j]
    return math.sqrt(acc)


@jit
def controller_motion(t, q1, q2, dq1, dq2, z, P, NF, Rw, y):
    """Stage 1 of the outputs: references, tracking signals, the controller's J, f_hat, ||W||."""
    tracking_signals(t, q1, dq1, P, y)
    _, J1, J2, _ = circle(q1, q2, dq1, dq2, P[PC.l1], P[PC.l2], P[PC.R])
    y[CO.J1] = J1
    y[CO.J2] = J2
    if int(P[PC.compensator]) == _COMP.regressor:
        f1, f2 = regressor_compensator(q1, q2, dq1, dq2, z, P, NF, Rw, y)
    else:
        f1, f2 = compensator(z, P, NF, Rw, y)
    y[CO.uc1] = f1
    y[CO.uc2] = f2
    y[CO.W_norm] = weight_norm(z)


@jit
def force_lowpass(P, T, lam_f, lam_meas):
    """The force law's first-order low-pass (controller.force_filter f_c, Hz) at the controller's ticks
    of period T (s): f_k = b f_(k-1) + (1 - b) lam_meas,k with b = exp(-2 pi f_c T) (exact for lam held
    over a period); the law reads f_k in place of lam_meas (N/m).  The filter starts settled, f_0 = lam_meas,0."""
    b = math.exp(-2.0 * math.pi * P[PC.force_filter] * T)
    return b * lam_f + (1.0 - b) * lam_meas


@jit
def nominal_motion(P, q1, q2, dq1, dq2, u1, u2):
    """The controller's own model of the arm on the rigid circle: eq. 2.5 with its nominal a1..a7 and no
    disturbance, M q'' = u - C q' - F - G + J^T lam, and the constraint's acceleration (eq. 2.4)
    J q'' = -J' q' (no stabilisation), solved together: (q1'', q2'' [rad/s^2], lam [N/m])."""
    M11, M12, M22, Cq1, Cq2, F1, F2, G1, G2 = dynamics_terms(P[PC.a1:PC.a7 + 1], q1, q2, dq1, dq2)
    _, J1, J2, Jdq = circle(q1, q2, dq1, dq2, P[PC.l1], P[PC.l2], P[PC.R])
    b1 = u1 - Cq1 - F1 - G1
    b2 = u2 - Cq2 - F2 - G2
    det = M11 * M22 - M12 * M12
    y1 = (M22 * b1 - M12 * b2) / det
    y2 = (M11 * b2 - M12 * b1) / det
    z1 = (M22 * J1 - M12 * J2) / det
    z2 = (M11 * J2 - M12 * J1) / det
    lam = (-Jdq - (J1 * y1 + J2 * y2)) / (J1 * z1 + J2 * z2)
    return y1 + lam * z1, y2 + lam * z2, lam


@jit
def predict_inputs(P, T, q1, q2, dq1, dq2, lam_meas, u1, u2, v1, v2, x):
    """The one-step predictor of the delay-compensated law (controller.delay_compensation: predictor).

    With one period T [s] of delay, what the law computes at t_k is applied over [t_k+1, t_k+2), while
    the plant moves over [t_k, t_k+1) under the control u (N m) computed at the last tick, which the
    controller holds.  So the law reads its inputs advanced to t_k+1 and its references at t_k+1: the
    state predictor of A. Z. Manitius and A. W. Olbrot ("Finite spectrum assignment problem for systems
    with delays", IEEE Trans. Automatic Control 24, 1979) for a delay of one period, with the measured
    force corrected as in Smith's predictor (O. J. M. Smith, "Closer control of loops with dead time",
    Chem. Eng. Progress 53, 1957): q, q' by one RK4 step of T of
    :func:`nominal_motion` under u from the measured q, q'; lam by the model's change added to the
    measurement, lam_hat = lam_model(x_hat, u) + (lam_meas - lam_model(x, v)), v the control the force
    was measured under (held over [t_k-1, t_k)), so a model error that is constant over a period cancels.
    Writes x = [q1, q2, dq1, dq2, lam] at t_k + T (rad, rad/s, N/m)."""
    h2 = 0.5 * T
    a1, a2, _ = nominal_motion(P, q1, q2, dq1, dq2, u1, u2)
    p1, p2, w1, w2 = q1 + h2 * dq1, q2 + h2 * dq2, dq1 + h2 * a1, dq2 + h2 * a2
    b1, b2, _ = nominal_motion(P, p1, p2, w1, w2, u1, u2)
    r1, r2, s1, s2 = q1 + h2 * w1, q2 + h2 * w2, dq1 + h2 * b1, dq2 + h2 * b2
    c1, c2, _ = nominal_motion(P, r1, r2, s1, s2, u1, u2)
    e1, e2, f1, f2 = q1 + T * s1, q2 + T * s2, dq1 + T * c1, dq2 + T * c2
    d1, d2, _ = nominal_motion(P, e1, e2, f1, f2, u1, u2)
    x[0] = q1 + T / 6.0 * (dq1 + 2.0 * w1 + 2.0 * s1 + f1)
    x[1] = q2 + T / 6.0 * (dq2 + 2.0 * w2 + 2.0 * s2 + f2)
    x[2] = dq1 + T / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
    x[3] = dq2 + T / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
    lam_now = nominal_motion(P, q1, q2, dq1, dq2, v1, v2)[2]
    lam_next = nominal_motion(P, x[0], x[1], x[2], x[3], u1, u2)[2]
    x[4] = lam_next + (lam_meas - lam_now)


@jit
def controller_force(lam_meas, P, y):
    """Stage 2 of the outputs: eq. 3.5 and the learning signal, from stage 1 and the measured force.

    u = f_hat + K_D L s - J^T (lam_d + K_F lam_tilde) - sigma, lam_tilde = lam_d - lam_meas,
    sigma = -K_z (||W|| + W_max) L s / (||L s|| + eps) (eq. 4.10, our choice of D and Y);
    E = L s - kappa_F J^T lam_tilde with kappa_F = gamma (1 + K_F) / k_D (gamma = 0: the paper's law,
    E = L s; k_D the mean K_D entry): in quasi-steady state E ~ (P_L f_err + gamma P_J f_err) / k_D, so
    the normal part of the model error is learnt too.  (With K_D = 0, kappa_F = 0 and the force term
    is left out; the config refuses that for a learning rule base.)
    """
    s = y[CO.s]
    lam_d = y[CO.lam_d]
    J1 = y[CO.J1]
    J2 = y[CO.J2]
    upd1 = P[PC.K_D1] * s
    upd2 = P[PC.K_D2] * s
    lam_t = lam_d - lam_meas
    lam_f = lam_d + P[PC.K_F] * lam_t
    uf1 = J1 * lam_f
    uf2 = J2 * lam_f
    n_ls = SQRT2 * abs(s)
    gain = P[PC.K_z] * (y[CO.W_norm] + P[PC.W_max]) / (n_ls + P[PC.eps])
    ur1 = -gain * s
    ur2 = -gain * s
    y[CO.lam_tilde] = lam_t
    y[CO.lam_meas] = lam_meas
    y[CO.upd1] = upd1
    y[CO.upd2] = upd2
    y[CO.uf1] = uf1
    y[CO.uf2] = uf2
    y[CO.ur1] = ur1
    y[CO.ur2] = ur2
    y[CO.u1] = y[CO.uc1] + upd1 - uf1 - ur1
    y[CO.u2] = y[CO.uc2] + upd2 - uf2 - ur2
    # no branch here: kappa_F (gamma (1 + K_F) / k_D, or 0) is decided once, in the calculated
    # parameters, so C and Python cannot take different ways
    k = P[PC.kappa_F] * lam_t
    y[CO.E1] = s - k * J1
    y[CO.E2] = s - k * J2


@jit
def force_feedthrough(P, y):
    """du/dlam_meas = K_F J^T (the controller's J, from stage 1): u is affine in the measured force."""
    return P[PC.K_F] * y[CO.J1], P[PC.K_F] * y[CO.J2]


@jit
def controller_outputs(t, q1, q2, dq1, dq2, lam_meas, z, P, NF, Rw, y):
    """The controller's outputs y (layout CO, then ghat_k) from its inputs, parameters and state.

    ``Rw`` is its workspace (layout RW: the premises and their derivatives at this point, reused
    by :func:`controller_derivative`).  The output ``phase`` is 1 (contact: the hybrid law's outputs;
    the approach phase on top, :func:`nfexp.sim.loops.approach_law`, sets its own).
    """
    controller_motion(t, q1, q2, dq1, dq2, z, P, NF, Rw, y)
    controller_force(lam_meas, P, y)
    y[CO.phase] = 1.0


@jit
def controller_derivative(z, P, NF, Rw, y, dz):
    """dz/dt of the rule base (eqs. 4.8-4.9), rule by rule, at the last outputs call.

    With E (y[E1] or y[E2], by the rule's output) in place of L s and the e-modification on ||L s||:
    dW_j  = F_W [(phi_j - A_j^T r_j - B_j^T c_j) E - k ||Ls|| w_j]
    dr_ji = F_r [dphi_j/dr_ji w_j E - k ||Ls|| r_ji]
    dc_ji = F_c [dphi_j/dc_ji w_j E - k ||Ls|| c_ji]
    Each class can be switched off (adapt_W, adapt_c, adapt_r); rbf: :func:`rbf_derivative`;
    regressor: :func:`regressor_derivative`; with none or exact nothing adapts.
    """
    NR = Rw.shape[1]
    comp = int(P[PC.compensator])
    if comp != _COMP.neuro_fuzzy and comp != _COMP.rbf:
        for i in range(5 * NR):
            dz[i] = 0.0
        if comp == _COMP.regressor:
            regressor_derivative(z, P, Rw, y, dz)
        return
    if comp == _COMP.rbf:
        rbf_derivative(z, P, NF, Rw, y, dz)
        return
    fw = P[PC.F_W] * P[PC.adapt_W]
    fc = P[PC.F_c] * P[PC.adapt_c]
    fr = P[PC.F_r] * P[PC.adapt_r]
    ke = P[PC.k] * (SQRT2 * abs(y[CO.s]))
    for k in range(NF.shape[0]):
        Ek = y[CO.E1] if NF[k, NFC.output] == 0 else y[CO.E2]
        first = NF[k, NFC.first]
        for j in range(first, first + NF[k, NFC.n1] * NF[k, NFC.n2]):
            Rw[RW.E, j] = Ek
    W = z[0:NR]
    c1, c2, r1, r2 = rule_blocks(z, NR)
    dW = dz[0:NR]
    dc1, dc2, dr1, dr2 = rule_blocks(dz, NR)
    phi = Rw[RW.phi]
    A1 = Rw[RW.dphi_dr1]
    A2 = Rw[RW.dphi_dr2]
    B1 = Rw[RW.dphi_dc1]
    B2 = Rw[RW.dphi_dc2]
    E = Rw[RW.E]
    for j in range(NR):
        w = W[j]
        lin = (phi[j] - (A1[j] * r1[j] + A2[j] * r2[j])) - (B1[j] * c1[j] + B2[j] * c2[j])
        dW[j] = fw * (lin * E[j] - ke * w)
        dr1[j] = fr * (A1[j] * w * E[j] - ke * r1[j])
        dr2[j] = fr * (A2[j] * w * E[j] - ke * r2[j])
        dc1[j] = fc * (B1[j] * w * E[j] - ke * c1[j])
        dc2[j] = fc * (B2[j] * w * E[j] - ke * c2[j])


@jit
def rbf_derivative(z, P, NF, Rw, y, dz):
    """The RBF network's weights: dw_j = F_W [phi_j E - k ||Ls|| w_j] (eq. 4.8 with the centres and
    widths held, so without its linearisation terms; phi_j normalised when P[PC.normalise] = 1);
    centres and widths do not move (dc = dr = 0)."""
    NR = Rw.shape[1]
    fw = P[PC.F_W] * P[PC.adapt_W]
    ke = P[PC.k] * (SQRT2 * abs(y[CO.s]))
    for i in range(NR, 5 * NR):
        dz[i] = 0.0
    for k in range(NF.shape[0]):
        Ek = y[CO.E1] if NF[k, NFC.output] == 0 else y[CO.E2]
        first = NF[k, NFC.first]
        for j in range(first, first + NF[k, NFC.n1] * NF[k, NFC.n2]):
            dz[j] = fw * (Rw[RW.phi, j] * Ek - ke * z[j])


@jit
def regressor_derivative(z, P, Rw, y, dz):
    """Slotine-Li adaptation: d a_hat / dt = Gamma [Y^T E - sigma_a (a_hat - a)], then the projection.

    In this code's sign convention (e = theta_d - theta, so s = -(q' - q'_r) of Slotine and Li) the
    law a_hat' = -Gamma Y^T (q' - q'_r) reads +Gamma Y^T L s, the sign of eq. 4.8 (dW = F_W Phi L s);
    E (L s, or force-augmented) takes L s's place.  sigma_a leaks a_hat towards the nominal model's a
    (P[a1..a7]).  Projection: a component at or beyond its bound [a_lo, a_hi] may only move inwards
    (its rate is set to 0 otherwise), so a_hat stays inside the bounds it starts in.  Rows go to
    dz[0:7]; Y is in the workspace (Rw[x1], Rw[x2], from :func:`regressor_compensator`).
    """
    E1 = y[CO.E1]
    E2 = y[CO.E2]
    sg = P[PC.sigma_a]
    for i in range(7):
        acc = 0.0
        for j in range(7):
            d = Rw[RW.x1, j] * E1 + Rw[RW.x2, j] * E2 - sg * (z[j] - P[PC.a1 + j])
            acc += P[PC.Gamma11 + 7 * i + j] * d
        if (z[i] >= P[PC.a_hi1 + i] and acc > 0.0) or (z[i] <= P[PC.a_lo1 + i] and acc < 0.0):
            acc = 0.0
        dz[i] = acc


@jit
def controller_calculated_parameters(P):
    """Fill the calculatedParameter slots of a controller block from its parameters.

    delta, sin delta, cos delta, theta_offset (eq. 2.7, the nominal geometry), the mean K_D k_D and
    the force-augmented learning gain kappa_F = gamma (1 + K_F) / k_D of :func:`controller_force`
    (0 when gamma = 0 or k_D <= 0: the law's one decision, made here, once per parameter set).
    """
    d, sd, cd, off = elbow_geometry(P[PC.l1], P[PC.l2], P[PC.R], P[PC.elbow])
    P[PC.delta] = d
    P[PC.sin_delta] = sd
    P[PC.cos_delta] = cd
    P[PC.theta_offset] = off
    k_D = 0.5 * (P[PC.K_D1] + P[PC.K_D2])
    P[PC.K_D_mean] = k_D
    gam = P[PC.gamma]
    P[PC.kappa_F] = gam * (1.0 + P[PC.K_F]) / k_D if (gam != 0.0 and k_D > 0.0) else 0.0
