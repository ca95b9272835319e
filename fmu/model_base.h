/* What every model (controller.c, plant.c) does alike, written once: the model_* functions of
 * model.h that only allocate, copy or address the model's struct.  A model includes this after
 * its struct Model, which has the members
 *     model_log_fn log; void *env;   the glue's log callback (never part of the FMU state)
 *     int stale;                     the outputs are to be recomputed
 * and after its slot table, one row per kind of variable (model.h: ModelSlot):
 *     static const ModelSlot SLOTS[] = {{KIND_TIME, T_REAL, offsetof(Model, time), 1}, ...};
 * so that the model's file keeps only its equations and what differs (the calculated parameters,
 * initialisation, update, step).  Also the parameter-range checks both models make (bad_code,
 * bad_geometry, bad_lumped).
 */
#ifndef NFEXP_MODEL_BASE_H
#define NFEXP_MODEL_BASE_H

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* zeroed (the glue applies the start values), outputs stale */
Model *model_new(model_log_fn log, void *env)
{
    Model *m = (Model *)calloc(1, sizeof(Model));
    if (!m)
        return NULL;
    m->log = log;
    m->env = env;
    m->stale = 1;
    return m;
}

void model_free(Model *m) { free(m); }

/* the slot of (kind, index) of the given type, NULL if the model has none */
static void *model_slot(Model *m, int kind, int type, int index, size_t size)
{
    size_t i;
    for (i = 0; i < sizeof SLOTS / sizeof SLOTS[0]; i++)
        if (SLOTS[i].kind == kind && SLOTS[i].type == type)
            return index >= 0 && index < SLOTS[i].count ? (char *)m + SLOTS[i].offset + (size_t)index * size : NULL;
    return NULL;
}

double *model_real(Model *m, int kind, int index) { return (double *)model_slot(m, kind, T_REAL, index, sizeof(double)); }
int *model_int(Model *m, int kind, int index) { return (int *)model_slot(m, kind, T_INTEGER, index, sizeof(int)); }

void model_inputs_changed(Model *m) { m->stale = 1; }

/* the FMU state (fmi2GetFMUstate ...): the struct's bytes, with the log callback left out */
size_t model_state_size(void) { return sizeof(Model); }

void model_state_get(const Model *m, void *buf)
{
    memcpy(buf, m, sizeof *m);
    memset((char *)buf + offsetof(Model, log), 0, sizeof m->log);
    memset((char *)buf + offsetof(Model, env), 0, sizeof m->env);
}

void model_state_set(Model *m, const void *buf)
{
    model_log_fn log = m->log;
    void *env = m->env;
    memcpy(m, buf, sizeof *m);
    m->log = log;
    m->env = env;
}

/* ---- the parameter ranges both models check at initialisation */

/* a code held in a Real parameter: an integer in [0, n) */
static int bad_code(double v, int n) { return !(v >= 0.0 && v < (double)n && v == floor(v)); }

/* the arm's geometry (eqs. 2.3, 2.7): positive lengths, a circle the tip can reach with the elbow
 * bent (|l1 - l2| < R < l1 + l2, else J = 0 at the start), a branch of +1 or -1; 0 ok, else the message */
static int bad_geometry(double l1, double l2, double R, double elbow, char *buf, size_t n)
{
    if (!(l1 > 0.0) || !(l2 > 0.0)) {
        snprintf(buf, n, "link lengths l1 = %g m, l2 = %g m: both must be positive", l1, l2);
        return 1;
    }
    if (!(R > fabs(l1 - l2) && R < l1 + l2)) {
        snprintf(buf, n, "R = %g m is out of reach: with l1 = %g m and l2 = %g m the tip reaches radii in "
                 "(%g, %g) m", R, l1, l2, fabs(l1 - l2), l1 + l2);
        return 1;
    }
    if (elbow != 1.0 && elbow != -1.0) {
        snprintf(buf, n, "elbow = %g: the branch is +1 (down) or -1 (up)", elbow);
        return 1;
    }
    return 0;
}

/* lumped parameters a1..a7 (eq. 2.5): M positive definite for every q (a1 > 0, a3 > 0,
 * a1 a3 > a2^2), friction b1 = a4, b2 = a5 not negative; 0 ok */
static int bad_lumped(const double *a, const char *which, char *buf, size_t n)
{
    int j;
    for (j = 0; j < 7; j++) {
        if (!isfinite(a[j])) {
            snprintf(buf, n, "%s: a%d = %g is not finite", which, j + 1, a[j]);
            return 1;
        }
    }
    if (!(a[0] > 0.0) || !(a[2] > 0.0) || !(a[0] * a[2] > a[1] * a[1])) {
        snprintf(buf, n, "%s: a1 = %g, a2 = %g, a3 = %g kg m^2 give no positive definite inertia matrix (a mass or "
                 "length not positive): needs a1 > 0, a3 > 0, a1 a3 > a2^2", which, a[0], a[1], a[2]);
        return 1;
    }
    if (a[3] < 0.0 || a[4] < 0.0) {
        snprintf(buf, n, "%s: friction a4 = %g, a5 = %g N m s/rad must not be negative", which, a[3], a[4]);
        return 1;
    }
    return 0;
}

#endif
