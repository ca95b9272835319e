/* The FMI glue's version-independent half, written once for FMI 2 and FMI 3 (as the Reference
 * FMUs' cosimulation.c): the instance's life cycle and state machine, logging, the start values,
 * getting and setting variables, doStep, the FMU state and the model-exchange calls, each over the
 * model's functions (model.h).  fmi2.c and fmi3.c are thin adapters: they convert the standard's
 * argument types and status enum, and keep the calls only one standard has.
 *
 * Included by exactly one of fmi2.c / fmi3.c in a binary, after the FMI header, config.h and
 * model.h, and after the adapter's `typedef ... Callbacks;` (what an instance keeps of its importer:
 * the logger and its environment); the adapter then defines emit() (declared below), which hands one
 * message to the importer's logger.  Every function here is static: the binary exports its fmi2* /
 * fmi3* functions only, and two models linked into one binary share no symbol of the glue.
 *
 * Semantics.  Each instance owns its Model (no global state).  Outputs are evaluated from the
 * current inputs, state and time when they are read (or when a step needs them); doStep advances the
 * state over [t, t + h] with the inputs held.  Communication times are computed from a step index
 * (t_base + n h) while the master keeps a constant step, so they carry no summed round-off.  A
 * non-finite input, a diverging state or a call in the wrong state returns an error with a logged
 * message.  The FMU state can be read, restored and serialised (a master may roll back).  A model
 * whose config.h defines MODEL_EXCHANGE (the plant) is also a model-exchange FMU: the importer's
 * solver sets the time and the continuous states and reads their derivatives (event mode and
 * continuous-time mode; the model has no events, no event indicators).
 *
 * Log categories (the description's LogCategories): logAll (information: what the instance did),
 * logStatusError (every error status, with its reason).  At instantiation logAll follows loggingOn
 * and logStatusError is on; setDebugLogging with no categories sets both, with categories the ones
 * named (an unknown name is an error).
 */
#ifndef NFEXP_INSTANCE_H
#define NFEXP_INSTANCE_H

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* the statuses the glue returns: the values of fmi2Status and fmi3Status (OK 0 ... Error 3), so an
 * adapter casts */
typedef enum { S_OK = 0, S_WARNING = 1, S_DISCARD = 2, S_ERROR = 3 } Status;

typedef enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR } State;

/* where an instance is: its state and the step bookkeeping (part of the FMU state) */
typedef struct {
    int state;                   /* State */
    double t_start, t_base, h;   /* communication point n is t_base + n h [s] */
    long long n;
} Progress;

typedef struct {
    Model *model;
    Callbacks cb;
    char name[128];
    int logging;       /* logAll: information messages */
    int log_errors;    /* logStatusError */
    int me;            /* instantiated for model exchange */
    Progress at;
} Instance;

/* a value reference of either standard (fmi2ValueReference, fmi3ValueReference: 32-bit unsigned) */
typedef unsigned int ValueRef;

#if defined(__GNUC__)
#define NFEXP_PRINTF(f, a) __attribute__((format(printf, f, a)))
#else
#define NFEXP_PRINTF(f, a)
#endif

/* ------------------------------------------------------------------ logging */

/* the adapter's: one message (plain text, not a format) to the importer's logger, if it has one */
static void emit(const Callbacks *cb, const char *instance_name, Status status, const char *category,
                 const char *message);

static void NFEXP_PRINTF(3, 4) logf_(const Instance *inst, Status status, const char *fmt, ...)
{
    char buf[512];
    va_list ap;
    if (!inst)
        return;
    if (status == S_OK ? !inst->logging : !inst->log_errors)
        return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    emit(&inst->cb, inst->name, status, status == S_OK ? "logAll" : "logStatusError", buf);
}

/* the model's messages (model_log_fn): error 1 is an error status, 0 information */
static void model_log(void *env, int error, const char *message)
{
    logf_((Instance *)env, error ? S_ERROR : S_OK, "%s", message);
}

/* log the error and enter the error state */
static Status NFEXP_PRINTF(2, 3) fail(Instance *inst, const char *fmt, ...)
{
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    logf_(inst, S_ERROR, "%s", buf);
    inst->at.state = ST_ERROR;
    return S_ERROR;
}

/* a model call failed (it logged why): the error state */
static Status model_failed(Instance *inst)
{
    inst->at.state = ST_ERROR;
    return S_ERROR;
}

