/* What every model (controller.c, plant.c) does alike, written once: the model_* functions of
 * model.h that only allocate, copy or address the model's struct.  A model includes this after
 * its struct Model, which has the members
 *     model_log_fn log; void *env;   the glue's log callback (never part of the FMU state)
 *     int stale;                     the outputs are to be recomputed
 * and after its slot table, one row per kind of variable (model.h: ModelSlot):
 *     static const ModelSlot SLOTS[] = {{KIND_TIME, T_REAL, offsetof(Model, time), 1}, ...};
 * so that the model's file keeps only its equations and what differs (the calculated parameters,
 * initialisation, update, step).
 */
#ifndef NFEXP_MODEL_BASE_H
#define NFEXP_MODEL_BASE_H

#include <stddef.h>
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

#endif
