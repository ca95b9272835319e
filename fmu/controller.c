/* The hybrid position/force controller (eqs. 3.1, 3.5, 4.2-4.10): the C twin of
 * nfexp/models/reference.py, fuzzy.py and controller.py, function by function, with the same
 * operation order, so that the FMU and the Python model agree to round-off.
 *
 * Slot names (PC_*, CO_*, NF_*, RS_*, RW_*) come from nfexp_layout.h, the sizes and the
 * variable table from config.h: both generated from nfexp/layout.py and the experiment.
 *
 * Arrays as in Python: P (layout PC), NF (n_sub rows of NF_N int64), z = [W, c1, c2, r1, r2]
 * (5 blocks of NR), Rw (RW_N rows of NR), y (CO_N outputs, then one ghat_k per subsystem).
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "nfexp_layout.h"
#include "config.h"
#include "model.h"
#include "geometry.h"
#include "arm.h"

/* ------------------------------------------------------------------ reference.py */

/* normalised move p(tau) on [0, 1], dp/dtau, d2p/dtau2 */
static void profile(int kind, double tau, double accel_fraction, double *p, double *dp, double *ddp)
{
    if (tau <= 0.0) { *p = 0.0; *dp = 0.0; *ddp = 0.0; return; }
    if (tau >= 1.0) { *p = 1.0; *dp = 0.0; *ddp = 0.0; return; }
    if (kind == PATHPROFILE_quintic) {
        double t2 = tau * tau;
        double t3 = t2 * tau;
        *p = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
        *dp = 30.0 * t2 * (1.0 - 2.0 * tau + t2);
        *ddp = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2);
        return;
    }
    if (kind == PATHPROFILE_trapezoidal) {
        double fa = accel_fraction;
        double vmax = 1.0 / (1.0 - fa);
        double acc = vmax / fa;
        double r;
        if (tau < fa) { *p = 0.5 * acc * tau * tau; *dp = acc * tau; *ddp = acc; return; }
        if (tau <= 1.0 - fa) { *p = 0.5 * acc * fa * fa + vmax * (tau - fa); *dp = vmax; *ddp = 0.0; return; }
        r = 1.0 - tau;
        *p = 1.0 - 0.5 * acc * r * r;
        *dp = acc * r;
        *ddp = -acc;
        return;
    }
    {
        double w = 2.0 * M_PI;
        *p = tau - sin(w * tau) / w;
        *dp = 1.0 - cos(w * tau);
        *ddp = w * sin(w * tau);
    }
}

/* phi_d, phi_d', phi_d'' of the tip's polar angle at time t [rad, rad/s, rad/s^2] */
static void path_ref(double t, const double *P, double *phi, double *dphi, double *ddphi)
{
    int kind = (int)P[PC_path_profile];
    double phi0 = P[PC_phi_start], phi1 = P[PC_phi_end], T = P[PC_path_duration];
    double tl = t - P[PC_path_t_start];
    double p, dp, ddp, span;
    if (tl <= 0.0) { *phi = phi0; *dphi = 0.0; *ddphi = 0.0; return; }
    if ((int)P[PC_path_motion] == PATHMOTION_periodic) {
        double dw = P[PC_dwell];
        double period = 2.0 * (T + dw);
        double sgn, base;
        tl = tl - period * floor(tl / period);
        if (tl <= T) {
            profile(kind, tl / T, P[PC_accel_fraction], &p, &dp, &ddp);
            sgn = 1.0;
            base = phi0;
        } else if (tl <= T + dw) {
            *phi = phi1; *dphi = 0.0; *ddphi = 0.0; return;
        } else if (tl <= 2.0 * T + dw) {
            profile(kind, (tl - T - dw) / T, P[PC_accel_fraction], &p, &dp, &ddp);
            sgn = -1.0;
            base = phi1;
        } else {
            *phi = phi0; *dphi = 0.0; *ddphi = 0.0; return;
        }
        span = sgn * (phi1 - phi0);
        *phi = base + span * p;
        *dphi = span * dp / T;
        *ddphi = span * ddp / (T * T);
        return;
    }
    profile(kind, tl / T, P[PC_accel_fraction], &p, &dp, &ddp);
    span = phi1 - phi0;
    *phi = phi0 + span * p;
    *dphi = span * dp / T;
    *ddphi = span * ddp / (T * T);
}

/* lam_d(t) [N/m] */
static double force_ref(double t, const double *P)
{
    int kind = (int)P[PC_force_profile];
    double val = P[PC_lam_d_value];
    if (kind == FORCEPROFILE_constant)
        return val;
    if (kind == FORCEPROFILE_quintic_ramp) {
        double p, dp, ddp;
        profile(PATHPROFILE_quintic, (t - P[PC_force_t_start]) / P[PC_rise_time], 0.25, &p, &dp, &ddp);
        double lam0 = P[PC_lam_d_start];
        return lam0 + (val - lam0) * p;
    }
    if (kind == FORCEPROFILE_step)
        return t >= P[PC_force_t_start] ? val : 0.0;
    return val + P[PC_force_amplitude] * sin(2.0 * M_PI * P[PC_force_frequency] * (t - P[PC_force_t_start]));
}

/* ------------------------------------------------------------------ fuzzy.py */

