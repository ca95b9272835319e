"""The hybrid position/force controller (eqs. 3.1, 3.5, 4.6-4.10), per step.

These functions are the controller's whole per-step mathematics, on scalars and flat arrays,
so that the C FMU can mirror them one to one:

* :func:`tracking_signals` - e, s, v, dv from the reference (eq. 3.1);
* :func:`compensator`      - f_hat: none, the nominal model (eq. 3.4) or the rule base (eq. 4.6);
* :func:`control_law`      - u = f_hat + K_D L s - J^T (lam_d + K_F lam_err) - sigma (eq. 3.5, 4.10);
* :func:`adaptation_error` - the error E that drives learning (L s, or force-augmented);
* :func:`adaptation_rates` - dW, dc, dr (eqs. 4.8-4.9 with the e-modification);
* :func:`controller_step`  - one sampled-controller period: measure, u_k, Euler step of the laws.

Sign conventions of the logged parts: u = uc + upd - uf - ur with uc = f_hat, upd = K_D L s,
uf = J^T (lam_d + K_F lam_err), ur = sigma.  L = [1, 1]^T on the circle (eq. 2.8).

The robust term, whose D and Y the paper leaves open, is sigma = -K_z (||W|| + W_max) Ls /
(||Ls|| + eps) (our choice: a smoothed sliding term scaled by the current weight norm).
"""
import math

from .constraints import constraint
from .jit import jit
from .fuzzy import subsystem_eval
from .params import (A_NOM, COMP, COS_D, DELTA, FC, FR, FW, GAMMA, KD1, KD2, KD_MEAN, KE, KF,
                     KZ, LAM, NQ, ON_C, ON_R, ON_W, EPS, SIN_D, WMAX)
from .plant import g_functions
from .reference import theta_ref

SQRT2 = math.sqrt(2.0)


@jit
def tracking_signals(t, q1, dq1, P, sv):
    """eq. 3.1 with theta = q1 (eq. 2.7).  Fills sv in SIGNAL_CODES order:

    sv = [theta, dtheta, v, dv, e, de, s, theta_d, dtheta_d, ddtheta_d] with
    e = theta_d - theta, s = de + Lambda e, v = dtheta_d + Lambda e, dv = ddtheta_d + Lambda de.
    """
    theta_d, dtheta_d, ddtheta_d = theta_ref(t, P)
    lam = P[LAM]
    e = theta_d - q1
    de = dtheta_d - dq1
    sv[0] = q1
    sv[1] = dq1
    sv[2] = dtheta_d + lam * e
    sv[3] = ddtheta_d + lam * de
    sv[4] = e
    sv[5] = de
    sv[6] = de + lam * e
    sv[7] = theta_d
    sv[8] = dtheta_d
    sv[9] = ddtheta_d


@jit
def compensator(x, P, NF, NR, sv, ghat, phi, dphi_dc, dphi_dr):
    """f_hat = [f_nf1, f_nf2] (eq. 4.6); ghat[k] is subsystem k's g_hat.

    P[COMP]: 0 none (f_hat = 0), 1 exact (the nominal f of eq. 3.4, split as g1..g6),
    2 neuro-fuzzy (each subsystem's W^T Phi on its two input signals, eq. 4.2).
    """
    comp = int(P[COMP])
    n_sub = NF.shape[0]
    f1 = 0.0
    f2 = 0.0
    if comp == 0:
        for k in range(n_sub):
            ghat[k] = 0.0
        return f1, f2
    if comp == 1:
        g = g_functions(P[A_NOM:A_NOM + 7], P[SIN_D], P[COS_D], P[DELTA], sv[0], sv[1], sv[2], sv[3])
        for k in range(n_sub):
            ghat[k] = g[NF[k, 3]]
        return g[0] + g[1] + g[2], g[3] + g[4] + g[5]
    oW = NQ
    oC = NQ + NR
    oR = NQ + 3 * NR
    for k in range(n_sub):
        nr = NF[k, 5] * NF[k, 6]
        gk = subsystem_eval(sv[NF[k, 0]], sv[NF[k, 1]], x, oW, oC, oR, NF[k, 4], nr,
                            phi, dphi_dc, dphi_dr)
        ghat[k] = gk
        if NF[k, 2] == 0:
            f1 += gk
        else:
            f2 += gk
    return f1, f2


@jit
def weight_norm(x, NR):
    """||W_hat|| (Frobenius norm of all conclusions)."""
    acc = 0.0
    for j in range(NQ, NQ + NR):
        acc += x[j] * x[j]
    return math.sqrt(acc)


@jit
def control_law(P, J1, J2, s, lam_d, lam_meas, fhat1, fhat2, W_norm):
    """eq. 3.5: u = f_hat + K_D L s - J^T (lam_d + K_F lam_err) - sigma, sigma of eq. 4.10.

    Returns (u1, u2, upd1, upd2, uf1, uf2, ur1, ur2); lam_err = lam_d - lam_meas.
    """
    upd1 = P[KD1] * s
    upd2 = P[KD2] * s
    lam_f = lam_d + P[KF] * (lam_d - lam_meas)
    uf1 = J1 * lam_f
    uf2 = J2 * lam_f
    n_ls = SQRT2 * abs(s)
    gain = P[KZ] * (W_norm + P[WMAX]) / (n_ls + P[EPS])
    ur1 = -gain * s
    ur2 = -gain * s
    return (fhat1 + upd1 - uf1 - ur1, fhat2 + upd2 - uf2 - ur2,
            upd1, upd2, uf1, uf2, ur1, ur2)