static Status set_debug_logging(Instance *inst, const char *fn, int on, size_t n, const char *const categories[])
{
    size_t i;
    if (!inst) return S_ERROR;
    if (n == 0) {
        inst->logging = inst->log_errors = on ? 1 : 0;
        return S_OK;
    }
    if (!categories) return fail(inst, "%s: categories is NULL", fn);
    for (i = 0; i < n; i++) {
        const char *cat = categories[i] ? categories[i] : "(null)";
        if (strcmp(cat, "logAll") == 0)
            inst->logging = on ? 1 : 0;
        else if (strcmp(cat, "logStatusError") == 0)
            inst->log_errors = on ? 1 : 0;
        else {
            inst->log_errors = 1;
            logf_(inst, S_ERROR, "%s: unknown log category \"%s\" (this FMU has logAll, logStatusError)", fn, cat);
            return S_ERROR;
        }
    }
    return S_OK;
}

/* ------------------------------------------------------------------ life cycle */

static void apply_start_values(Instance *inst)
{
    int vr;
    for (vr = 0; vr < NV; vr++) {
        const VarInfo *v = &VARS[vr];
        if (!v->has_start)
            continue;
        if (v->type == T_REAL || v->type == T_CODE) {
            double *p = model_real(inst->model, v->kind, v->index);
            if (p) *p = v->start;
        } else {
            int *p = model_int(inst->model, v->kind, v->index);
            if (p) *p = (int)v->start;
        }
    }
    model_parameters_changed(inst->model);
}

/* a new instance with its model at the start values, or NULL (logged): refused with the adapter's
 * reason when refusal is not NULL, or when token is not this binary's (token_word names it: "GUID",
 * "instantiation token") */
static Instance *instantiate(const char *name, const Callbacks *cb, int logging_on, int me, const char *refusal,
                             const char *token, const char *token_word)
{
    Instance *inst = (Instance *)calloc(1, sizeof(Instance));
    if (!inst)
        return NULL;
    inst->cb = *cb;
    snprintf(inst->name, sizeof inst->name, "%s", name ? name : "?");
    inst->logging = logging_on ? 1 : 0;
    inst->log_errors = 1;
    inst->me = me;
    if (refusal) {
        logf_(inst, S_ERROR, "%s", refusal);
        free(inst);
        return NULL;
    }
    if (!token || strcmp(token, INSTANTIATION_TOKEN) != 0) {
        logf_(inst, S_ERROR, "wrong %s %s (this binary is %s)", token_word, token ? token : "(null)", INSTANTIATION_TOKEN);
        free(inst);
        return NULL;
    }
    inst->model = model_new(model_log, inst);
    if (!inst->model) {
        free(inst);
        return NULL;
    }
    apply_start_values(inst);
    inst->at.state = ST_INSTANTIATED;
    logf_(inst, S_OK, "instantiated %s for %s", MODEL_IDENTIFIER, me ? "model exchange" : "co-simulation");
    return inst;
}

static void free_instance(Instance *inst)
{
    if (!inst) return;
    model_free(inst->model);
    free(inst);
}

/* the start time (FMI 2 setupExperiment, FMI 3 enterInitializationMode); refused says why not now */
static Status setup_experiment(Instance *inst, const char *fn, const char *refused, double start_time)
{
    if (!inst) return S_ERROR;
    if (inst->at.state != ST_INSTANTIATED)
        return fail(inst, "%s: %s", fn, refused);
    inst->at.t_start = start_time;
    *model_real(inst->model, KIND_TIME, 0) = start_time;
    return S_OK;
}

static Status enter_initialization(Instance *inst, const char *fn)
{
    if (!inst) return S_ERROR;
    if (inst->at.state != ST_INSTANTIATED)
        return fail(inst, "%s: not after instantiate", fn);
    inst->at.state = ST_INIT;
    logf_(inst, S_OK, "initialization mode (start time %g s)", inst->at.t_start);
    return S_OK;
}

static Status exit_initialization(Instance *inst, const char *fn)
{
    if (!inst) return S_ERROR;
    if (inst->at.state != ST_INIT)
        return fail(inst, "%s: not in initialization mode", fn);
    if (model_initialize(inst->model, inst->at.t_start))
        return model_failed(inst);
    inst->at.t_base = inst->at.t_start;
    inst->at.n = 0;
    inst->at.h = 0.0;
    inst->at.state = ST_STEP;
    logf_(inst, S_OK, "initialised at t = %g s", inst->at.t_start);
    return S_OK;
}