/* phi_j (eq. 4.5) and its derivatives for every rule, at Rw[x1], Rw[x2] */
static void premises(const double *z, double *Rw, int NR)
{
    const double *c1 = z + RS_c1 * NR, *c2 = z + RS_c2 * NR, *r1 = z + RS_r1 * NR, *r2 = z + RS_r2 * NR;
    const double *x1 = Rw + RW_x1 * NR, *x2 = Rw + RW_x2 * NR;
    double *phi = Rw + RW_phi * NR;
    double *B1 = Rw + RW_dphi_dc1 * NR, *B2 = Rw + RW_dphi_dc2 * NR;
    double *A1 = Rw + RW_dphi_dr1 * NR, *A2 = Rw + RW_dphi_dr2 * NR;
    int j;
    for (j = 0; j < NR; j++) {
        double z1 = r1[j] * (x1[j] - c1[j]);
        double z2 = r2[j] * (x2[j] - c2[j]);
        phi[j] = -(z1 * z1 + z2 * z2);
    }
    for (j = 0; j < NR; j++)
        phi[j] = exp(phi[j]);
    for (j = 0; j < NR; j++) {
        double d1 = x1[j] - c1[j];
        double d2 = x2[j] - c2[j];
        double p = phi[j];
        B1[j] = 2.0 * r1[j] * r1[j] * d1 * p;
        B2[j] = 2.0 * r2[j] * r2[j] * d2 * p;
        A1[j] = -2.0 * r1[j] * d1 * d1 * p;
        A2[j] = -2.0 * r2[j] * d2 * d2 * p;
    }
}

/* ------------------------------------------------------------------ controller.py */

/* the references and eq. 3.1 with theta = q1, into y */
static void tracking_signals(double t, double q1, double dq1, const double *P, double *y)
{
    double phi_d, dphi_d, ddphi_d, theta_d, lam, e, de;
    path_ref(t, P, &phi_d, &dphi_d, &ddphi_d);
    theta_d = phi_d + P[PC_theta_offset];
    lam = P[PC_Lambda];
    e = theta_d - q1;
    de = dphi_d - dq1;
    y[CO_theta] = q1;
    y[CO_dtheta] = dq1;
    y[CO_v] = dphi_d + lam * e;
    y[CO_dv] = ddphi_d + lam * de;
    y[CO_e] = e;
    y[CO_de] = de;
    y[CO_s] = de + lam * e;
    y[CO_theta_d] = theta_d;
    y[CO_dtheta_d] = dphi_d;
    y[CO_ddtheta_d] = ddphi_d;
    y[CO_phi_d] = phi_d;
    y[CO_lam_d] = force_ref(t, P);
}

/* rbf with normalise (issue 19): phi_j <- phi_j / sum over its subsystem's rules (normalise_basis) */
static void normalise_basis(const int64_t *NF, int n_sub, double *Rw, int NR)
{
    int k;
    int64_t j;
    for (k = 0; k < n_sub; k++) {
        const int64_t *row = NF + k * NF_N;
        int64_t first = row[NF_first], last = row[NF_first] + row[NF_n1] * row[NF_n2];
        double acc = 0.0;
        for (j = first; j < last; j++)
            acc += Rw[RW_phi * NR + j];
        if (acc > 1e-300)
            for (j = first; j < last; j++)
                Rw[RW_phi * NR + j] = Rw[RW_phi * NR + j] / acc;
    }
}

/* Slotine-Li regressor of eq. 2.5 (arm.py: regressor): M qr'' + C(q, q') qr' + F + G = Y a */
static void regressor(double q1, double q2, double dq1, double dq2, double dqr1, double dqr2,
                      double ddqr1, double ddqr2, double *Y1, double *Y2)
{
    double c21 = cos(q2 - q1);
    double s21 = sin(q2 - q1);
    Y1[0] = ddqr1; Y1[1] = c21 * ddqr2 - s21 * dq2 * dqr2; Y1[2] = 0.0; Y1[3] = dq1; Y1[4] = 0.0;
    Y1[5] = cos(q1); Y1[6] = 0.0;
    Y2[0] = 0.0; Y2[1] = c21 * ddqr1 + s21 * dq1 * dqr1; Y2[2] = ddqr2; Y2[3] = 0.0; Y2[4] = dq2;
    Y2[5] = 0.0; Y2[6] = cos(q2);
}

/* f_hat = Y a_hat with qr' = L v, qr'' = L dv; a_hat = z[0..6]; Y into Rw[x1], Rw[x2] (regressor_compensator) */
static void regressor_compensator(double q1, double q2, double dq1, double dq2, const double *z,
                                  const int64_t *NF, int n_sub, double *Rw, int NR, double *y,
                                  double *f1, double *f2)
{
    double v = y[TR_v], dv = y[TR_dv];
    double Y1[7], Y2[7], g[6], c21, s21;
    int i, k;
    regressor(q1, q2, dq1, dq2, v, v, dv, dv, Y1, Y2);
    *f1 = 0.0;
    *f2 = 0.0;
    for (i = 0; i < 7; i++) {
        Rw[RW_x1 * NR + i] = Y1[i];
        Rw[RW_x2 * NR + i] = Y2[i];
        *f1 += Y1[i] * z[i];
        *f2 += Y2[i] * z[i];
    }
    c21 = cos(q2 - q1);
    s21 = sin(q2 - q1);
    g[0] = z[0] * dv + z[1] * c21 * dv;
    g[1] = -z[1] * s21 * dq2 * v;
    g[2] = z[3] * dq1 + z[5] * cos(q1);
    g[3] = z[1] * c21 * dv + z[2] * dv;
    g[4] = z[1] * s21 * dq1 * v;
    g[5] = z[4] * dq2 + z[6] * cos(q2);
    for (k = 0; k < n_sub; k++)
        y[CO_N + k] = g[NF[k * NF_N + NF_target]];
}

