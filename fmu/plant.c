/* The constrained two-link arm (eqs. 2.1-2.6): the C twin of nfexp/models/plant.py, function by
 * function, with the same operation order.
 *
 *   [ M    -(J^T + D) ] [q''] = [ u - C q' - F - G - tau_d          ]
 *   [ J     0         ] [lam]   [ -J'q' - 2 alpha J q' - beta^2 h    ]
 *
 * with D = 0 (the plant alone: the input u is held over a communication step), friction along the
 * surface, or the compliant one-sided contact (issue 18: the free arm pushed by F_n(delta, delta') >= 0,
 * RK4 sub-steps), and the force sensor's low-pass (its state in the Model).  P has layout
 * PP, SEG rows (t, a1..a7) of the true lumped parameters from t on (payloads, parameter changes).
 */
#include <float.h>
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

/* the true a1..a7 in force at time t, into a */
NFEXP_API void nfexp_plant_segment(double t, const double *SEG, int n_seg, double *a)
{
    int row = 0, i, j;
    for (i = 0; i < n_seg; i++)
        if (t >= SEG[i * SEGC_N])
            row = i;
    for (j = 0; j < 7; j++)
        a[j] = SEG[row * SEGC_N + 1 + j];
}

/* tau_d1, tau_d2 of the torque events (rows of layout DT: torque_step, torque_sine) at time t on the side of
 * the events that time tb is on (which rows are on is decided at tb, their values taken at t), into td: the
 * twin of nfexp.models.disturbances.disturbance_on for these kinds (eq. 2.5), same operation order */
NFEXP_API void nfexp_plant_torques_on(double t, double tb, const double *DIST, int n, double *td)
{
    double td1 = 0.0, td2 = 0.0, val;
    int i;
    for (i = 0; i < n; i++) {
        const double *r = DIST + i * DT_N;
        if (tb < r[DT_t_start] || tb >= r[DT_t_end])
            continue;
        if ((int)r[DT_kind] == DISTURBANCEKIND_torque_step)
            val = r[DT_amplitude];
        else
            val = r[DT_amplitude] * sin(2.0 * M_PI * r[DT_frequency] * (t - r[DT_t_start]) + r[DT_phase]);
        if ((int)r[DT_target] == DISTURBANCETARGET_joint1)
            td1 += val;
        else
            td2 += val;
    }
    td[0] = td1;
    td[1] = td2;
}

/* the torques at time t, right-continuous (an event at t is on): nfexp.models.disturbances.disturbance */
NFEXP_API void nfexp_plant_torques(double t, const double *DIST, int n, double *td)
{
    nfexp_plant_torques_on(t, t, DIST, n, td);
}

/* the first event time e with t0 < e < t1, or t1 if none [s]: a torque event switching on or off (t_start,
 * t_end of a DIST row aimed at a joint) or a plant segment starting (SEG row >= 1); the twin of
 * nfexp.models.disturbances.event_in(..., plant_only=True), same order */
NFEXP_API double nfexp_plant_event_in(double t0, double t1, const double *DIST, int n, const double *SEG,
                                      int n_seg)
{
    double e = t1, s;
    int i;
    for (i = 1; i < n_seg; i++) {
        s = SEG[i * SEGC_N];
        if (t0 < s && s < e)
            e = s;
    }
    for (i = 0; i < n; i++) {
        const double *r = DIST + i * DT_N;
        if ((int)r[DT_target] == DISTURBANCETARGET_force_sensor)
            continue;
        s = r[DT_t_start];
        if (t0 < s && s < e)
            e = s;
        s = r[DT_t_end];
        if (t0 < s && s < e)
            e = s;
    }
    return e;
}

/* d s / d q of the tip's arc length along its circle |tip| = r: T = r d phi / d q, and r (eq. 2.1):
 * d phi / d q_i = (x dy/dq_i - y dx/dq_i) / r^2; T in m/rad, r in m */