static Status terminate(Instance *inst)
{
    if (!inst) return S_ERROR;
    logf_(inst, S_OK, "terminated at t = %g s", *model_real(inst->model, KIND_TIME, 0));
    inst->at.state = ST_TERMINATED;
    return S_OK;
}

static Status reset(Instance *inst)
{
    Model *fresh;
    if (!inst) return S_ERROR;
    fresh = model_new(model_log, inst);
    if (!fresh) return S_ERROR;
    model_free(inst->model);
    inst->model = fresh;
    apply_start_values(inst);
    inst->at.t_start = 0.0;
    inst->at.state = ST_INSTANTIATED;
    return S_OK;
}

/* ------------------------------------------------------------------ variables */

/* evaluate the outputs when a master reads any of them in initialization or step mode */
static Status refresh(Instance *inst)
{
    if (inst->at.state == ST_INIT) {
        /* outputs during initialization: from the start values, the state as it will start */
        return model_initialize(inst->model, inst->at.t_start) ? S_ERROR : S_OK;
    }
    if (inst->at.state == ST_STEP && model_update(inst->model))
        return S_ERROR;
    return S_OK;
}

/* may this variable be set now? */
static int settable(const Instance *inst, const VarInfo *v)
{
    if (v->causality == C_INPUT)
        return inst->at.state == ST_INSTANTIATED || inst->at.state == ST_INIT || inst->at.state == ST_STEP;
    if (v->causality == C_PARAMETER) {
        if (inst->at.state == ST_INSTANTIATED || inst->at.state == ST_INIT)
            return 1;
        return inst->at.state == ST_STEP && v->variability == V_TUNABLE;
    }
    return 0;
}

/* the checks before any get: fn names the call, first the standard's enterInitializationMode */
static Status can_get(Instance *inst, const char *fn, const char *first, const char *section, size_t nvr, size_t nvalues)
{
    if (!inst || inst->at.state == ST_ERROR) return S_ERROR;
    if (inst->at.state == ST_INSTANTIATED)
        return fail(inst, "%s: no values before %s (%s)", fn, first, section);
    if (nvalues < nvr) return fail(inst, "%s: nValues < nValueReferences", fn);
    return S_OK;
}

/* the variable of value reference vr if it has the type asked (real: a Real; else an Integer, or a code
 * kept in a Real slot), else NULL, failed: a_type names the type ("a Float64", "an Integer") */
static const VarInfo *variable(Instance *inst, const char *fn, const char *a_type, ValueRef vr, int real)
{
    if (vr < NV && (real ? VARS[vr].type == T_REAL : (VARS[vr].type == T_INTEGER || VARS[vr].type == T_CODE)))
        return &VARS[vr];
    fail(inst, "%s: value reference %u is not %s variable", fn, vr, a_type);
    return NULL;
}

/* Real variables (FMI 2 Real, FMI 3 Float64) */
static Status get_reals(Instance *inst, const char *fn, const char *a_type, const ValueRef vr[], size_t nvr, double value[])
{
    size_t i;
    int refreshed = 0;
    for (i = 0; i < nvr; i++) {
        const VarInfo *v = variable(inst, fn, a_type, vr[i], 1);
        double *p;
        if (!v) return S_ERROR;
        if (!refreshed && (v->causality == C_OUTPUT || v->causality == C_CALCULATED || v->causality == C_LOCAL)) {
            if (refresh(inst) != S_OK)
                return model_failed(inst);
            refreshed = 1;
        }
#ifdef MODEL_EXCHANGE
        if (v->kind == KIND_DER) {
            double dx[N_STATES];
            if (inst->at.state == ST_INIT && refresh(inst) != S_OK)
                return model_failed(inst);
            if (model_derivatives(inst->model, dx))
                return model_failed(inst);
            value[i] = dx[v->index];
            continue;
        }
#endif
        p = model_real(inst->model, v->kind, v->index);
        value[i] = p ? *p : NAN;
    }
    return S_OK;
}