/* the RBF network's weights, centres and widths held (rbf_derivative) */
static void rbf_derivative(const double *z, const double *P, const int64_t *NF, int n_sub, const double *Rw,
                           int NR, const double *y, double *dz)
{
    const double SQRT2 = sqrt(2.0);
    double fw = P[PC_F_W] * P[PC_adapt_W];
    double ke = P[PC_k] * (SQRT2 * fabs(y[CO_s]));
    int k, i;
    int64_t j;
    for (i = NR; i < 5 * NR; i++)
        dz[i] = 0.0;
    for (k = 0; k < n_sub; k++) {
        const int64_t *row = NF + k * NF_N;
        double Ek = row[NF_output] == 0 ? y[CO_E1] : y[CO_E2];
        for (j = row[NF_first]; j < row[NF_first] + row[NF_n1] * row[NF_n2]; j++)
            dz[j] = fw * (Rw[RW_phi * NR + j] * Ek - ke * z[j]);
    }
}

/* a_hat' = Gamma [Y^T E - sigma_a (a_hat - a)], then the projection on [a_lo, a_hat] (regressor_derivative) */
static void regressor_derivative(const double *z, const double *P, const double *Rw, int NR, const double *y,
                                 double *dz)
{
    double E1 = y[CO_E1], E2 = y[CO_E2], sg = P[PC_sigma_a];
    int i, j;
    for (i = 0; i < 7; i++) {
        double acc = 0.0;
        for (j = 0; j < 7; j++) {
            double d = Rw[RW_x1 * NR + j] * E1 + Rw[RW_x2 * NR + j] * E2 - sg * (z[j] - P[PC_a1 + j]);
            acc += P[PC_Gamma11 + 7 * i + j] * d;
        }
        if ((z[i] >= P[PC_a_hi1 + i] && acc > 0.0) || (z[i] <= P[PC_a_lo1 + i] && acc < 0.0))
            acc = 0.0;
        dz[i] = acc;
    }
}

/* f_hat (eq. 4.6); each subsystem's ghat_k into y[CO_N + k] */
static void compensator(const double *z, const double *P, const int64_t *NF, int n_sub, double *Rw, int NR,
                        double *y, double *f1, double *f2)
{
    int comp = (int)P[PC_compensator];
    int k;
    int64_t j;
    *f1 = 0.0;
    *f2 = 0.0;
    if (comp == COMPENSATOR_none) {
        for (k = 0; k < n_sub; k++)
            y[CO_N + k] = 0.0;
        return;
    }
    if (comp == COMPENSATOR_exact) {
        double g[6];
        g_functions(P + PC_a1, P[PC_sin_delta], P[PC_cos_delta], P[PC_delta],
                    y[TR_theta], y[TR_dtheta], y[TR_v], y[TR_dv], g);
        for (k = 0; k < n_sub; k++)
            y[CO_N + k] = g[NF[k * NF_N + NF_target]];
        *f1 = g[0] + g[1] + g[2];
        *f2 = g[3] + g[4] + g[5];
        return;
    }
    for (k = 0; k < n_sub; k++) {
        const int64_t *row = NF + k * NF_N;
        double x1 = y[row[NF_input1]];
        double x2 = y[row[NF_input2]];
        for (j = row[NF_first]; j < row[NF_first] + row[NF_n1] * row[NF_n2]; j++) {
            Rw[RW_x1 * NR + j] = x1;
            Rw[RW_x2 * NR + j] = x2;
        }
    }
    premises(z, Rw, NR);
    if (comp == COMPENSATOR_rbf && P[PC_normalise] != 0.0)
        normalise_basis(NF, n_sub, Rw, NR);
    for (k = 0; k < n_sub; k++) {
        const int64_t *row = NF + k * NF_N;
        double gk = 0.0;
        for (j = row[NF_first]; j < row[NF_first] + row[NF_n1] * row[NF_n2]; j++)
            gk += z[j] * Rw[RW_phi * NR + j];
        y[CO_N + k] = gk;
        if (row[NF_output] == 0)
            *f1 += gk;
        else
            *f2 += gk;
    }
}

/* ||W_hat||: the W block of z */
static double weight_norm(const double *z, int NR)
{
    double acc = 0.0;
    int j;
    for (j = 0; j < NR; j++)
        acc += z[j] * z[j];
    return sqrt(acc);
}

/* stage 1: references, tracking signals, the controller's J, f_hat, ||W|| */
static void controller_motion(double t, double q1, double q2, double dq1, double dq2, const double *z,
                              const double *P, const int64_t *NF, int n_sub, double *Rw, int NR, double *y)
{
    double h, J1, J2, Jdq, f1, f2;
    tracking_signals(t, q1, dq1, P, y);
    circle(q1, q2, dq1, dq2, P[PC_l1], P[PC_l2], P[PC_R], &h, &J1, &J2, &Jdq);
    y[CO_J1] = J1;
    y[CO_J2] = J2;
    if ((int)P[PC_compensator] == COMPENSATOR_regressor)
        regressor_compensator(q1, q2, dq1, dq2, z, NF, n_sub, Rw, NR, y, &f1, &f2);
    else
        compensator(z, P, NF, n_sub, Rw, NR, y, &f1, &f2);
    y[CO_uc1] = f1;
    y[CO_uc2] = f2;
    y[CO_W_norm] = weight_norm(z, NR);
}

