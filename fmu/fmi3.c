/* FMI 3.0 co-simulation glue, written once for every nfexp model (model.h).
 *
 * The same semantics as fmi2.c: outputs from the current inputs, state and time when read;
 * doStep advances over [t, t + h] with the inputs held; times from a step index; errors logged.
 * fmpy binds every fmi3* function when it loads a binary, so the model-exchange, scheduled-
 * execution, clock and typed accessors this FMU does not support exist and return fmi3Error.
 *
 * A model whose config.h defines MODEL_EXCHANGE (the plant) is also a model-exchange FMU
 * (fmi3InstantiateModelExchange; no events, no event indicators).  Log categories as in fmi2.c:
 * logAll (information) and logStatusError (errors), honoured as fmi3SetDebugLogging sets them.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "nfexp_layout.h"
#include "config.h"
#include "model.h"

typedef enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR } State;

typedef struct {
    Model *model;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
    char name[128];
    int logging;       /* logAll: information messages */
    int log_errors;    /* logStatusError */
    int me;            /* instantiated for model exchange */
    State state;
    double t_start, t_base, h;
    long long n;
} Instance;

static void logf_(Instance *inst, fmi3Status status, const char *fmt, ...)
{
    char buf[512];
    va_list ap;
    if (!inst || !inst->logger)
        return;
    if (status == fmi3OK ? !inst->logging : !inst->log_errors)
        return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    inst->logger(inst->env, status, status == fmi3OK ? "logAll" : "logStatusError", buf);
}

static void model_log(void *env, int error, const char *message)
{
    logf_((Instance *)env, error ? fmi3Error : fmi3OK, "%s", message);
}

static fmi3Status fail(Instance *inst, const char *what)
{
    logf_(inst, fmi3Error, "%s", what);
    inst->state = ST_ERROR;
    return fmi3Error;
}

static fmi3Status unsupported(fmi3Instance instance, const char *fn)
{
    Instance *inst = (Instance *)instance;
    if (inst)
        logf_(inst, fmi3Error, "%s is not supported by this co-simulation FMU", fn);
    return fmi3Error;
}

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

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[])
{
    Instance *inst = (Instance *)instance;
    size_t i;
    if (!inst) return fmi3Error;
    if (nCategories == 0) {
        inst->logging = inst->log_errors = loggingOn ? 1 : 0;
        return fmi3OK;
    }
    if (!categories) return fail(inst, "fmi3SetDebugLogging: categories is NULL");
    for (i = 0; i < nCategories; i++) {
        const char *cat = categories[i] ? categories[i] : "(null)";
        if (strcmp(cat, "logAll") == 0)
            inst->logging = loggingOn ? 1 : 0;
        else if (strcmp(cat, "logStatusError") == 0)
            inst->log_errors = loggingOn ? 1 : 0;
        else {
            inst->log_errors = 1;
            logf_(inst, fmi3Error, "fmi3SetDebugLogging: unknown log category \"%s\" (this FMU has logAll, "
                  "logStatusError)", cat);
            return fmi3Error;
        }
    }
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    Instance *inst;
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    inst = (Instance *)calloc(1, sizeof(Instance));
    if (!inst)
        return NULL;
    inst->env = instanceEnvironment;
    inst->logger = logMessage;
    inst->logging = loggingOn ? 1 : 0;
    inst->log_errors = 1;
    snprintf(inst->name, sizeof inst->name, "%s", instanceName ? instanceName : "?");
    if (eventModeUsed) {
        logf_(inst, fmi3Error, "%s has no events: eventModeUsed must be false", MODEL_IDENTIFIER);
        free(inst);
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        logf_(inst, fmi3Error, "wrong instantiation token %s (this binary is %s)",
              instantiationToken ? instantiationToken : "(null)", INSTANTIATION_TOKEN);
        free(inst);
        return NULL;
    }
    inst->model = model_new(model_log, inst);
    if (!inst->model) {
        free(inst);
        return NULL;
    }
    apply_start_values(inst);
    inst->state = ST_INSTANTIATED;
    logf_(inst, fmi3OK, "instantiated %s for co-simulation", MODEL_IDENTIFIER);
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                          fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
#ifdef MODEL_EXCHANGE
    Instance *inst;
    (void)resourcePath; (void)visible;
    inst = (Instance *)calloc(1, sizeof(Instance));
    if (!inst)
        return NULL;
    inst->env = instanceEnvironment;
    inst->logger = logMessage;
    inst->logging = loggingOn ? 1 : 0;
    inst->log_errors = 1;
    inst->me = 1;
    snprintf(inst->name, sizeof inst->name, "%s", instanceName ? instanceName : "?");
    if (!instantiationToken || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        logf_(inst, fmi3Error, "wrong instantiation token %s (this binary is %s)",
              instantiationToken ? instantiationToken : "(null)", INSTANTIATION_TOKEN);
        free(inst);
        return NULL;
    }
    inst->model = model_new(model_log, inst);
    if (!inst->model) {
        free(inst);
        return NULL;
    }
    apply_start_values(inst);
    inst->state = ST_INSTANTIATED;
    logf_(inst, fmi3OK, "instantiated %s for model exchange", MODEL_IDENTIFIER);
    return inst;
#else
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError", MODEL_IDENTIFIER " supports co-simulation only");
    return NULL;
#endif
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                               fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError", MODEL_IDENTIFIER " supports co-simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    Instance *inst = (Instance *)instance;
    if (!inst) return;
    model_free(inst->model);
    free(inst);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    Instance *inst = (Instance *)instance;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!inst) return fmi3Error;
    if (inst->state != ST_INSTANTIATED)
        return fail(inst, "fmi3EnterInitializationMode: not after instantiate or reset");
    inst->t_start = startTime;
    *model_real(inst->model, KIND_TIME, 0) = startTime;
    inst->state = ST_INIT;
    logf_(inst, fmi3OK, "initialization mode (start time %g s)", inst->t_start);
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    Instance *inst = (Instance *)instance;
    if (!inst) return fmi3Error;
    if (inst->state != ST_INIT)
        return fail(inst, "fmi3ExitInitializationMode: not in initialization mode");
    if (model_initialize(inst->model, inst->t_start)) {
        inst->state = ST_ERROR;
        return fmi3Error;
    }
    inst->t_base = inst->t_start;
    inst->n = 0;
    inst->h = 0.0;
    inst->state = ST_STEP;
    logf_(inst, fmi3OK, "initialised at t = %g s", inst->t_start);
    return fmi3OK;
}