NFEXP_API void nfexp_plant_tangent_jacobian(double q1, double q2, double l1, double l2, double *T1, double *T2,
                                            double *r)
{
    double x, y;
    tip(q1, q2, l1, l2, &x, &y);
    *r = sqrt(x * x + y * y);
    *T1 = l1 * (x * cos(q1) + y * sin(q1)) / *r;
    *T2 = l2 * (x * cos(q2) + y * sin(q2)) / *r;
}

/* the compliant surface's normal force F_n >= 0 [N] from the penetration delta = R - r [m] and its rate
 * [m/s]: linear max(0, k delta + c delta'), Hunt-Crossley max(0, k delta^n (1 + 3/2 alpha delta')); 0 off it */
NFEXP_API double nfexp_plant_normal_force(const double *P, double pen, double dpen)
{
    double f;
    if (pen <= 0.0)
        return 0.0;
    if (P[PP_contact_law] == 0.0)
        f = P[PP_stiffness] * pen + P[PP_damping] * dpen;
    else
        f = P[PP_stiffness] * pow(pen, P[PP_exponent]) * (1.0 + 1.5 * P[PP_dissipation] * dpen);
    return f > 0.0 ? f : 0.0;
}

/* the plant solved at one instant: out = (ddq1, ddq2, lam, h); lam in N/m.
 * Rigid contact: the KKT system above, with friction F_t = -(mu F_n tanh(v_t / v_stick) + c_v v_t),
 * F_n = 2 r |lam|, along the tip's tangent (solved with lam >= 0 assumed, again with lam < 0 if wrong).
 * Compliant contact: the free arm, M q'' = b + F_n dr/dq + F_t T + D lam, dr/dq = J / (2 r), lam = F_n / (2 R). */
NFEXP_API void nfexp_plant_solve(const double *a, const double *P, double q1, double q2, double dq1, double dq2,
                                 double u1, double u2, double td1, double td2, double D1, double D2, double *out)
{
    double o[9], h, J1, J2, Jdq, b1, b2, al, be, c, det, y1, y2, K1, K2, z1, z2, lam, mu, cv, T1, T2, vt, r, sg, w;
    int friction, it;
    dynamics_terms(a, q1, q2, dq1, dq2, o);
    circle(q1, q2, dq1, dq2, P[PP_l1], P[PP_l2], P[PP_R], &h, &J1, &J2, &Jdq);
    b1 = u1 - o[3] - o[5] - o[7] - td1;
    b2 = u2 - o[4] - o[6] - o[8] - td2;
    det = o[0] * o[2] - o[1] * o[1];
    mu = P[PP_mu];
    cv = P[PP_viscous];
    friction = mu > 0.0 || cv > 0.0;
    T1 = T2 = vt = 0.0;
    r = P[PP_R];
    if (friction || P[PP_contact] != 0.0) {
        nfexp_plant_tangent_jacobian(q1, q2, P[PP_l1], P[PP_l2], &T1, &T2, &r);
        vt = T1 * dq1 + T2 * dq2;
    }
    if (P[PP_contact] != 0.0) {
        double R = P[PP_R], pen = R - r, dpen = -(J1 * dq1 + J2 * dq2) / (2.0 * r), Fn, Ft = 0.0, Q1, Q2;
        Fn = nfexp_plant_normal_force(P, pen, dpen);
        lam = Fn / (2.0 * R);
        if (friction && Fn > 0.0)
            Ft = -(mu * Fn * tanh(vt / P[PP_v_stick]) + cv * vt);
        Q1 = b1 + Fn * J1 / (2.0 * r) + Ft * T1 + D1 * lam;
        Q2 = b2 + Fn * J2 / (2.0 * r) + Ft * T2 + D2 * lam;
        out[0] = (o[2] * Q1 - o[1] * Q2) / det;
        out[1] = (o[0] * Q2 - o[1] * Q1) / det;
        out[2] = lam;
        out[3] = h;
        return;
    }
    al = P[PP_alpha];
    be = P[PP_beta];
    c = -Jdq - 2.0 * al * (J1 * dq1 + J2 * dq2) - be * be * h;
    K1 = J1 + D1;
    K2 = J2 + D2;
    if (friction) {
        b1 -= cv * vt * T1;
        b2 -= cv * vt * T2;
    }
    /* y = M^-1 b, z = M^-1 (J^T + D - friction per unit lam) */
    y1 = (o[2] * b1 - o[1] * b2) / det;
    y2 = (o[0] * b2 - o[1] * b1) / det;
    sg = 1.0;
    z1 = z2 = lam = 0.0;
    for (it = 0; it < 2; it++) {
        if (friction) {
            w = 2.0 * r * mu * tanh(vt / P[PP_v_stick]) * sg;
            K1 = J1 + D1 - w * T1;
            K2 = J2 + D2 - w * T2;
        }
        z1 = (o[2] * K1 - o[1] * K2) / det;
        z2 = (o[0] * K2 - o[1] * K1) / det;
        lam = (c - (J1 * y1 + J2 * y2)) / (J1 * z1 + J2 * z2);
        if (!friction || mu == 0.0 || lam * sg >= 0.0)
            break;
        sg = -1.0;
    }
    out[0] = y1 + lam * z1;
    out[1] = y2 + lam * z2;
    out[2] = lam;
    out[3] = h;
}

