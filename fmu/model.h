/* The interface between the FMI glue (fmi2.c, fmi3.c: written once) and one model
 * (controller.c or plant.c: the equations).  As in the Modelica Association's Reference FMUs,
 * the glue knows nothing of the equations and the model nothing of FMI.
 *
 * Every FMI variable is described by the generated table VARS of config.h (one row per value
 * reference: type, causality, variability, and where the model keeps it: a kind and an index);
 * the model hands out the address of each slot.  A model keeps all of its parameters, state,
 * inputs and outputs in one struct: no global state, so instances are independent.
 */
#ifndef NFEXP_MODEL_H
#define NFEXP_MODEL_H

#include <stddef.h>

enum { T_REAL = 0, T_INTEGER = 1 };
enum { C_INDEPENDENT = 0, C_PARAMETER, C_CALCULATED, C_INPUT, C_OUTPUT, C_LOCAL };
enum { V_CONSTANT = 0, V_FIXED, V_TUNABLE, V_DISCRETE, V_CONTINUOUS };
/* where a variable lives in the model's struct */
enum { KIND_TIME = 0, KIND_PARAM, KIND_START, KIND_STATE, KIND_INPUT, KIND_OUTPUT, KIND_SEG, KIND_EXTRA, KIND_INT };

typedef struct {
    const char *name;
    int type, causality, variability, kind, index, has_start;
    double start;
} VarInfo;

/* error: 0 information, 1 error */
typedef void (*model_log_fn)(void *env, int error, const char *message);

typedef struct Model Model;

Model *model_new(model_log_fn log, void *env);   /* zeroed; the glue applies the start values */
void model_free(Model *m);
double *model_real(Model *m, int kind, int index); /* address of a Real slot, NULL if none */
int *model_int(Model *m, int kind, int index);     /* address of an Integer slot, NULL if none */
void model_parameters_changed(Model *m);           /* recompute the calculated parameters */
void model_inputs_changed(Model *m);               /* outputs are stale */
int model_initialize(Model *m, double t0);         /* state from its start parameters; 0 ok */
int model_update(Model *m);                        /* outputs at (time, inputs, state) when stale; 0 ok */
int model_do_step(Model *m, double t, double h);   /* advance the state from t to t + h; 0 ok */

#endif
