/* The two-link arm in absolute angles (eq. 2.5) and the split of f (eqs. 3.4, 3.7): the C twin
 * of nfexp/models/arm.py.  a[0..6] are the lumped parameters a1..a7. */
#ifndef NFEXP_ARM_H
#define NFEXP_ARM_H

#include <math.h>

/* M entries, C q', F(q'), G(q): out = (M11, M12, M22, Cq1, Cq2, F1, F2, G1, G2) */
static inline void dynamics_terms(const double *a, double q1, double q2, double dq1, double dq2, double *o)
{
    double c21 = cos(q2 - q1);
    double s21 = sin(q2 - q1);
    o[0] = a[0];
    o[1] = a[1] * c21;
    o[2] = a[2];
    o[3] = -a[1] * s21 * dq2 * dq2;
    o[4] = a[1] * s21 * dq1 * dq1;
    o[5] = a[3] * dq1;
    o[6] = a[4] * dq2;
    o[7] = a[5] * cos(q1);
    o[8] = a[6] * cos(q2);
}

/* g1..g6 of eq. 3.7 on the constraint, into g[0..5] */
static inline void g_functions(const double *a, double sin_d, double cos_d, double delta,
                        double theta, double dtheta, double v, double dv, double *g)
{
    g[0] = (a[0] + a[1] * cos_d) * dv;
    g[1] = a[1] * sin_d * dtheta * v;
    g[2] = a[3] * dtheta + a[5] * cos(theta);
    g[3] = (a[1] * cos_d + a[2]) * dv;
    g[4] = -a[1] * sin_d * dtheta * v;
    g[5] = a[4] * dtheta + a[6] * cos(theta - delta);
}

#endif