/* the outputs (layout PO) at state xp with the solved ddq, lam and h */
NFEXP_API void nfexp_plant_outputs(const double *xp, const double *P, double ddq1, double ddq2, double lam,
                                   double h, double *yp)
{
    double q1 = xp[0], q2 = xp[1], xt, yt;
    yp[PO_q1] = q1;
    yp[PO_q2] = q2;
    yp[PO_dq1] = xp[2];
    yp[PO_dq2] = xp[3];
    yp[PO_ddq1] = ddq1;
    yp[PO_ddq2] = ddq2;
    yp[PO_lam] = lam;
    tip(q1, q2, P[PP_l1], P[PP_l2], &xt, &yt);
    yp[PO_x] = xt;
    yp[PO_y] = yt;
    yp[PO_h] = h;
    yp[PO_phi] = atan2(yt, xt);
    yp[PO_F_tip] = 2.0 * P[PP_R] * lam;
    yp[PO_lam_sensor] = lam;   /* an ideal sensor; the FMU's low-pass state replaces it (model_update) */
}

/* dxp of the plant alone (D = 0) with the true a1..a7 in a */
static void plant_derivative(const double *xp, double u1, double u2, double td1, double td2, const double *P,
                             const double *a, double *dxp)
{
    double s[4];
    nfexp_plant_solve(a, P, xp[0], xp[1], xp[2], xp[3], u1, u2, td1, td2, 0.0, 0.0, s);
    dxp[0] = xp[2];
    dxp[1] = xp[3];
    dxp[2] = s[0];
    dxp[3] = s[1];
}

/* one RK4 step of xp (in place) under u held; td[0..5] = tau_d at t, t + dt/2, t + dt; one piece without
 * events inside (nfexp_plant_step cuts a step at them): the segment in force at the midpoint t + dt/2 for
 * all four stages (the end stage sees the left limit of a switch at t + dt) */