/* stage 2: eq. 3.5 and the learning signal E, from stage 1 and the measured force */
static void controller_force(double lam_meas, const double *P, double *y)
{
    const double SQRT2 = sqrt(2.0);
    double s = y[CO_s], lam_d = y[CO_lam_d], J1 = y[CO_J1], J2 = y[CO_J2];
    double upd1 = P[PC_K_D1] * s;
    double upd2 = P[PC_K_D2] * s;
    double lam_t = lam_d - lam_meas;
    double lam_f = lam_d + P[PC_K_F] * lam_t;
    double uf1 = J1 * lam_f;
    double uf2 = J2 * lam_f;
    double n_ls = SQRT2 * fabs(s);
    double gain = P[PC_K_z] * (y[CO_W_norm] + P[PC_W_max]) / (n_ls + P[PC_eps]);
    double ur1 = -gain * s;
    double ur2 = -gain * s;
    double k;
    y[CO_lam_tilde] = lam_t;
    y[CO_lam_meas] = lam_meas;
    y[CO_upd1] = upd1;
    y[CO_upd2] = upd2;
    y[CO_uf1] = uf1;
    y[CO_uf2] = uf2;
    y[CO_ur1] = ur1;
    y[CO_ur2] = ur2;
    y[CO_u1] = y[CO_uc1] + upd1 - uf1 - ur1;
    y[CO_u2] = y[CO_uc2] + upd2 - uf2 - ur2;
    /* no branch here: kappa_F is decided once, in the calculated parameters */
    k = P[PC_kappa_F] * lam_t;
    y[CO_E1] = s - k * J1;
    y[CO_E2] = s - k * J2;
}

/* the outputs y from the inputs, parameters and state (nfexp.models.controller.controller_outputs) */
NFEXP_API void nfexp_controller_outputs(double t, double q1, double q2, double dq1, double dq2, double lam_meas,
                                        const double *z, const double *P, const int64_t *NF, int n_sub,
                                        double *Rw, int NR, double *y)
{
    controller_motion(t, q1, q2, dq1, dq2, z, P, NF, n_sub, Rw, NR, y);
    controller_force(lam_meas, P, y);
    y[CO_phase] = 1.0;   /* contact: the hybrid law's outputs (the approach phase on top sets its own) */
}

/* dz/dt of the rule base (eqs. 4.8-4.9) at the last outputs call */
NFEXP_API void nfexp_controller_derivative(const double *z, const double *P, const int64_t *NF, int n_sub,
                                           double *Rw, int NR, const double *y, double *dz)
{
    const double SQRT2 = sqrt(2.0);
    const double *W = z, *c1 = z + RS_c1 * NR, *c2 = z + RS_c2 * NR, *r1 = z + RS_r1 * NR, *r2 = z + RS_r2 * NR;
    double *dW = dz, *dc1 = dz + RS_c1 * NR, *dc2 = dz + RS_c2 * NR, *dr1 = dz + RS_r1 * NR, *dr2 = dz + RS_r2 * NR;
    const double *phi = Rw + RW_phi * NR, *A1 = Rw + RW_dphi_dr1 * NR, *A2 = Rw + RW_dphi_dr2 * NR;
    const double *B1 = Rw + RW_dphi_dc1 * NR, *B2 = Rw + RW_dphi_dc2 * NR;
    double *E = Rw + RW_E * NR;
    double fw, fc, fr, ke;
    int k, j;
    int comp = (int)P[PC_compensator];
    if (comp != COMPENSATOR_neuro_fuzzy && comp != COMPENSATOR_rbf) {
        for (j = 0; j < 5 * NR; j++)
            dz[j] = 0.0;
        if (comp == COMPENSATOR_regressor)
            regressor_derivative(z, P, Rw, NR, y, dz);
        return;
    }
    if (comp == COMPENSATOR_rbf) {
        rbf_derivative(z, P, NF, n_sub, Rw, NR, y, dz);
        return;
    }
    fw = P[PC_F_W] * P[PC_adapt_W];
    fc = P[PC_F_c] * P[PC_adapt_c];
    fr = P[PC_F_r] * P[PC_adapt_r];
    ke = P[PC_k] * (SQRT2 * fabs(y[CO_s]));
    for (k = 0; k < n_sub; k++) {
        const int64_t *row = NF + k * NF_N;
        double Ek = row[NF_output] == 0 ? y[CO_E1] : y[CO_E2];
        int64_t i;
        for (i = row[NF_first]; i < row[NF_first] + row[NF_n1] * row[NF_n2]; i++)
            E[i] = Ek;
    }
    for (j = 0; j < NR; j++) {
        double w = W[j];
        double lin = (phi[j] - (A1[j] * r1[j] + A2[j] * r2[j])) - (B1[j] * c1[j] + B2[j] * c2[j]);
        dW[j] = fw * (lin * E[j] - ke * w);
        dr1[j] = fr * (A1[j] * w * E[j] - ke * r1[j]);
        dr2[j] = fr * (A2[j] * w * E[j] - ke * r2[j]);
        dc1[j] = fc * (B1[j] * w * E[j] - ke * c1[j]);
        dc2[j] = fc * (B2[j] * w * E[j] - ke * c2[j]);
    }
}

/* the force law's first-order low-pass (controller.force_filter f_c, Hz) at ticks of period T [s]:
 * f_k = b f_(k-1) + (1 - b) lam_meas,k, b = exp(-2 pi f_c T); the twin of nfexp.models.controller.force_lowpass */
NFEXP_API double nfexp_controller_force_lowpass(const double *P, double T, double lam_f, double lam_meas)
{
    double b = exp(-2.0 * M_PI * P[PC_force_filter] * T);
    return b * lam_f + (1.0 - b) * lam_meas;
}

/* delta, sin, cos, theta offset (eq. 2.7, nominal geometry), the mean K_D and kappa_F
 * (the force-augmented law's one decision: 0 when gamma = 0 or k_D <= 0) */
/* the controller's nominal model on the rigid circle (eq. 2.5, J q'' = -J'q'): q'' [rad/s^2] into dd[0..1],
 * returns lam [N/m]; the twin of nfexp.models.controller.nominal_motion */