/* Integer variables (FMI 2 Integer, FMI 3 Int32): int slots, and the codes kept in Real slots */
static Status get_ints(Instance *inst, const char *fn, const char *a_type, const ValueRef vr[], size_t nvr, int value[])
{
    size_t i;
    for (i = 0; i < nvr; i++) {
        const VarInfo *v = variable(inst, fn, a_type, vr[i], 0);
        int *p;
        if (!v) return S_ERROR;
        if (v->type == T_CODE) {
            double *d = model_real(inst->model, v->kind, v->index);
            value[i] = d ? (int)*d : 0;
            continue;
        }
        p = model_int(inst->model, v->kind, v->index);
        value[i] = p ? *p : 0;
    }
    return S_OK;
}

static Status set_reals(Instance *inst, const char *fn, const char *a_type, const ValueRef vr[], size_t nvr,
                        const double value[], size_t nvalues)
{
    size_t i;
    int params = 0, inputs = 0;
    if (!inst || inst->at.state == ST_ERROR) return S_ERROR;
    if (nvalues < nvr) return fail(inst, "%s: nValues < nValueReferences", fn);
    for (i = 0; i < nvr; i++) {
        const VarInfo *v = variable(inst, fn, a_type, vr[i], 1);
        double *p;
        if (!v) return S_ERROR;
        if (!settable(inst, v))
            return fail(inst, "%s: %s cannot be set now", fn, v->name);
        if (!isfinite(value[i]))
            return fail(inst, "%s: %s = %g is not finite", fn, v->name, value[i]);
        p = model_real(inst->model, v->kind, v->index);
        if (!p)
            return fail(inst, "%s: %s has no slot", fn, v->name);
        *p = value[i];
        if (v->causality == C_INPUT) inputs = 1; else params = 1;
    }
    if (params) model_parameters_changed(inst->model);
    if (inputs) model_inputs_changed(inst->model);
    return S_OK;
}

static Status set_ints(Instance *inst, const char *fn, const char *a_type, const ValueRef vr[], size_t nvr,
                       const int value[], size_t nvalues)
{
    size_t i;
    if (!inst || inst->at.state == ST_ERROR) return S_ERROR;
    if (nvalues < nvr) return fail(inst, "%s: nValues < nValueReferences", fn);
    for (i = 0; i < nvr; i++) {
        const VarInfo *v = variable(inst, fn, a_type, vr[i], 0);
        int *p;
        if (!v) return S_ERROR;
        if (!settable(inst, v))
            return fail(inst, "%s: %s cannot be set now", fn, v->name);
        if (v->type == T_CODE) {
            double *d = model_real(inst->model, v->kind, v->index);
            if (!d)
                return fail(inst, "%s: %s has no slot", fn, v->name);
            *d = (double)value[i];
            continue;
        }
        p = model_int(inst->model, v->kind, v->index);
        if (!p)
            return fail(inst, "%s: %s has no slot", fn, v->name);
        *p = value[i];
    }
    model_parameters_changed(inst->model);
    return S_OK;
}

/* ------------------------------------------------------------------ co-simulation step */

/* doStep(t, h): the model from t to t + h; *last (when not NULL) the time the instance reached */
static Status do_step(Instance *inst, const char *fn, double t, double h, double *last)
{
    double now, t_next;
    if (!inst) return S_ERROR;
    if (inst->me)
        return fail(inst, "%s: the instance was instantiated for model exchange", fn);
    if (inst->at.state != ST_STEP)
        return fail(inst, "%s: not in step mode", fn);
    if (!(h > 0.0) || !isfinite(t) || !isfinite(h))
        return fail(inst, "%s: bad step t = %g, h = %g", fn, t, h);
    /* a step starts where the last one ended (FMI 2.0.4, 4.2.2; FMI 3.0, 4.2.1: currentCommunicationPoint
       is the previous one + its communicationStepSize); a master that sums its steps (or converts integer
       time) passes it and h with round-off: keep the index and the step and use the exact t_base + n h;
       another step size starts a new base at the current time */
    now = inst->at.t_base + (double)inst->at.n * inst->at.h;
    if (fabs(t - now) > 1e-9 * fmax(1.0, fabs(now)) + 1e-6 * h) {
        if (last) *last = now;
        return fail(inst, "%s: currentCommunicationPoint = %.17g s, but the instance is at t = %.17g s (a step "
                    "starts where the last one ended)", fn, t, now);
    }
    if (inst->at.h > 0.0 && fabs(h - inst->at.h) <= 1e-9 * inst->at.h)
        h = inst->at.h;
    if (h != inst->at.h) {
        inst->at.t_base = now;
        inst->at.h = h;
        inst->at.n = 0;
    }
    t = inst->at.t_base + (double)inst->at.n * h;
    t_next = inst->at.t_base + (double)(inst->at.n + 1) * h;
    if (model_do_step(inst->model, t, h)) {
        if (last) *last = t;
        return model_failed(inst);
    }
    inst->at.n += 1;
    *model_real(inst->model, KIND_TIME, 0) = t_next;
    model_inputs_changed(inst->model);
    if (last) *last = t_next;
    return S_OK;
}

