/* The interface between the FMI glue (instance.h, written once, behind the adapters fmi2.c and
 * fmi3.c) and one model (controller.c or plant.c: the equations, with model_base.h: what every model
 * does alike).  As in the Modelica Association's Reference FMUs,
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
enum { KIND_TIME = 0, KIND_PARAM, KIND_START, KIND_STATE, KIND_INPUT, KIND_OUTPUT, KIND_SEG, KIND_EXTRA, KIND_INT, KIND_DER, KIND_DIST, KIND_LIMIT };
/* T_CODE: an Integer of the description (a code or the elbow branch) kept in a Real slot of the model */
enum { T_CODE = 2 };

typedef struct {
    const char *name;
    int type, causality, variability, kind, index, has_start;
    double start;
} VarInfo;

/* error: 0 information, 1 error */
typedef void (*model_log_fn)(void *env, int error, const char *message);

typedef struct Model Model;

/* one row of a model's slot table SLOTS (model_base.h): the variables of a kind are count values of
 * type T_REAL (double) or T_INTEGER (int) at offset bytes into struct Model */
typedef struct {
    int kind, type;
    size_t offset;
    int count;
} ModelSlot;

/* Symbols.  An FMU exports its fmi2* / fmi3* functions only (their FMI2_Export / FMI3_Export:
 * __declspec(dllexport) on Windows, default visibility elsewhere).  Everything else is static or
 * hidden, and the functions below, which the glue and the model share, carry the model's prefix
 * (MODEL_PREFIX of config.h: NFController_model_new, NFPlant_model_new), so two models load with
 * RTLD_GLOBAL into one process, or link into one binary, without colliding. */
#if defined(__GNUC__) && __GNUC__ >= 4 && !defined(_WIN32) && !defined(__CYGWIN__)
#define NFEXP_INTERNAL __attribute__((visibility("hidden")))
#else
#define NFEXP_INTERNAL
#endif
#if defined(_WIN32) || defined(__CYGWIN__)
#define NFEXP_EXPORT __declspec(dllexport)
#elif defined(__GNUC__) && __GNUC__ >= 4
#define NFEXP_EXPORT __attribute__((visibility("default")))
#else
#define NFEXP_EXPORT
#endif
/* the model's equations (nfexp_controller_*, nfexp_plant_*): internal to an FMU; a library built
 * with -DNFEXP_EXPORT_HELPERS exports them, for the tests that compare them with the Python models */
#ifndef NFEXP_API
#ifdef NFEXP_EXPORT_HELPERS
#define NFEXP_API NFEXP_EXPORT
#else
#define NFEXP_API NFEXP_INTERNAL
#endif
#endif

#ifndef MODEL_PREFIX
#error "include config.h (which defines MODEL_PREFIX) before model.h"
#endif
#define NFEXP_JOIN_(a, b) a##_##b
#define NFEXP_JOIN(a, b) NFEXP_JOIN_(a, b)
#define model_new NFEXP_JOIN(MODEL_PREFIX, model_new)
#define model_free NFEXP_JOIN(MODEL_PREFIX, model_free)
#define model_real NFEXP_JOIN(MODEL_PREFIX, model_real)
#define model_int NFEXP_JOIN(MODEL_PREFIX, model_int)
#define model_parameters_changed NFEXP_JOIN(MODEL_PREFIX, model_parameters_changed)
#define model_inputs_changed NFEXP_JOIN(MODEL_PREFIX, model_inputs_changed)
#define model_initialize NFEXP_JOIN(MODEL_PREFIX, model_initialize)
#define model_update NFEXP_JOIN(MODEL_PREFIX, model_update)
#define model_do_step NFEXP_JOIN(MODEL_PREFIX, model_do_step)
#define model_state_size NFEXP_JOIN(MODEL_PREFIX, model_state_size)
#define model_state_get NFEXP_JOIN(MODEL_PREFIX, model_state_get)
#define model_state_set NFEXP_JOIN(MODEL_PREFIX, model_state_set)
#define model_states NFEXP_JOIN(MODEL_PREFIX, model_states)
#define model_derivatives NFEXP_JOIN(MODEL_PREFIX, model_derivatives)
#define model_completed_step NFEXP_JOIN(MODEL_PREFIX, model_completed_step)
#define model_next_event NFEXP_JOIN(MODEL_PREFIX, model_next_event)

NFEXP_INTERNAL Model *model_new(model_log_fn log, void *env);   /* zeroed; the glue applies the start values */
NFEXP_INTERNAL void model_free(Model *m);
NFEXP_INTERNAL double *model_real(Model *m, int kind, int index); /* address of a Real slot, NULL if none */
NFEXP_INTERNAL int *model_int(Model *m, int kind, int index);     /* address of an Integer slot, NULL if none */
NFEXP_INTERNAL void model_parameters_changed(Model *m);           /* recompute the calculated parameters */
NFEXP_INTERNAL void model_inputs_changed(Model *m);               /* outputs are stale */
NFEXP_INTERNAL int model_initialize(Model *m, double t0);         /* state from its start parameters; 0 ok */
NFEXP_INTERNAL int model_update(Model *m);                        /* outputs at (time, inputs, state) when stale; 0 ok */
NFEXP_INTERNAL int model_do_step(Model *m, double t, double h);   /* advance the state from t to t + h; 0 ok */
/* the FMU state: every byte of the model (parameters, state, inputs, outputs), but its log callback */
NFEXP_INTERNAL size_t model_state_size(void);
NFEXP_INTERNAL void model_state_get(const Model *m, void *buf);   /* buf: model_state_size() bytes */
NFEXP_INTERNAL void model_state_set(Model *m, const void *buf);

/* model exchange (a model whose config.h defines MODEL_EXCHANGE and N_STATES): the solver of the
 * importing tool integrates the continuous states; the glue sets the time and the states (then calls
 * model_inputs_changed: outputs are stale) and reads the derivatives */
#ifdef MODEL_EXCHANGE
NFEXP_INTERNAL double *model_states(Model *m);                    /* the N_STATES continuous states, in place */
NFEXP_INTERNAL int model_derivatives(Model *m, double *dx);       /* dx = f(time, states, inputs); 0 ok */
NFEXP_INTERNAL int model_completed_step(Model *m);                /* after an accepted solver step: 0 ok */
NFEXP_INTERNAL int model_next_event(const Model *m, double *t);   /* 1 and its time if a time event lies ahead */
#endif

#endif