static double nominal_motion(const double *P, double q1, double q2, double dq1, double dq2, double u1, double u2,
                             double *dd)
{
    double o[9], h, J1, J2, Jdq, b1, b2, det, y1, y2, z1, z2, lam;
    dynamics_terms(P + PC_a1, q1, q2, dq1, dq2, o);
    circle(q1, q2, dq1, dq2, P[PC_l1], P[PC_l2], P[PC_R], &h, &J1, &J2, &Jdq);
    (void)h;
    b1 = u1 - o[3] - o[5] - o[7];
    b2 = u2 - o[4] - o[6] - o[8];
    det = o[0] * o[2] - o[1] * o[1];
    y1 = (o[2] * b1 - o[1] * b2) / det;
    y2 = (o[0] * b2 - o[1] * b1) / det;
    z1 = (o[2] * J1 - o[1] * J2) / det;
    z2 = (o[0] * J2 - o[1] * J1) / det;
    lam = (-Jdq - (J1 * y1 + J2 * y2)) / (J1 * z1 + J2 * z2);
    dd[0] = y1 + lam * z1;
    dd[1] = y2 + lam * z2;
    return lam;
}

/* controller.delay_compensation predictor (delay 1): q, dq, lam advanced by one period T under the held u,
 * lam corrected by the model's error at the measurement (under v); x = [q1, q2, dq1, dq2, lam] at t + T.
 * The twin of nfexp.models.controller.predict_inputs (the references there cite the method). */
NFEXP_API void nfexp_controller_predict_inputs(const double *P, double T, double q1, double q2, double dq1,
                                               double dq2, double lam_meas, double u1, double u2, double v1,
                                               double v2, double *x)
{
    double h2 = 0.5 * T, a[2], b[2], c[2], d[2], p1, p2, w1, w2, r1, r2, s1, s2, e1, e2, f1, f2, lam_now, lam_next;
    nominal_motion(P, q1, q2, dq1, dq2, u1, u2, a);
    p1 = q1 + h2 * dq1; p2 = q2 + h2 * dq2; w1 = dq1 + h2 * a[0]; w2 = dq2 + h2 * a[1];
    nominal_motion(P, p1, p2, w1, w2, u1, u2, b);
    r1 = q1 + h2 * w1; r2 = q2 + h2 * w2; s1 = dq1 + h2 * b[0]; s2 = dq2 + h2 * b[1];
    nominal_motion(P, r1, r2, s1, s2, u1, u2, c);
    e1 = q1 + T * s1; e2 = q2 + T * s2; f1 = dq1 + T * c[0]; f2 = dq2 + T * c[1];
    nominal_motion(P, e1, e2, f1, f2, u1, u2, d);
    x[0] = q1 + T / 6.0 * (dq1 + 2.0 * w1 + 2.0 * s1 + f1);
    x[1] = q2 + T / 6.0 * (dq2 + 2.0 * w2 + 2.0 * s2 + f2);
    x[2] = dq1 + T / 6.0 * (a[0] + 2.0 * b[0] + 2.0 * c[0] + d[0]);
    x[3] = dq2 + T / 6.0 * (a[1] + 2.0 * b[1] + 2.0 * c[1] + d[1]);
    lam_now = nominal_motion(P, q1, q2, dq1, dq2, v1, v2, a);
    lam_next = nominal_motion(P, x[0], x[1], x[2], x[3], u1, u2, a);
    x[4] = lam_next + (lam_meas - lam_now);
}

NFEXP_API void nfexp_controller_calculated_parameters(double *P)
{
    double k_D, gam;
    elbow_geometry(P[PC_l1], P[PC_l2], P[PC_R], P[PC_elbow],
                   &P[PC_delta], &P[PC_sin_delta], &P[PC_cos_delta], &P[PC_theta_offset]);
    k_D = 0.5 * (P[PC_K_D1] + P[PC_K_D2]);
    P[PC_K_D_mean] = k_D;
    gam = P[PC_gamma];
    P[PC_kappa_F] = (gam != 0.0 && k_D > 0.0) ? gam * (1.0 + P[PC_K_F]) / k_D : 0.0;
}

/* ------------------------------------------------------------------ the approach phase (nfexp/sim/loops.py) */

/* the phase codes (layout: the output phase, the local slot ap_phase) */
#define PHASE_APPROACH 0.0
#define PHASE_CONTACT 1.0
#define PHASE_LOST 2.0

/* the approach law's force term in lam units [N/m] (approach_lam): a radial spring-damper towards
 * r_d(t) = r0 - v t, lam_a = (K_a (r - r_d) + D_a (r' + v)) / (2 r), r' = J_c q' / (2 r), from the
 * controller's nominal geometry and the J_c of stage 1 in y */
static double approach_lam(double t, double q1, double q2, double dq1, double dq2, const double *P, const double *y)
{
    double l1 = P[PC_l1], l2 = P[PC_l2];
    double r = sqrt(l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * cos(q1 - q2));
    double dr = (y[CO_J1] * dq1 + y[CO_J2] * dq2) / (2.0 * r);
    double v = P[PC_approach_speed];
    double rd = P[PC_ap_r0] - v * t;
    return (P[PC_approach_K] * (r - rd) + P[PC_approach_D] * (dr + v)) / (2.0 * r);
}

/* the approach phase on top of the outputs y (approach_law): approaching, the force part J_c^T lam_f of
 * eq. 3.5 is the approach law's and the learning signal L s; after contact the hybrid law plus
 * J_c^T ell exp(-(t - t_c) / blend) (the bumpless transfer).  The output phase: the phase of these outputs. */
NFEXP_API void nfexp_controller_approach_law(double t, double q1, double q2, double dq1, double dq2, const double *P,
                                             double *y)
{
    double lam_h, lam_new, d;
    y[CO_phase] = P[PC_ap_phase];
    if (P[PC_approach] == 0.0)
        return;
    lam_h = y[CO_lam_d] + P[PC_K_F] * y[CO_lam_tilde];
    if (P[PC_ap_phase] == PHASE_APPROACH) {
        lam_new = approach_lam(t, q1, q2, dq1, dq2, P, y);
        y[CO_E1] = y[CO_s];
        y[CO_E2] = y[CO_s];
    } else {
        lam_new = lam_h + P[PC_ap_ell] * exp(-(t - P[PC_ap_t_contact]) / P[PC_blend]);
    }
    d = lam_new - lam_h;
    y[CO_uf1] += y[CO_J1] * d;
    y[CO_uf2] += y[CO_J2] * d;
    y[CO_u1] -= y[CO_J1] * d;
    y[CO_u2] -= y[CO_J2] * d;
}