@jit
def adaptation_error(P, s, J1, J2, lam_err):
    """The learning signal E (2-vector) that replaces L s in eqs. 4.8-4.9.

    E = L s - gamma (1 + K_F) J^T lam_err / k_D; gamma = adaptation.force_gain (0: the paper's
    law, E = L s), k_D the mean of the K_D entries.  In quasi-steady state
    E ~ (P_L f_err + gamma P_J f_err) / k_D, so the normal part of the model error is learnt too.
    """
    E1 = s
    E2 = s
    gam = P[GAMMA]
    if gam != 0.0:
        k = gam * (1.0 + P[KF]) * lam_err / P[KD_MEAN]
        E1 -= k * J1
        E2 -= k * J2
    return E1, E2


@jit
def adaptation_rates(x, P, NF, NR, E1, E2, n_ls, phi, dphi_dc, dphi_dr, dx):
    """eqs. 4.8-4.9, rule by rule, with E in place of L s and the e-modification on ||L s||.

    dW_j  = F_W [(phi_j - A_j^T r_j - B_j^T c_j) E_out - k ||Ls|| w_j]
    dr_ji = F_r [dphi_j/dr_ji w_j E_out - k ||Ls|| r_ji]
    dc_ji = F_c [dphi_j/dc_ji w_j E_out - k ||Ls|| c_ji]
    Each class can be switched off (P[ON_W], P[ON_C], P[ON_R]).
    """
    fw = P[FW] * P[ON_W]
    fc = P[FC] * P[ON_C]
    fr = P[FR] * P[ON_R]
    ke = P[KE] * n_ls
    oW = NQ
    oC = NQ + NR
    oR = NQ + 3 * NR
    for k in range(NF.shape[0]):
        Ek = E1 if NF[k, 2] == 0 else E2
        first = NF[k, 4]
        for j in range(first, first + NF[k, 5] * NF[k, 6]):
            w = x[oW + j]
            c1 = x[oC + 2 * j]
            c2 = x[oC + 2 * j + 1]
            r1 = x[oR + 2 * j]
            r2 = x[oR + 2 * j + 1]
            lin = (phi[j] - (dphi_dr[j, 0] * r1 + dphi_dr[j, 1] * r2)
                   - (dphi_dc[j, 0] * c1 + dphi_dc[j, 1] * c2))
            dx[oW + j] = fw * (lin * Ek - ke * w)
            dx[oR + 2 * j] = fr * (dphi_dr[j, 0] * w * Ek - ke * r1)
            dx[oR + 2 * j + 1] = fr * (dphi_dr[j, 1] * w * Ek - ke * r2)
            dx[oC + 2 * j] = fc * (dphi_dc[j, 0] * w * Ek - ke * c1)
            dx[oC + 2 * j + 1] = fc * (dphi_dc[j, 1] * w * Ek - ke * c2)


@jit
def controller_step(t, q1, q2, dq1, dq2, lam_meas, lam_d, x, P, NF, NR, T, sv, ghat,
                    phi, dphi_dc, dphi_dr, dxw, out):
    """One period T of the sampled controller: u_k from the measurements, then the laws.

    Measured: q, dq and the force lam_meas at t_k.  Writes into ``out``:
    [u1, u2, uc1, uc2, upd1, upd2, uf1, uf2, ur1, ur2, E1, E2, W_norm] (u_k, held for
    the period), and advances W, c, r (in x[NQ:]) by one explicit Euler step of length T.
    """
    tracking_signals(t, q1, dq1, P, sv)
    s = sv[6]
    _, J1, J2, _ = constraint(q1, q2, dq1, dq2, P)
    f1, f2 = compensator(x, P, NF, NR, sv, ghat, phi, dphi_dc, dphi_dr)
    wn = weight_norm(x, NR)
    u1, u2, upd1, upd2, uf1, uf2, ur1, ur2 = control_law(P, J1, J2, s, lam_d, lam_meas, f1, f2, wn)
    E1, E2 = adaptation_error(P, s, J1, J2, lam_d - lam_meas)
    if int(P[COMP]) == 2:
        adaptation_rates(x, P, NF, NR, E1, E2, SQRT2 * abs(s), phi, dphi_dc, dphi_dr, dxw)
        for i in range(NQ, NQ + 5 * NR):
            x[i] += T * dxw[i]
    out[0] = u1
    out[1] = u2
    out[2] = f1
    out[3] = f2
    out[4] = upd1
    out[5] = upd2
    out[6] = uf1
    out[7] = uf2
    out[8] = ur1
    out[9] = ur2
    out[10] = E1
    out[11] = E2
    out[12] = wn