#ifndef MODEL_EXCHANGE
fmi3Status fmi3EnterEventMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterEventMode"); }
#endif

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    Instance *inst = (Instance *)instance;
    if (!inst) return fmi3Error;
    logf_(inst, fmi3OK, "terminated at t = %g s", *model_real(inst->model, KIND_TIME, 0));
    inst->state = ST_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    Instance *inst = (Instance *)instance;
    Model *fresh;
    if (!inst) return fmi3Error;
    fresh = model_new(model_log, inst);
    if (!fresh) return fmi3Error;
    model_free(inst->model);
    inst->model = fresh;
    apply_start_values(inst);
    inst->t_start = 0.0;
    inst->state = ST_INSTANTIATED;
    return fmi3OK;
}

static fmi3Status refresh(Instance *inst)
{
    if (inst->state == ST_INIT)
        return model_initialize(inst->model, inst->t_start) ? fmi3Error : fmi3OK;
    if (inst->state == ST_STEP && model_update(inst->model))
        return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[], size_t nValues)
{
    Instance *inst = (Instance *)instance;
    size_t i;
    int refreshed = 0;
    if (!inst || inst->state == ST_ERROR) return fmi3Error;
    if (inst->state == ST_INSTANTIATED)
        return fail(inst, "fmi3GetFloat64: no values before fmi3EnterInitializationMode (FMI 3.0, 4.2.4)");
    if (nValues < nvr) return fail(inst, "fmi3GetFloat64: nValues < nValueReferences");
    for (i = 0; i < nvr; i++) {
        const VarInfo *v;
        double *p;
        if (vr[i] >= NV || VARS[vr[i]].type != T_REAL)
            return fail(inst, "fmi3GetFloat64: a value reference is not a Float64");
        v = &VARS[vr[i]];
        if (!refreshed && (v->causality == C_OUTPUT || v->causality == C_CALCULATED || v->causality == C_LOCAL)) {
            if (refresh(inst) != fmi3OK) {
                inst->state = ST_ERROR;
                return fmi3Error;
            }
            refreshed = 1;
        }
#ifdef MODEL_EXCHANGE
        if (v->kind == KIND_DER) {
            double dx[N_STATES];
            if (inst->state == ST_INIT && refresh(inst) != fmi3OK) {
                inst->state = ST_ERROR;
                return fmi3Error;
            }
            if (model_derivatives(inst->model, dx)) {
                inst->state = ST_ERROR;
                return fmi3Error;
            }
            values[i] = dx[v->index];
            continue;
        }
#endif
        p = model_real(inst->model, v->kind, v->index);
        values[i] = p ? *p : NAN;
    }
    return fmi3OK;
}