/* the approach state at t = 0 (approach_start): approaching, r0 the tip's distance from the base [m] */
NFEXP_API void nfexp_controller_approach_start(double q1, double q2, double *P)
{
    double l1 = P[PC_l1], l2 = P[PC_l2];
    if (P[PC_approach] == 0.0)
        return;
    P[PC_ap_phase] = PHASE_APPROACH;
    P[PC_ap_timer] = 0.0;
    P[PC_ap_ell] = 0.0;
    P[PC_ap_t_contact] = 0.0;
    P[PC_ap_r0] = sqrt(l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * cos(q1 - q2));
}

/* contact detection from the measured force (threshold, debounce) after a tick of length h [s]
 * (approach_detect); 1 when contact was just detected out of the approach (the law changed) */
NFEXP_API int nfexp_controller_approach_detect(double t, double h, double q1, double q2, double dq1, double dq2,
                                               double *P, double *y)
{
    double ph, lam_meas, lam_h;
    int above, pending;
    if (P[PC_approach] == 0.0)
        return 0;
    ph = P[PC_ap_phase];
    lam_meas = y[CO_lam_d] - y[CO_lam_tilde];
    above = lam_meas >= P[PC_contact_threshold];
    pending = ph != PHASE_CONTACT ? above : !above;
    if (!pending) {
        P[PC_ap_timer] = 0.0;
        return 0;
    }
    if (P[PC_ap_timer] + 1e-12 < P[PC_contact_debounce]) {
        P[PC_ap_timer] += h;
        return 0;
    }
    P[PC_ap_timer] = 0.0;
    if (ph == PHASE_APPROACH) {
        lam_h = y[CO_lam_d] + P[PC_K_F] * y[CO_lam_tilde];
        P[PC_ap_ell] = approach_lam(t, q1, q2, dq1, dq2, P, y) - lam_h;
        P[PC_ap_t_contact] = t;
        P[PC_ap_phase] = PHASE_CONTACT;
        y[CO_phase] = PHASE_CONTACT;
        return 1;
    }
    P[PC_ap_phase] = above ? PHASE_CONTACT : PHASE_LOST;
    y[CO_phase] = P[PC_ap_phase];
    return 0;
}

/* the approach state's slots of P (local variables, not FMU parameters) */
static const int AP_SLOTS[] = {PC_ap_phase, PC_ap_timer, PC_ap_ell, PC_ap_t_contact, PC_ap_r0};
#define AP_N ((int)(sizeof AP_SLOTS / sizeof AP_SLOTS[0]))

/* ------------------------------------------------------------------ the model behind the FMU */

#define NZ (5 * NR_ALLOC)

struct Model {
    double time;
    double P[PC_N];          /* parameters, layout PC */
    double z0[NZ];           /* initial rule base (parameters init.*) */
    double z[NZ];            /* state: the rule base now (local variables) */
    double dz[NZ];
    double Rw[RW_N * NR_ALLOC];
    double in[CI_N];         /* inputs q1, q2, dq1, dq2, lam (measured) */
    double y[CO_N + NSUB_ALLOC];   /* the outputs at (time, inputs, state) */
    double yh[CO_N + NSUB_ALLOC];  /* CONTROLLER_DELAY 1: the outputs computed in the last step, held */
    double LIM[LM_N];              /* the divergence limits (layout LM: simulation.limits); the controller checks control, weights */
    double lam_f;                  /* controller.force_filter > 0: the filter's output at the last tick (N/m) */
    double lam_f_now;              /* ... and at this evaluation (committed by doStep) */
    int filter_started;            /* 0 until the first tick: the filter starts settled on the first lam */
    int predict;                   /* 1 while doStep evaluates the delay-compensated law (predictor) */
    double u_prev[2];              /* predictor: the control held over the last period (lam was measured under it) */
    double ap[AP_N];               /* the approach state (AP_SLOTS of P) at the last tick taken; an evaluation
                                      starts from it, doStep commits the tick's (as lam_f) */
    int stale;
    model_log_fn log;
    void *env;
};

static void report(Model *m, const char *fmt, const char *name, double v)
{
    char buf[256];
    snprintf(buf, sizeof buf, fmt, name, v);
    if (m->log)
        m->log(m->env, 1, buf);
}

static int evaluate(Model *m, int detect);

/* where the glue finds each kind of variable (model_base.h); the outputs a master reads are those
 * held from the last step when CONTROLLER_DELAY is 1 */
static const ModelSlot SLOTS[] = {
    {KIND_TIME, T_REAL, offsetof(Model, time), 1},
    {KIND_PARAM, T_REAL, offsetof(Model, P), PC_N},
    {KIND_START, T_REAL, offsetof(Model, z0), 5 * N_RULES},
    {KIND_STATE, T_REAL, offsetof(Model, z), 5 * N_RULES},
    {KIND_INPUT, T_REAL, offsetof(Model, in), CI_N},
    {KIND_OUTPUT, T_REAL, CONTROLLER_DELAY ? offsetof(Model, yh) : offsetof(Model, y), CO_N + N_SUB},
    {KIND_LIMIT, T_REAL, offsetof(Model, LIM), LM_N},
};

#include "model_base.h"

void model_parameters_changed(Model *m)
{
    nfexp_controller_calculated_parameters(m->P);
    m->stale = 1;
}