/* ------------------------------------------------------------------ FMU state */

/* canGetAndSetFMUstate, canSerializeFMUstate: the glue's step bookkeeping and every byte of the model.
 * Serialised: a magic number, the size, the instantiation token's hash, then those bytes, so that a
 * state of another build or model is refused. */
#define STATE_MAGIC 0x4e465853u   /* "NFXS" */

typedef struct {
    unsigned magic;
    unsigned long long size, token;
    Progress at;
} StateHead;

static unsigned long long token_hash(void)
{
    const unsigned char *p = (const unsigned char *)INSTANTIATION_TOKEN;
    unsigned long long x = 1469598103934665603ull;
    while (*p) { x ^= *p++; x *= 1099511628211ull; }
    return x;
}

static size_t state_bytes(void) { return sizeof(StateHead) + model_state_size(); }

static int state_ok(const StateHead *head)
{
    return head && head->magic == STATE_MAGIC && head->size == state_bytes() && head->token == token_hash();
}

static Status get_state(Instance *inst, const char *fn, void **s)
{
    StateHead *head;
    if (!inst || !s) return S_ERROR;
    if (inst->at.state == ST_ERROR) {
        logf_(inst, S_ERROR, "%s: the instance is in the error state", fn);
        return S_ERROR;
    }
    head = (StateHead *)(*s ? *s : malloc(state_bytes()));
    if (!head) return fail(inst, "%s: out of memory", fn);
    head->magic = STATE_MAGIC;
    head->size = state_bytes();
    head->token = token_hash();
    head->at = inst->at;
    model_state_get(inst->model, head + 1);
    *s = head;
    return S_OK;
}

static Status set_state(Instance *inst, const char *fn, const void *s)
{
    const StateHead *head = (const StateHead *)s;
    if (!inst) return S_ERROR;
    if (inst->at.state == ST_ERROR) {
        logf_(inst, S_ERROR, "%s: the instance is in the error state", fn);
        return S_ERROR;
    }
    if (!state_ok(head)) return fail(inst, "%s: not a state of this FMU", fn);
    inst->at = head->at;
    model_state_set(inst->model, head + 1);
    return S_OK;
}

static Status free_state(Instance *inst, void **s)
{
    if (!inst || !s) return S_ERROR;
    free(*s);
    *s = NULL;
    return S_OK;
}

static Status serialized_state_size(Instance *inst, const char *fn, const void *s, size_t *n)
{
    if (!inst || !n) return S_ERROR;
    if (!state_ok((const StateHead *)s)) return fail(inst, "%s: not a state of this FMU", fn);
    *n = state_bytes();
    return S_OK;
}

static Status serialize_state(Instance *inst, const char *fn, const void *s, unsigned char b[], size_t n)
{
    if (!inst || !b) return S_ERROR;
    if (!state_ok((const StateHead *)s)) return fail(inst, "%s: not a state of this FMU", fn);
    if (n < state_bytes()) return fail(inst, "%s: the buffer is too small", fn);
    memcpy(b, s, state_bytes());
    return S_OK;
}

static Status deserialize_state(Instance *inst, const char *fn, const unsigned char b[], size_t n, void **s)
{
    StateHead head;
    void *copy;
    if (!inst || !b || !s) return S_ERROR;
    if (n != state_bytes()) return fail(inst, "%s: the size is not that of a state of this FMU", fn);
    memcpy(&head, b, sizeof head);
    if (!state_ok(&head)) return fail(inst, "%s: not a state of this FMU", fn);
    copy = *s ? *s : malloc(n);
    if (!copy) return fail(inst, "%s: out of memory", fn);
    memcpy(copy, b, n);
    *s = copy;
    return S_OK;
}

