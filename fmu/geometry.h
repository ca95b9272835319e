/* Kinematics and the holonomic constraint (eqs. 2.1-2.4, 2.7): the C twin of
 * nfexp/models/geometry.py, function by function, with the same operation order. */
#ifndef NFEXP_GEOMETRY_H
#define NFEXP_GEOMETRY_H

#include <math.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* h(q) (eq. 2.3), J = dh/dq (eq. 2.4) and J'q' of the circle; [m^2], [m^2/rad], [m^2/s^2] */
static inline void circle(double q1, double q2, double dq1, double dq2, double l1, double l2, double R,
                   double *h, double *J1, double *J2, double *Jdq)
{
    double d = q1 - q2;
    double k = 2.0 * l1 * l2;
    double sd, w;
    *h = l1 * l1 + l2 * l2 + k * cos(d) - R * R;
    sd = k * sin(d);
    w = dq1 - dq2;
    *J1 = -sd;
    *J2 = sd;
    *Jdq = -k * cos(d) * w * w;
}

/* forward kinematics (eq. 2.1): tip position [m] */
static inline void tip(double q1, double q2, double l1, double l2, double *x, double *y)
{
    *x = l1 * cos(q1) + l2 * cos(q2);
    *y = l1 * sin(q1) + l2 * sin(q2);
}

/* the configuration on the circle (eq. 2.7): delta = q1 - q2, sin, cos, theta offset */
static inline void elbow_geometry(double l1, double l2, double R, double elbow,
                           double *delta, double *sdelta, double *cdelta, double *offset)
{
    double hc = (R * R - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    double d = acos(fmax(-1.0, fmin(1.0, hc)));
    if (elbow < 0.0)
        d = -d;
    *delta = d;
    *sdelta = sin(d);
    *cdelta = cos(d);
    *offset = atan2(l2 * *sdelta, l1 + l2 * *cdelta);
}

#endif