/* the parameters a master may have set, before the first step: each out of range is refused with
 * its name, value and range (before, an unreachable R was clamped and the arm tracked another circle) */
static int check_parameters(Model *m)
{
    static const struct { int slot, n; const char *name; } codes[] = {
        {PC_compensator, COMPENSATOR_N, "compensator"}, {PC_path_profile, PATHPROFILE_N, "path_profile"},
        {PC_path_motion, PATHMOTION_N, "path_motion"}, {PC_force_profile, FORCEPROFILE_N, "force_profile"},
        {PC_constraint, CONSTRAINT_N, "constraint"}};
    char buf[320];
    size_t i;
    if (bad_geometry(m->P[PC_l1], m->P[PC_l2], m->P[PC_R], m->P[PC_elbow], buf, sizeof buf) ||
        bad_lumped(m->P + PC_a1, "the nominal model", buf, sizeof buf)) {
        if (m->log)
            m->log(m->env, 1, buf);
        return 1;
    }
    if ((m->P[PC_approach] != 0.0 && m->P[PC_approach] != 1.0) ||
        (m->P[PC_approach] == 1.0 && !(m->P[PC_approach_speed] > 0.0 && m->P[PC_blend] > 0.0))) {
        snprintf(buf, sizeof buf, "approach = %g, approach_speed = %g m/s, blend = %g s: approach is 0 or 1; with 1 the "
                 "speed and the blend time must be positive", m->P[PC_approach], m->P[PC_approach_speed], m->P[PC_blend]);
        if (m->log)
            m->log(m->env, 1, buf);
        return 1;
    }
    if (!(m->P[PC_force_filter] >= 0.0) || !(m->P[PC_force_filter] < 0.5 / CONTROLLER_PERIOD)) {
        snprintf(buf, sizeof buf, "force_filter = %g Hz: not negative and below the Nyquist frequency %g Hz of the "
                 "controller's period", m->P[PC_force_filter], 0.5 / CONTROLLER_PERIOD);
        if (m->log)
            m->log(m->env, 1, buf);
        return 1;
    }
    if (bad_code(m->P[PC_delay_compensation], DELAYCOMPENSATION_N) ||
        (!CONTROLLER_DELAY && m->P[PC_delay_compensation] != DELAYCOMPENSATION_none)) {
        snprintf(buf, sizeof buf, "delay_compensation = %g: 0 (none), or 1 (predictor) in an FMU exported with "
                 "delay 1 (this one has delay %d)", m->P[PC_delay_compensation], CONTROLLER_DELAY);
        if (m->log)
            m->log(m->env, 1, buf);
        return 1;
    }
    for (i = 0; i < sizeof codes / sizeof codes[0]; i++) {
        if (bad_code(m->P[codes[i].slot], codes[i].n)) {
            snprintf(buf, sizeof buf, "%s = %g is not one of its codes (0 .. %d)", codes[i].name, m->P[codes[i].slot],
                     codes[i].n - 1);
            if (m->log)
                m->log(m->env, 1, buf);
            return 1;
        }
    }
    return 0;
}

int model_initialize(Model *m, double t0)
{
    int i;
    if (check_parameters(m))
        return 1;
    for (i = 0; i < 5 * N_RULES; i++) {
        if (!isfinite(m->z0[i])) {
            report(m, "initial rule base (%s): an entry is %g", "init.*", m->z0[i]);
            return 1;
        }
        m->z[i] = m->z0[i];
    }
    m->time = t0;
    m->filter_started = 0;
    model_parameters_changed(m);
    /* the approach state: approaching from the inputs at t0 when the run starts off the surface (approach_start) */
    m->P[PC_ap_phase] = m->P[PC_approach] != 0.0 ? PHASE_APPROACH : PHASE_CONTACT;
    for (i = 1; i < AP_N; i++)
        m->P[AP_SLOTS[i]] = 0.0;
    nfexp_controller_approach_start(m->in[CI_q1], m->in[CI_q2], m->P);
    for (i = 0; i < AP_N; i++)
        m->ap[i] = m->P[AP_SLOTS[i]];
    /* the first outputs (CONTROLLER_DELAY 1: those applied at t0) detect nothing, as nfexp run's */
    if (evaluate(m, 0))
        return 1;
    memcpy(m->yh, m->y, sizeof m->y);
    m->stale = 1;
    return 0;
}

/* Outputs when read.  CONTROLLER_DELAY 0: from the current inputs, state and time (direct
 * feedthrough: a Gauss-Seidel master gets no delay).  CONTROLLER_DELAY 1: those computed in the
 * last doStep from the inputs at its start, held (one period of computational delay in any
 * master; no output depends directly on an input). */
int model_update(Model *m)
{
    return CONTROLLER_DELAY ? 0 : evaluate(m, 1);
}

/* The outputs at (time, inputs, state) when stale: the hybrid law and the approach phase on top
 * (with ``detect``, the contact detection of this tick, the law again when it changed: nfexp run's
 * tick), from the approach state of the last tick taken (m->ap), so any number of evaluations at
 * one tick give the same outputs; doStep commits the tick's approach state. */