static int settable(const Instance *inst, const VarInfo *v)
{
    if (v->causality == C_INPUT)
        return inst->state == ST_INSTANTIATED || inst->state == ST_INIT || inst->state == ST_STEP;
    if (v->causality == C_PARAMETER) {
        if (inst->state == ST_INSTANTIATED || inst->state == ST_INIT)
            return 1;
        return inst->state == ST_STEP && v->variability == V_TUNABLE;
    }
    return 0;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[], size_t nValues)
{
    Instance *inst = (Instance *)instance;
    size_t i;
    int params = 0, inputs = 0;
    if (!inst || inst->state == ST_ERROR) return fmi3Error;
    if (nValues < nvr) return fail(inst, "fmi3SetFloat64: nValues < nValueReferences");
    for (i = 0; i < nvr; i++) {
        const VarInfo *v;
        double *p;
        if (vr[i] >= NV || VARS[vr[i]].type != T_REAL)
            return fail(inst, "fmi3SetFloat64: a value reference is not a Float64");
        v = &VARS[vr[i]];
        if (!settable(inst, v)) {
            logf_(inst, fmi3Error, "fmi3SetFloat64: %s cannot be set now", v->name);
            inst->state = ST_ERROR;
            return fmi3Error;
        }
        if (!isfinite(values[i])) {
            logf_(inst, fmi3Error, "fmi3SetFloat64: %s = %g is not finite", v->name, values[i]);
            inst->state = ST_ERROR;
            return fmi3Error;
        }
        p = model_real(inst->model, v->kind, v->index);
        if (!p) return fail(inst, "fmi3SetFloat64: a variable has no slot");
        *p = values[i];
        if (v->causality == C_INPUT) inputs = 1; else params = 1;
    }
    if (params) model_parameters_changed(inst->model);
    if (inputs) model_inputs_changed(inst->model);
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[], size_t nValues)
{
    Instance *inst = (Instance *)instance;
    size_t i;
    if (!inst || inst->state == ST_ERROR) return fmi3Error;
    if (inst->state == ST_INSTANTIATED)
        return fail(inst, "fmi3GetInt32: no values before fmi3EnterInitializationMode (FMI 3.0, 4.2.4)");
    if (nValues < nvr) return fail(inst, "fmi3GetInt32: nValues < nValueReferences");
    for (i = 0; i < nvr; i++) {
        int *p;
        if (vr[i] >= NV || (VARS[vr[i]].type != T_INTEGER && VARS[vr[i]].type != T_CODE))
            return fail(inst, "fmi3GetInt32: a value reference is not an Int32");
        if (VARS[vr[i]].type == T_CODE) {
            double *d = model_real(inst->model, VARS[vr[i]].kind, VARS[vr[i]].index);
            values[i] = d ? (fmi3Int32)*d : 0;
            continue;
        }
        p = model_int(inst->model, VARS[vr[i]].kind, VARS[vr[i]].index);
        values[i] = p ? *p : 0;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[], size_t nValues)
{
    Instance *inst = (Instance *)instance;
    size_t i;
    if (!inst || inst->state == ST_ERROR) return fmi3Error;
    if (nValues < nvr) return fail(inst, "fmi3SetInt32: nValues < nValueReferences");
    for (i = 0; i < nvr; i++) {
        const VarInfo *v;
        int *p;
        if (vr[i] >= NV || (VARS[vr[i]].type != T_INTEGER && VARS[vr[i]].type != T_CODE))
            return fail(inst, "fmi3SetInt32: a value reference is not an Int32");
        v = &VARS[vr[i]];
        if (!settable(inst, v)) {
            logf_(inst, fmi3Error, "fmi3SetInt32: %s cannot be set now", v->name);
            inst->state = ST_ERROR;
            return fmi3Error;
        }
        if (v->type == T_CODE) {
            double *d = model_real(inst->model, v->kind, v->index);
            if (!d) return fail(inst, "fmi3SetInt32: a variable has no slot");
            *d = (double)values[i];
            continue;
        }
        p = model_int(inst->model, v->kind, v->index);
        if (!p) return fail(inst, "fmi3SetInt32: a variable has no slot");
        *p = values[i];
    }
    model_parameters_changed(inst->model);
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    Instance *inst = (Instance *)instance;
    double t_next;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!inst) return fmi3Error;
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (inst->me)
        return fail(inst, "fmi3DoStep: the instance was instantiated for model exchange");
    if (inst->state != ST_STEP)
        return fail(inst, "fmi3DoStep: not in step mode");
    if (!(h > 0.0) || !isfinite(t) || !isfinite(h)) {
        logf_(inst, fmi3Error, "fmi3DoStep: bad step t = %g, h = %g", t, h);
        inst->state = ST_ERROR;
        return fmi3Error;
    }
    /* a step starts where the last one ended (FMI 3.0, 4.2.1: currentCommunicationPoint is the
       previous one + its communicationStepSize); a master that sums its steps (or converts integer
       time) passes it and h with round-off: keep the index and the step and use the exact
       t_base + n h; another step size starts a new base at the current time */
    {
        double now = inst->t_base + (double)inst->n * inst->h;
        if (fabs(t - now) > 1e-9 * fmax(1.0, fabs(now)) + 1e-6 * h) {
            logf_(inst, fmi3Error, "fmi3DoStep: currentCommunicationPoint = %.17g s, but the instance is at "
                  "t = %.17g s (a step starts where the last one ended)", t, now);
            inst->state = ST_ERROR;
            if (lastSuccessfulTime) *lastSuccessfulTime = now;
            return fmi3Error;
        }
        if (inst->h > 0.0 && fabs(h - inst->h) <= 1e-9 * inst->h)
            h = inst->h;
        if (h != inst->h) {
            inst->t_base = now;
            inst->h = h;
            inst->n = 0;
        }
    }
    t = inst->t_base + (double)inst->n * h;
    t_next = inst->t_base + (double)(inst->n + 1) * h;
    if (model_do_step(inst->model, t, h)) {
        inst->state = ST_ERROR;
        if (lastSuccessfulTime) *lastSuccessfulTime = t;
        return fmi3Error;
    }
    inst->n += 1;
    *model_real(inst->model, KIND_TIME, 0) = t_next;
    model_inputs_changed(inst->model);
    if (lastSuccessfulTime) *lastSuccessfulTime = t_next;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterStepMode"); }

/* ---- typed accessors of types this FMU has none of: only the empty call succeeds */
#define NO_VARS_GET(NAME, T) \
fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, T values[], size_t nValues) \
{ (void)vr; (void)values; (void)nValues; if (!instance) return fmi3Error; return nvr == 0 ? fmi3OK : unsupported(instance, #NAME); }
#define NO_VARS_SET(NAME, T) \
fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const T values[], size_t nValues) \
{ (void)vr; (void)values; (void)nValues; if (!instance) return fmi3Error; return nvr == 0 ? fmi3OK : unsupported(instance, #NAME); }

NO_VARS_GET(fmi3GetFloat32, fmi3Float32)
NO_VARS_GET(fmi3GetInt8, fmi3Int8)
NO_VARS_GET(fmi3GetUInt8, fmi3UInt8)
NO_VARS_GET(fmi3GetInt16, fmi3Int16)
NO_VARS_GET(fmi3GetUInt16, fmi3UInt16)
NO_VARS_GET(fmi3GetUInt32, fmi3UInt32)
NO_VARS_GET(fmi3GetInt64, fmi3Int64)
NO_VARS_GET(fmi3GetUInt64, fmi3UInt64)
NO_VARS_GET(fmi3GetBoolean, fmi3Boolean)
NO_VARS_GET(fmi3GetString, fmi3String)
NO_VARS_SET(fmi3SetFloat32, fmi3Float32)
NO_VARS_SET(fmi3SetInt8, fmi3Int8)
NO_VARS_SET(fmi3SetUInt8, fmi3UInt8)
NO_VARS_SET(fmi3SetInt16, fmi3Int16)
NO_VARS_SET(fmi3SetUInt16, fmi3UInt16)
NO_VARS_SET(fmi3SetUInt32, fmi3UInt32)
NO_VARS_SET(fmi3SetInt64, fmi3Int64)
NO_VARS_SET(fmi3SetUInt64, fmi3UInt64)
NO_VARS_SET(fmi3SetBoolean, fmi3Boolean)
NO_VARS_SET(fmi3SetString, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[], fmi3Binary values[], size_t nValues)
{ (void)vr; (void)valueSizes; (void)values; (void)nValues; if (!instance) return fmi3Error; return nvr == 0 ? fmi3OK : unsupported(instance, "fmi3GetBinary"); }
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{ (void)vr; (void)valueSizes; (void)values; (void)nValues; if (!instance) return fmi3Error; return nvr == 0 ? fmi3OK : unsupported(instance, "fmi3SetBinary"); }
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
{ (void)vr; (void)values; if (!instance) return fmi3Error; return nvr == 0 ? fmi3OK : unsupported(instance, "fmi3GetClock"); }
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[])
{ (void)vr; (void)values; if (!instance) return fmi3Error; return nvr == 0 ? fmi3OK : unsupported(instance, "fmi3SetClock"); }

/* ---- FMU state (canGetAndSetFMUState, canSerializeFMUState): the glue's step bookkeeping and
 * every byte of the model; serialised with a magic number, the size and the token's hash */
#define STATE_MAGIC 0x4e465853u   /* "NFXS" */

typedef struct {
    unsigned magic;
    unsigned long long size, token;
    int state;
    double t_start, t_base, h;
    long long n;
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

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    Instance *inst = (Instance *)instance;
    StateHead *head;
    if (!inst || !FMUState) return fmi3Error;
    if (inst->state == ST_ERROR) {
        logf_(inst, fmi3Error, "%s", "fmi3GetFMUState: the instance is in the error state");
        return fmi3Error;
    }
    head = (StateHead *)(*FMUState ? *FMUState : malloc(state_bytes()));
    if (!head) return fail(inst, "fmi3GetFMUState: out of memory");
    head->magic = STATE_MAGIC;
    head->size = state_bytes();
    head->token = token_hash();
    head->state = (int)inst->state;
    head->t_start = inst->t_start;
    head->t_base = inst->t_base;
    head->h = inst->h;
    head->n = inst->n;
    model_state_get(inst->model, head + 1);
    *FMUState = head;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    Instance *inst = (Instance *)instance;
    const StateHead *head = (const StateHead *)FMUState;
    if (!inst) return fmi3Error;
    if (inst->state == ST_ERROR) {
        logf_(inst, fmi3Error, "%s", "fmi3SetFMUState: the instance is in the error state");
        return fmi3Error;
    }
    if (!state_ok(head)) return fail(inst, "fmi3SetFMUState: not a state of this FMU");
    inst->state = (State)head->state;
    inst->t_start = head->t_start;
    inst->t_base = head->t_base;
    inst->h = head->h;
    inst->n = head->n;
    model_state_set(inst->model, head + 1);
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    if (!instance || !FMUState) return fmi3Error;
    free(*FMUState);
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    if (!instance || !size) return fmi3Error;
    if (!state_ok((const StateHead *)FMUState)) return fail((Instance *)instance, "fmi3SerializedFMUStateSize: not a state of this FMU");
    *size = state_bytes();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    if (!instance || !serializedState) return fmi3Error;
    if (!state_ok((const StateHead *)FMUState)) return fail((Instance *)instance, "fmi3SerializeFMUState: not a state of this FMU");
    if (size < state_bytes()) return fail((Instance *)instance, "fmi3SerializeFMUState: the buffer is too small");
    memcpy(serializedState, FMUState, state_bytes());
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size, fmi3FMUState *FMUState)
{
    StateHead head;
    void *copy;
    if (!instance || !serializedState || !FMUState) return fmi3Error;
    if (size != state_bytes()) return fail((Instance *)instance, "fmi3DeserializeFMUState: the size is not that of a state of this FMU");
    memcpy(&head, serializedState, sizeof head);
    if (!state_ok(&head)) return fail((Instance *)instance, "fmi3DeserializeFMUState: not a state of this FMU");
    copy = *FMUState ? *FMUState : malloc(size);
    if (!copy) return fail((Instance *)instance, "fmi3DeserializeFMUState: out of memory");
    memcpy(copy, serializedState, size);
    *FMUState = copy;
    return fmi3OK;
}

/* ---- everything else: not supported (the modelDescription says so) */
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference, size_t *nDependencies)
{ (void)valueReference; (void)nDependencies; return unsupported(instance, "fmi3GetNumberOfVariableDependencies"); }
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{ (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
  return unsupported(instance, "fmi3GetVariableDependencies"); }
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{ (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
  return unsupported(instance, "fmi3GetDirectionalDerivative"); }
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{ (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
  return unsupported(instance, "fmi3GetAdjointDerivative"); }
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { return unsupported(instance, "fmi3ExitConfigurationMode"); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{ (void)vr; (void)nvr; (void)intervals; (void)qualifiers; return unsupported(instance, "fmi3GetIntervalDecimal"); }
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
{ (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers; return unsupported(instance, "fmi3GetIntervalFraction"); }
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[])
{ (void)vr; (void)nvr; (void)shifts; return unsupported(instance, "fmi3GetShiftDecimal"); }
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{ (void)vr; (void)nvr; (void)counters; (void)resolutions; return unsupported(instance, "fmi3GetShiftFraction"); }
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 intervals[])
{ (void)vr; (void)nvr; (void)intervals; return unsupported(instance, "fmi3SetIntervalDecimal"); }
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{ (void)vr; (void)nvr; (void)counters; (void)resolutions; return unsupported(instance, "fmi3SetIntervalFraction"); }
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[])
{ (void)vr; (void)nvr; (void)shifts; return unsupported(instance, "fmi3SetShiftDecimal"); }
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{ (void)vr; (void)nvr; (void)counters; (void)resolutions; return unsupported(instance, "fmi3SetShiftFraction"); }
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { return unsupported(instance, "fmi3EvaluateDiscreteStates"); }
#ifdef MODEL_EXCHANGE
static Instance *me_instance(fmi3Instance instance, const char *fn)
{
    Instance *inst = (Instance *)instance;
    char buf[160];
    if (!inst) return NULL;
    if (!inst->me) {
        snprintf(buf, sizeof buf, "%s: the instance was instantiated for co-simulation", fn);
        fail(inst, buf);
        return NULL;
    }
    if (inst->state == ST_ERROR) return NULL;
    return inst;
}

static fmi3Status me_fail(Instance *inst, const char *fn, const char *what)
{
    char buf[200];
    snprintf(buf, sizeof buf, "%s: %s", fn, what);
    return fail(inst, buf);
}

/* event mode and continuous-time mode are both ST_STEP: the model has no events */
fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    Instance *inst = me_instance(instance, "fmi3EnterEventMode");
    if (!inst) return fmi3Error;
    if (inst->state != ST_STEP) return me_fail(inst, "fmi3EnterEventMode", "not after initialization");
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged, fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    Instance *inst = me_instance(instance, "fmi3UpdateDiscreteStates");
    if (!inst) return fmi3Error;
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined && nextEventTime) {
        double te = 0.0;
        *nextEventTimeDefined = model_next_event(inst->model, &te) ? fmi3True : fmi3False;
        *nextEventTime = te;
    }
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    Instance *inst = me_instance(instance, "fmi3EnterContinuousTimeMode");
    if (!inst) return fmi3Error;
    if (inst->state != ST_STEP) return me_fail(inst, "fmi3EnterContinuousTimeMode", "not in event mode");
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    Instance *inst = me_instance(instance, "fmi3CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!inst) return fmi3Error;
    if (enterEventMode) *enterEventMode = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (model_completed_step(inst->model)) {
        inst->state = ST_ERROR;
        return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    Instance *inst = me_instance(instance, "fmi3SetTime");
    if (!inst) return fmi3Error;
    if (!isfinite(time)) return me_fail(inst, "fmi3SetTime", "the time is not finite");
    *model_real(inst->model, KIND_TIME, 0) = time;
    model_inputs_changed(inst->model);
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    Instance *inst = me_instance(instance, "fmi3SetContinuousStates");
    double *xs;
    size_t i;
    if (!inst || (!continuousStates && nContinuousStates)) return fmi3Error;
    if (nContinuousStates != N_STATES) return me_fail(inst, "fmi3SetContinuousStates", "the model has 4 continuous states");
    if (inst->state != ST_STEP) return me_fail(inst, "fmi3SetContinuousStates", "not after initialization");
    xs = model_states(inst->model);
    for (i = 0; i < nContinuousStates; i++)
        xs[i] = continuousStates[i];
    model_inputs_changed(inst->model);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    Instance *inst = me_instance(instance, "fmi3GetContinuousStates");
    size_t i;
    if (!inst || (!continuousStates && nContinuousStates)) return fmi3Error;
    if (nContinuousStates != N_STATES) return me_fail(inst, "fmi3GetContinuousStates", "the model has 4 continuous states");
    if (inst->state == ST_INIT && refresh(inst) != fmi3OK) {
        inst->state = ST_ERROR;
        return fmi3Error;
    }
    for (i = 0; i < nContinuousStates; i++)
        continuousStates[i] = model_states(inst->model)[i];
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates)
{
    Instance *inst = me_instance(instance, "fmi3GetContinuousStateDerivatives");
    double d[N_STATES];
    size_t i;
    if (!inst || (!derivatives && nContinuousStates)) return fmi3Error;
    if (nContinuousStates != N_STATES) return me_fail(inst, "fmi3GetContinuousStateDerivatives", "the model has 4 continuous states");
    if (inst->state == ST_INIT && refresh(inst) != fmi3OK) {
        inst->state = ST_ERROR;
        return fmi3Error;
    }
    if (model_derivatives(inst->model, d)) {
        inst->state = ST_ERROR;
        return fmi3Error;
    }
    for (i = 0; i < nContinuousStates; i++)
        derivatives[i] = d[i];
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    Instance *inst = me_instance(instance, "fmi3GetEventIndicators");
    (void)eventIndicators;
    if (!inst) return fmi3Error;
    return nEventIndicators == 0 ? fmi3OK : me_fail(inst, "fmi3GetEventIndicators", "the model has no event indicators");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{
    Instance *inst = me_instance(instance, "fmi3GetNominalsOfContinuousStates");
    size_t i;
    if (!inst || (!nominals && nContinuousStates)) return fmi3Error;
    if (nContinuousStates != N_STATES) return me_fail(inst, "fmi3GetNominalsOfContinuousStates", "the model has 4 continuous states");
    for (i = 0; i < nContinuousStates; i++)
        nominals[i] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    if (!instance || !nEventIndicators) return fmi3Error;
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    if (!instance || !nContinuousStates) return fmi3Error;
    *nContinuousStates = N_STATES;
    return fmi3OK;
}
#else
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged, fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{ (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged;
  (void)nextEventTimeDefined; (void)nextEventTime; return unsupported(instance, "fmi3UpdateDiscreteStates"); }
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterContinuousTimeMode"); }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{ (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation; return unsupported(instance, "fmi3CompletedIntegratorStep"); }
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { (void)time; return unsupported(instance, "fmi3SetTime"); }
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates)
{ (void)continuousStates; (void)nContinuousStates; return unsupported(instance, "fmi3SetContinuousStates"); }
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates)
{ (void)derivatives; (void)nContinuousStates; return unsupported(instance, "fmi3GetContinuousStateDerivatives"); }
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{ (void)eventIndicators; (void)nEventIndicators; return unsupported(instance, "fmi3GetEventIndicators"); }
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{ (void)continuousStates; (void)nContinuousStates; return unsupported(instance, "fmi3GetContinuousStates"); }
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{ (void)nominals; (void)nContinuousStates; return unsupported(instance, "fmi3GetNominalsOfContinuousStates"); }
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{ (void)nEventIndicators; return unsupported(instance, "fmi3GetNumberOfEventIndicators"); }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{ (void)nContinuousStates; return unsupported(instance, "fmi3GetNumberOfContinuousStates"); }
#endif
fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{ (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues; return unsupported(instance, "fmi3GetOutputDerivatives"); }
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime)
{ (void)clockReference; (void)activationTime; return unsupported(instance, "fmi3ActivateModelPartition"); }