/* ------------------------------------------------------------------ model exchange */
#ifdef MODEL_EXCHANGE
/* the instance of a model-exchange call, or NULL (an error: logged when it is a co-simulation one) */
static Instance *me_instance(Instance *inst, const char *fn)
{
    if (!inst) return NULL;
    if (!inst->me) {
        fail(inst, "%s: the instance was instantiated for co-simulation", fn);
        return NULL;
    }
    if (inst->at.state == ST_ERROR) return NULL;
    return inst;
}

/* event mode and continuous-time mode are both ST_STEP: the model has no events, so nothing differs;
 * when names the mode the call must follow */
static Status me_mode(Instance *inst, const char *fn, const char *when)
{
    if (!(inst = me_instance(inst, fn))) return S_ERROR;
    if (inst->at.state != ST_STEP) return fail(inst, "%s: %s", fn, when);
    return S_OK;
}

/* 1 and the time when a time event lies ahead (newDiscreteStates / updateDiscreteStates) */
static Status next_event(Instance *inst, const char *fn, int *defined, double *t)
{
    if (!(inst = me_instance(inst, fn))) return S_ERROR;
    *t = 0.0;
    *defined = model_next_event(inst->model, t);
    if (!*defined)
        *t = 0.0;
    return S_OK;
}

static Status completed_integrator_step(Instance *inst, const char *fn)
{
    if (!(inst = me_instance(inst, fn))) return S_ERROR;
    return model_completed_step(inst->model) ? model_failed(inst) : S_OK;
}

static Status set_time(Instance *inst, const char *fn, double time)
{
    if (!(inst = me_instance(inst, fn))) return S_ERROR;
    if (!isfinite(time)) return fail(inst, "%s: the time is not finite", fn);
    *model_real(inst->model, KIND_TIME, 0) = time;
    model_inputs_changed(inst->model);
    return S_OK;
}

/* the checks of a call with the continuous states' vector x of nx */
static Instance *me_vector(Instance *inst, const char *fn, const void *x, size_t nx)
{
    if (!(inst = me_instance(inst, fn)) || (!x && nx)) return NULL;
    if (nx != N_STATES) {
        fail(inst, "%s: the model has %d continuous states", fn, N_STATES);
        return NULL;
    }
    return inst;
}

static Status set_continuous_states(Instance *inst, const char *fn, const double x[], size_t nx)
{
    double *xs;
    size_t i;
    if (!(inst = me_vector(inst, fn, x, nx))) return S_ERROR;
    if (inst->at.state != ST_STEP) return fail(inst, "%s: not after initialization", fn);
    xs = model_states(inst->model);
    for (i = 0; i < nx; i++)
        xs[i] = x[i];
    model_inputs_changed(inst->model);
    return S_OK;
}

static Status get_continuous_states(Instance *inst, const char *fn, double x[], size_t nx)
{
    size_t i;
    if (!(inst = me_vector(inst, fn, x, nx))) return S_ERROR;
    if (inst->at.state == ST_INIT && refresh(inst) != S_OK)
        return model_failed(inst);
    for (i = 0; i < nx; i++)
        x[i] = model_states(inst->model)[i];
    return S_OK;
}

static Status get_derivatives(Instance *inst, const char *fn, double dx[], size_t nx)
{
    double d[N_STATES];
    size_t i;
    if (!(inst = me_vector(inst, fn, dx, nx))) return S_ERROR;
    if (inst->at.state == ST_INIT && refresh(inst) != S_OK)
        return model_failed(inst);
    if (model_derivatives(inst->model, d))
        return model_failed(inst);
    for (i = 0; i < nx; i++)
        dx[i] = d[i];
    return S_OK;
}

static Status get_event_indicators(Instance *inst, const char *fn, size_t nz)
{
    if (!(inst = me_instance(inst, fn))) return S_ERROR;
    return nz == 0 ? S_OK : fail(inst, "%s: the model has no event indicators", fn);
}

static Status get_nominals(Instance *inst, const char *fn, double nominal[], size_t nx)
{
    size_t i;
    if (!(inst = me_vector(inst, fn, nominal, nx))) return S_ERROR;
    for (i = 0; i < nx; i++)
        nominal[i] = 1.0;
    return S_OK;
}
#endif

#endif