NFEXP_API void nfexp_plant_rk4_step(double t, double dt, double *xp, double u1, double u2, const double *td,
                                    const double *P, const double *SEG, int n_seg, double *a)
{
    double k1[4], k2[4], k3[4], k4[4], xs[4], h2 = 0.5 * dt, w;
    int i;
    nfexp_plant_segment(t + h2, SEG, n_seg, a);
    plant_derivative(xp, u1, u2, td[0], td[1], P, a, k1);
    for (i = 0; i < 4; i++)
        xs[i] = xp[i] + h2 * k1[i];
    plant_derivative(xs, u1, u2, td[2], td[3], P, a, k2);
    for (i = 0; i < 4; i++)
        xs[i] = xp[i] + h2 * k2[i];
    plant_derivative(xs, u1, u2, td[2], td[3], P, a, k3);
    for (i = 0; i < 4; i++)
        xs[i] = xp[i] + dt * k3[i];
    plant_derivative(xs, u1, u2, td[4], td[5], P, a, k4);
    w = dt / 6.0;
    for (i = 0; i < 4; i++)
        xp[i] += w * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

/* the plant's step over dt from t under u held (the twin of nfexp.models.plant.plant_step): one RK4 step,
 * or constraint.compliant.substeps RK4 steps of dt / substeps (a stiff contact), each cut into pieces at the
 * events inside it (nfexp_plant_event_in); each piece's stages take the torque events DIST (n rows of layout
 * DT) plus the held inputs tdin[0..1], and the segment, on its interior's side of the events */
NFEXP_API void nfexp_plant_step(double t, double dt, double *xp, double u1, double u2, const double *P,
                                const double *SEG, int n_seg, double *a, const double *DIST, int n,
                                const double *tdin)
{
    double td[6], hs, tj, t1, s, e, h, tb;
    int ns = (int)P[PP_contact_substeps], j, k;
    if (ns < 1)
        ns = 1;
    hs = dt / ns;
    for (j = 0; j < ns; j++) {
        tj = t + j * hs;
        t1 = tj + hs;
        s = tj;
        for (;;) {
            e = nfexp_plant_event_in(s, t1, DIST, n, SEG, n_seg);
            h = (s == tj && e == t1) ? hs : e - s;
            tb = s + 0.5 * h;
            for (k = 0; k < 3; k++) {
                nfexp_plant_torques_on(s + 0.5 * k * h, tb, DIST, n, td + 2 * k);
                td[2 * k] += tdin[0];
                td[2 * k + 1] += tdin[1];
            }
            nfexp_plant_rk4_step(s, h, xp, u1, u2, td, P, SEG, n_seg, a);
            if (e == t1)
                break;
            s = e;
        }
    }
}

/* the force sensor's first-order low-pass over one step dt with lam held (exact): s' = a s + (1 - a) lam,
 * a = exp(-2 pi f_b dt), f_b = constraint.sensor_bandwidth [Hz]: the step of ds/dt = 2 pi f_b (lam - s), which
 * the model-exchange plant integrates as a state (sensor_derivative) */
NFEXP_API double nfexp_plant_sensor(const double *P, double dt, double s, double lam)
{
    double as = exp(-2.0 * M_PI * P[PP_sensor_bandwidth] * dt);
    return as * s + (1.0 - as) * lam;
}

/* delta, sin, cos, offset of the initial branch (eq. 2.7) */
NFEXP_API void nfexp_plant_calculated_parameters(double *P)
{
    elbow_geometry(P[PP_l1], P[PP_l2], P[PP_R], P[PP_elbow],
                   &P[PP_delta], &P[PP_sin_delta], &P[PP_cos_delta], &P[PP_theta_offset]);
}

/* ------------------------------------------------------------------ the model behind the FMU */

#define MAX_SUBSTEPS 1000000   /* a bound, so that no parameter value makes a step hang */
#define NTD_ALLOC (N_TD > 0 ? N_TD : 1)

struct Model {
    double time;
    double P[PP_N];              /* parameters, layout PP */
    double SEG[N_SEG * SEGC_N];  /* first row: t = -inf and a1..a7; then one row per change */
    double xp0[XP_N];            /* initial state (parameters q1_0 ...) */
    double xp[XM_N];             /* state q1, q2, dq1, dq2 (layout XP), then the force sensor's low-pass output
                                    lam_s [N/m] (constraint.sensor_bandwidth > 0; layout XM): contiguous, the
                                    continuous states of model exchange (N_STATES of them) */
    double in[PI_N];             /* inputs u1, u2, tau_d1, tau_d2 */
    double yp[PO_N];
    double LIM[LM_N];            /* the divergence limits (layout LM: simulation.limits); the plant checks speed, force */
    double extra[1];             /* dt (the RK4 step) */
    double DIST[NTD_ALLOC * DT_N];  /* the torque events the plant evaluates itself (layout DT) */
    double a[7];
    int stale;
    model_log_fn log;
    void *env;
};

static void report(Model *m, const char *msg)
{
    if (m->log)
        m->log(m->env, 1, msg);
}

/* where the glue finds each kind of variable (model_base.h) */
static const ModelSlot SLOTS[] = {
    {KIND_TIME, T_REAL, offsetof(Model, time), 1},
    {KIND_PARAM, T_REAL, offsetof(Model, P), PP_N},
    {KIND_SEG, T_REAL, offsetof(Model, SEG), N_SEG * SEGC_N},
    {KIND_START, T_REAL, offsetof(Model, xp0), XP_N},
    {KIND_INPUT, T_REAL, offsetof(Model, in), PI_N},
    {KIND_OUTPUT, T_REAL, offsetof(Model, yp), PO_N},
    {KIND_EXTRA, T_REAL, offsetof(Model, extra), 1},
    {KIND_LIMIT, T_REAL, offsetof(Model, LIM), LM_N},
    {KIND_DIST, T_REAL, offsetof(Model, DIST), N_TD * DT_N},
};

#include "model_base.h"

/* the real contact's parameters (constraint.contact, .compliant, .friction, .sensor_bandwidth: the ranges of
 * the config schema): codes, a positive stiffness, no negative damping, dissipation or friction, an exponent
 * in [1, 3], a positive v_stick, whole sub-steps in [1, 1000], a sensor bandwidth >= 0; 0 ok */
static int bad_contact(const double *P, char *buf, size_t n)
{
    double ns = P[PP_contact_substeps];
    if (bad_code(P[PP_contact], CONTACT_N) || bad_code(P[PP_contact_law], CONTACTLAW_N)) {
        snprintf(buf, n, "contact = %g (0 rigid, 1 compliant), contact_law = %g (0 linear, 1 hunt_crossley): "
                 "not a code", P[PP_contact], P[PP_contact_law]);
        return 1;
    }
    if (!(P[PP_stiffness] > 0.0) || !isfinite(P[PP_stiffness]) || !(P[PP_damping] >= 0.0) ||
        !(P[PP_dissipation] >= 0.0) || !(P[PP_exponent] >= 1.0 && P[PP_exponent] <= 3.0)) {
        snprintf(buf, n, "stiffness = %g N/m must be positive, damping = %g N s/m and dissipation = %g s/m not "
                 "negative, exponent = %g in [1, 3]", P[PP_stiffness], P[PP_damping], P[PP_dissipation],
                 P[PP_exponent]);
        return 1;
    }
    if (!(ns >= 1.0 && ns <= 1000.0 && ns == floor(ns))) {
        snprintf(buf, n, "contact_substeps = %g: a whole number of RK4 sub-steps in [1, 1000]", ns);
        return 1;
    }
    if (!(P[PP_mu] >= 0.0) || !(P[PP_viscous] >= 0.0) || !(P[PP_v_stick] > 0.0)) {
        snprintf(buf, n, "friction mu = %g and viscous = %g N s/m must not be negative, v_stick = %g m/s must be "
                 "positive", P[PP_mu], P[PP_viscous], P[PP_v_stick]);
        return 1;
    }
    if (!(P[PP_sensor_bandwidth] >= 0.0) || !isfinite(P[PP_sensor_bandwidth])) {
        snprintf(buf, n, "sensor_bandwidth = %g Hz must not be negative", P[PP_sensor_bandwidth]);
        return 1;
    }
    return 0;
}

void model_parameters_changed(Model *m)
{
    nfexp_plant_calculated_parameters(m->P);
    m->SEG[0] = -INFINITY;
    m->stale = 1;
}

static int check_state(Model *m, double t)
{
    char buf[256];
    int i;
    for (i = 0; i < XP_N; i++) {
        if (!isfinite(m->xp[i])) {
            snprintf(buf, sizeof buf, "the plant state diverged at t = %g s (non-finite)", t);
            report(m, buf);
            return 1;
        }
    }
    if (fabs(m->xp[2]) > m->LIM[LM_speed] || fabs(m->xp[3]) > m->LIM[LM_speed]) {
        snprintf(buf, sizeof buf, "the plant diverged at t = %g s: |dq| = %g rad/s > max_speed = %g rad/s",
                 t, fmax(fabs(m->xp[2]), fabs(m->xp[3])), m->LIM[LM_speed]);
        report(m, buf);
        return 1;
    }
    return 0;
}

/* the parameters a master may have set, before the first step: each out of range is refused with
 * its name, value and range (FMI: exitInitializationMode returns an error) */
static int check_parameters(Model *m)
{
    char buf[320], which[64];
    int r;
    if (bad_geometry(m->P[PP_l1], m->P[PP_l2], m->P[PP_R], m->P[PP_elbow], buf, sizeof buf) ||
        (bad_code(m->P[PP_constraint], CONSTRAINT_N) &&
         snprintf(buf, sizeof buf, "constraint = %g is not a constraint code (0 .. %d)", m->P[PP_constraint],
                  CONSTRAINT_N - 1) > 0)) {
        report(m, buf);
        return 1;
    }
    for (r = 0; r < N_SEG; r++) {
        if (r == 0)
            snprintf(which, sizeof which, "the true lumped parameters");
        else
            snprintf(which, sizeof which, "change_%d (from t = %g s)", r, m->SEG[r * SEGC_N]);
        if (bad_lumped(m->SEG + r * SEGC_N + 1, which, buf, sizeof buf)) {
            report(m, buf);
            return 1;
        }
    }
    for (r = 0; r < N_TD; r++) {
        const double *d = m->DIST + r * DT_N;
        if ((d[DT_kind] != DISTURBANCEKIND_torque_step && d[DT_kind] != DISTURBANCEKIND_torque_sine) ||
            (d[DT_target] != DISTURBANCETARGET_joint1 && d[DT_target] != DISTURBANCETARGET_joint2) ||
            !isfinite(d[DT_amplitude]) || !isfinite(d[DT_frequency]) || !isfinite(d[DT_phase]) ||
            !(d[DT_t_end] > d[DT_t_start])) {
            snprintf(buf, sizeof buf, "torque_%d: kind = %g (0 step, 1 sine), target = %g (0, 1), amplitude = %g, "
                     "frequency = %g, phase = %g, from %g s to %g s: not a torque event", r + 1, d[DT_kind],
                     d[DT_target], d[DT_amplitude], d[DT_frequency], d[DT_phase], d[DT_t_start], d[DT_t_end]);
            report(m, buf);
            return 1;
        }
    }
    if (!(m->P[PP_alpha] >= 0.0) || !(m->P[PP_beta] >= 0.0)) {
        snprintf(buf, sizeof buf, "Baumgarte alpha = %g, beta = %g 1/s must not be negative", m->P[PP_alpha],
                 m->P[PP_beta]);
        report(m, buf);
        return 1;
    }
    if (bad_contact(m->P, buf, sizeof buf)) {
        report(m, buf);
        return 1;
    }
    return 0;
}

int model_initialize(Model *m, double t0)
{
    int i;
    char buf[128];
    if (!(m->extra[0] > 0.0) || !isfinite(m->extra[0])) {
        snprintf(buf, sizeof buf, "dt = %g s: the RK4 step must be positive", m->extra[0]);
        report(m, buf);
        return 1;
    }
    if (check_parameters(m))
        return 1;
    for (i = 0; i < XP_N; i++)
        m->xp[i] = m->xp0[i];
    m->time = t0;
    model_parameters_changed(m);
    if (check_state(m, t0))
        return 1;
    m->xp[XM_lam_sensor] = 0.0;
    if (model_update(m))
        return 1;
    m->xp[XM_lam_sensor] = m->yp[PO_lam];    /* the sensor starts settled on the force at t0 (under the inputs set) */
    m->yp[PO_lam_sensor] = m->xp[XM_lam_sensor];
    return 0;
}

int model_update(Model *m)
{
    static const char *names[PI_N] = PI_NAMES;
    double s[4], td[2];
    char buf[256];
    int i;
    if (!m->stale)
        return 0;
    for (i = 0; i < PI_N; i++) {
        if (!isfinite(m->in[i])) {
            snprintf(buf, sizeof buf, "input %s = %g is not finite", names[i], m->in[i]);
            report(m, buf);
            return 1;
        }
    }
    nfexp_plant_segment(m->time, m->SEG, N_SEG, m->a);
    nfexp_plant_torques(m->time, m->DIST, N_TD, td);
    nfexp_plant_solve(m->a, m->P, m->xp[0], m->xp[1], m->xp[2], m->xp[3], m->in[PI_u1], m->in[PI_u2],
                      td[0] + m->in[PI_tau_d1], td[1] + m->in[PI_tau_d2], 0.0, 0.0, s);
    nfexp_plant_outputs(m->xp, m->P, s[0], s[1], s[2], s[3], m->yp);
    if (m->P[PP_sensor_bandwidth] > 0.0)
        m->yp[PO_lam_sensor] = m->xp[XM_lam_sensor];
    if (!isfinite(m->yp[PO_lam])) {
        snprintf(buf, sizeof buf, "the contact force is not finite at t = %g s (singular constraint Jacobian)", m->time);
        report(m, buf);
        return 1;
    }
    if (fabs(m->yp[PO_lam]) > m->LIM[LM_force]) {
        snprintf(buf, sizeof buf, "the plant diverged at t = %g s: |lam| = %g N/m > max_force = %g N/m",
                 m->time, fabs(m->yp[PO_lam]), m->LIM[LM_force]);
        report(m, buf);
        return 1;
    }
    m->stale = 0;
    return 0;
}

/* doStep(t, h): plant steps of dt from t, at t_i = t + i dt (the time grid of nfexp run: a
 * communication point t_k = k h, then its sub-steps t_k + i dt), when h is a multiple of dt;
 * any other h in ceil(h / dt) equal steps.  Each is one RK4 step or contact_substeps of them
 * (nfexp_plant_step); the torque events are evaluated at each stage time and added to the held
 * tau_d inputs; the force sensor's low-pass advances over each step from the force at t_i. */
int model_do_step(Model *m, double t, double h)
{
    double td[2], dt = m->extra[0], q = h / dt, tq;
    int i, n;
    if (!(q >= 0.5) || q > MAX_SUBSTEPS) {
        char buf[160];
        snprintf(buf, sizeof buf, "step h = %g s with dt = %g s: between 1 and 1000000 RK4 steps of dt per step", h, dt);
        report(m, buf);
        return 1;
    }
    n = (int)floor(q + 0.5);
    if (fabs(n * dt - h) > 1e-9 * h) {
        n = (int)ceil(q);
        dt = h / n;
    }
    for (i = 0; i < PI_N; i++) {
        if (!isfinite(m->in[i])) {
            char buf[128];
            snprintf(buf, sizeof buf, "input %d is not finite at t = %g s", i, t);
            report(m, buf);
            return 1;
        }
    }
    for (i = 0; i < n; i++) {
        double ti = t + i * dt;
        if (m->P[PP_sensor_bandwidth] > 0.0) {   /* the sensor sees lam at the step's start under the held u */
            double s[4];
            nfexp_plant_segment(ti, m->SEG, N_SEG, m->a);
            nfexp_plant_torques(ti, m->DIST, N_TD, td);
            nfexp_plant_solve(m->a, m->P, m->xp[0], m->xp[1], m->xp[2], m->xp[3], m->in[PI_u1], m->in[PI_u2],
                              td[0] + m->in[PI_tau_d1], td[1] + m->in[PI_tau_d2], 0.0, 0.0, s);
            m->xp[XM_lam_sensor] = nfexp_plant_sensor(m->P, dt, m->xp[XM_lam_sensor], s[2]);
        }
        nfexp_plant_step(ti, dt, m->xp, m->in[PI_u1], m->in[PI_u2], m->P, m->SEG, N_SEG, m->a, m->DIST, N_TD,
                         m->in + PI_tau_d1);
        tq = t + (i + 1) * dt;
        if (check_state(m, tq))
            return 1;
    }
    m->time = t + h;
    m->stale = 1;
    return 0;
}

/* ------------------------------------------------------------------ model exchange */
#ifdef MODEL_EXCHANGE
/* the force sensor is a continuous state when the FMU was exported with a sensor model (N_STATES 5; a
 * constant the compiler folds: XM_lam_sensor is an enum, so not for #if) */
#define ME_SENSOR (N_STATES > XM_lam_sensor)

/* the states q1, q2, dq1, dq2 (absolute joint angles and rates, layout XP) and, with a force-sensor model,
 * the sensor's output lam_sensor (layout XM) */
double *model_states(Model *m) { return m->xp; }

/* the force sensor's first-order low-pass as a continuous state: der(lam_s) = 2 pi f_b (lam - lam_s) [N/(m s)],
 * f_b = constraint.sensor_bandwidth [Hz] (docs/model.md "Force sensor"; nfexp_plant_sensor is its exact step
 * for lam held over a step) */
static double sensor_derivative(const double *P, double lam_s, double lam)
{
    return 2.0 * M_PI * P[PP_sensor_bandwidth] * (lam - lam_s);
}

/* dx = (dq1, dq2, ddq1, ddq2[, der(lam_sensor)]) at (time, state, inputs held): the KKT or compliant solve
 * of the outputs (eqs. 2.1-2.6 with Baumgarte's alpha, beta; friction), the same function and operation
 * order as one RK4 stage of the co-simulation step; the sensor's low-pass driven by that lam.  The states
 * are fixed at export: a bandwidth set to 0 with the sensor's state, or above 0 without it, is refused */
int model_derivatives(Model *m, double *dx)
{
    if ((m->P[PP_sensor_bandwidth] > 0.0) != ME_SENSOR) {
        char buf[256];
        snprintf(buf, sizeof buf, "sensor_bandwidth = %g Hz: this model-exchange plant was exported %s a force-sensor "
                 "state (export the experiment again with the bandwidth it runs with)", m->P[PP_sensor_bandwidth],
                 ME_SENSOR ? "with" : "without");
        report(m, buf);
        return 1;
    }
    if (model_update(m))
        return 1;
    dx[0] = m->xp[2];
    dx[1] = m->xp[3];
    dx[2] = m->yp[PO_ddq1];
    dx[3] = m->yp[PO_ddq2];
    if (ME_SENSOR)
        dx[XM_lam_sensor] = sensor_derivative(m->P, m->xp[XM_lam_sensor], m->yp[PO_lam]);
    return 0;
}

/* the limits of the co-simulation step (a non-finite state, |dq| > max_speed), after each solver step */
int model_completed_step(Model *m) { return check_state(m, m->time); }

/* the next time event after now: the first parameter change (SEG row, a payload or a change of
 * a1..a7), or a torque event switching on or off (its t_start, t_end: a step's edges) */
int model_next_event(const Model *m, double *t)
{
    int r, found = 0;
    double next = 0.0;
    for (r = 1; r < N_SEG; r++) {
        if (m->SEG[r * SEGC_N] > m->time) {
            next = m->SEG[r * SEGC_N];
            found = 1;
            break;
        }
    }
#if N_TD > 0
    for (r = 0; r < N_TD; r++) {
        const double *d = m->DIST + r * DT_N;
        int e;
        for (e = 0; e < 2; e++) {
            double te = e ? d[DT_t_end] : d[DT_t_start];
            if (te > m->time && isfinite(te) && te < DBL_MAX && (!found || te < next)) {
                next = te;
                found = 1;
            }
        }
    }
#endif
    if (found)
        *t = next;
    return found;
}
#endif