static int evaluate(Model *m, int detect)
{
    static const char *names[CI_N] = CI_NAMES;
    int i;
    if (!m->stale)
        return 0;
    for (i = 0; i < CI_N; i++) {
        if (!isfinite(m->in[i])) {
            report(m, "input %s = %g is not finite", names[i], m->in[i]);
            return 1;
        }
    }
    m->lam_f_now = m->in[CI_lam];
    if (m->P[PC_force_filter] > 0.0 && m->filter_started)
        m->lam_f_now = nfexp_controller_force_lowpass(m->P, CONTROLLER_PERIOD, m->lam_f, m->in[CI_lam]);
    for (i = 0; i < AP_N; i++)
        m->P[AP_SLOTS[i]] = m->ap[i];
    if (m->predict) {   /* the law at t + T, when it acts, on its inputs predicted under the held u (yh); the
                           predictor is refused with an approach (schema), so the approach calls below do nothing */
        double x[5];
        nfexp_controller_predict_inputs(m->P, CONTROLLER_PERIOD, m->in[CI_q1], m->in[CI_q2], m->in[CI_dq1],
                                        m->in[CI_dq2], m->lam_f_now, m->yh[CO_u1], m->yh[CO_u2], m->u_prev[0],
                                        m->u_prev[1], x);
        nfexp_controller_outputs(m->time + CONTROLLER_PERIOD, x[0], x[1], x[2], x[3], x[4],
                                 m->z, m->P, NF_TABLE, N_SUB, m->Rw, NR_ALLOC, m->y);
    } else
        nfexp_controller_outputs(m->time, m->in[CI_q1], m->in[CI_q2], m->in[CI_dq1], m->in[CI_dq2], m->lam_f_now,
                                 m->z, m->P, NF_TABLE, N_SUB, m->Rw, NR_ALLOC, m->y);
    nfexp_controller_approach_law(m->time, m->in[CI_q1], m->in[CI_q2], m->in[CI_dq1], m->in[CI_dq2], m->P, m->y);
    if (detect && nfexp_controller_approach_detect(m->time, CONTROLLER_PERIOD, m->in[CI_q1], m->in[CI_q2],
                                                   m->in[CI_dq1], m->in[CI_dq2], m->P, m->y)) {
        nfexp_controller_outputs(m->time, m->in[CI_q1], m->in[CI_q2], m->in[CI_dq1], m->in[CI_dq2], m->lam_f_now,
                                 m->z, m->P, NF_TABLE, N_SUB, m->Rw, NR_ALLOC, m->y);
        nfexp_controller_approach_law(m->time, m->in[CI_q1], m->in[CI_q2], m->in[CI_dq1], m->in[CI_dq2], m->P, m->y);
    }
    for (i = 0; i < CO_N + N_SUB; i++) {
        if (!isfinite(m->y[i])) {
            report(m, "output %s = %g is not finite (the rule base or a parameter diverged)",
                   i < CO_N ? "u or one of its parts" : "ghat", m->y[i]);
            return 1;
        }
    }
    if (fmax(fabs(m->y[CO_u1]), fabs(m->y[CO_u2])) > m->LIM[LM_control]) {
        report(m, "the controller diverged: |%s| = %g N m exceeds max_control", "u",
               fmax(fabs(m->y[CO_u1]), fabs(m->y[CO_u2])));
        return 1;
    }
    if (m->y[CO_W_norm] > m->LIM[LM_weights]) {
        report(m, "the rule base diverged: %s = %g N m exceeds max_weights", "||W||", m->y[CO_W_norm]);
        return 1;
    }
    m->stale = 0;
    return 0;
}

/* A sampled controller designed for one period T (CONTROLLER_PERIOD): a step of h = n T runs n
 * periods, the period j from t + j T with the inputs held at their values of t (each one: the
 * outputs, eqs. 3.1, 3.5, 4.6, then an Euler step of the rule base, eqs. 4.8-4.9, over T).
 * Any other h is refused, naming the period. */
int model_do_step(Model *m, double t, double h)
{
    const double T = CONTROLLER_PERIOD;
    double ratio = h / T;
    double n = floor(ratio + 0.5);
    long long j, periods;
    int i;
    char buf[256];
    if (!(n >= 1.0) || fabs(ratio - n) > 1e-6 || n > 1e9) {
        snprintf(buf, sizeof buf, "doStep with communicationStepSize %.17g s: this controller runs at a fixed period "
                 "of %.17g s (%g Hz); the step must be an integer multiple of it", h, T, 1.0 / T);
        if (m->log)
            m->log(m->env, 1, buf);
        return 1;
    }
    periods = (long long)n;
    for (j = 0; j < periods; j++) {
        double tj = j == 0 ? t : t + (double)j * T;
        if (tj != m->time) {
            m->time = tj;
            m->stale = 1;
        }
        if (CONTROLLER_DELAY && m->P[PC_delay_compensation] == DELAYCOMPENSATION_predictor) {
            if (!m->filter_started) {           /* the first tick: the control held is the first outputs */
                m->u_prev[0] = m->yh[CO_u1];
                m->u_prev[1] = m->yh[CO_u2];
            }
            m->predict = 1;
            m->stale = 1;
        }
        i = evaluate(m, 1);
        m->predict = 0;
        if (i)
            return 1;
        if (CONTROLLER_DELAY) {
            m->u_prev[0] = m->yh[CO_u1];        /* what was held over this period */
            m->u_prev[1] = m->yh[CO_u2];
            memcpy(m->yh, m->y, sizeof m->y);
        }
        m->lam_f = m->lam_f_now;     /* the tick is taken: the force filter moves on */
        m->filter_started = 1;
        for (i = 0; i < AP_N; i++)   /* ... and the approach phase */
            m->ap[i] = m->P[AP_SLOTS[i]];
        nfexp_controller_derivative(m->z, m->P, NF_TABLE, N_SUB, m->Rw, NR_ALLOC, m->y, m->dz);
        for (i = 0; i < 5 * N_RULES; i++)
            m->z[i] += T * m->dz[i];
        for (i = 0; i < 5 * N_RULES; i++) {
            if (!isfinite(m->z[i])) {
                report(m, "the rule base diverged (%s) in the step to t = %g s", "non-finite", tj + T);
                return 1;
            }
        }
        m->time = tj + T;
        m->stale = 1;
    }
    return 0;
}
