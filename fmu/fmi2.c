/* FMI 2.0 co-simulation glue, written once for every nfexp model (model.h).
 *
 * Each instance owns its Model (no global state).  Outputs are evaluated from the current
 * inputs, state and time when they are read (or when a step needs them); doStep advances the
 * state over [t, t + h] with the inputs held.  Communication times are computed from a step
 * index (t_base + n h) while the master keeps a constant step, so they carry no summed round-off.
 * A non-finite input, a diverging state or a call in the wrong state returns fmi2Error with a
 * logged message.  The FMU state can be read, restored and serialised (a master may roll back).
 *
 * A model whose config.h defines MODEL_EXCHANGE (the plant) is also a model-exchange FMU: the
 * importer's solver sets the time and the continuous states and reads their derivatives (event
 * mode and continuous-time mode; the model has no events, no event indicators).
 *
 * Log categories (the description's LogCategories): logAll (information: what the instance did),
 * logStatusError (every error status, with its reason).  At instantiation logAll follows loggingOn
 * and logStatusError is on; fmi2SetDebugLogging with no categories sets both, with categories the
 * ones named (an unknown name is an error).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "nfexp_layout.h"
#include "config.h"
#include "model.h"

typedef enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR } State;

typedef struct {
    Model *model;
    fmi2CallbackFunctions cb;
    char name[128];
    int logging;       /* logAll: information messages */
    int log_errors;    /* logStatusError */
    int me;            /* instantiated for model exchange */
    State state;
    double t_start, t_base, h;
    long long n;
} Instance;

static void logf_(Instance *inst, fmi2Status status, const char *fmt, ...)
{
    char buf[512];
    va_list ap;
    if (!inst || !inst->cb.logger)
        return;
    if (status == fmi2OK ? !inst->logging : !inst->log_errors)
        return;
    char esc[1024];
    size_t i, j = 0;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    /* the logger's message is a format string: pass the text with every % doubled */
    for (i = 0; buf[i] && j + 2 < sizeof esc; i++) {
        if (buf[i] == '%') esc[j++] = '%';
        esc[j++] = buf[i];
    }
    esc[j] = 0;
    inst->cb.logger(inst->cb.componentEnvironment, inst->name, status, status == fmi2OK ? "logAll" : "logStatusError",
                    esc);
}

static void model_log(void *env, int error, const char *message)
{
    logf_((Instance *)env, error ? fmi2Error : fmi2OK, "%s", message);
}

static fmi2Status fail(Instance *inst, const char *fmt, const char *what)
{
    logf_(inst, fmi2Error, fmt, what);
    inst->state = ST_ERROR;
    return fmi2Error;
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

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[])
{
    Instance *inst = (Instance *)c;
    size_t i;
    if (!inst) return fmi2Error;
    if (nCategories == 0) {
        inst->logging = inst->log_errors = loggingOn ? 1 : 0;
        return fmi2OK;
    }
    if (!categories) return fail(inst, "%s: categories is NULL", "fmi2SetDebugLogging");
    for (i = 0; i < nCategories; i++) {
        const char *cat = categories[i] ? categories[i] : "(null)";
        if (strcmp(cat, "logAll") == 0)
            inst->logging = loggingOn ? 1 : 0;
        else if (strcmp(cat, "logStatusError") == 0)
            inst->log_errors = loggingOn ? 1 : 0;
        else {
            inst->log_errors = 1;
            logf_(inst, fmi2Error, "fmi2SetDebugLogging: unknown log category \"%s\" (this FMU has logAll, "
                  "logStatusError)", cat);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Instance *inst;
    (void)fmuResourceLocation; (void)visible;
    if (!functions || !functions->logger)
        return NULL;
    inst = (Instance *)calloc(1, sizeof(Instance));
    if (!inst)
        return NULL;
    inst->cb = *functions;
    snprintf(inst->name, sizeof inst->name, "%s", instanceName ? instanceName : "?");
    inst->logging = loggingOn ? 1 : 0;
    inst->log_errors = 1;
#ifdef MODEL_EXCHANGE
    inst->me = fmuType == fmi2ModelExchange;
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
#else
    if (fmuType != fmi2CoSimulation) {
#endif
        logf_(inst, fmi2Error, "%s: fmuType %d is not an interface of this FMU", MODEL_IDENTIFIER, (int)fmuType);
        free(inst);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        logf_(inst, fmi2Error, "wrong GUID %s (this binary is %s)", fmuGUID ? fmuGUID : "(null)", INSTANTIATION_TOKEN);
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
    logf_(inst, fmi2OK, "instantiated %s for %s", MODEL_IDENTIFIER, inst->me ? "model exchange" : "co-simulation");
    return inst;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    if (!inst) return;
    model_free(inst->model);
    free(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *inst = (Instance *)c;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!inst) return fmi2Error;
    if (inst->state != ST_INSTANTIATED)
        return fail(inst, "%s: setupExperiment only after instantiate or reset", "fmi2SetupExperiment");
    inst->t_start = startTime;
    *model_real(inst->model, KIND_TIME, 0) = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    if (inst->state != ST_INSTANTIATED)
        return fail(inst, "%s: not after instantiate", "fmi2EnterInitializationMode");
    inst->state = ST_INIT;
    logf_(inst, fmi2OK, "initialization mode (start time %g s)", inst->t_start);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    if (inst->state != ST_INIT)
        return fail(inst, "%s: not in initialization mode", "fmi2ExitInitializationMode");
    if (model_initialize(inst->model, inst->t_start)) {
        inst->state = ST_ERROR;
        return fmi2Error;
    }
    inst->t_base = inst->t_start;
    inst->n = 0;
    inst->h = 0.0;
    inst->state = ST_STEP;
    logf_(inst, fmi2OK, "initialised at t = %g s", inst->t_start);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    logf_(inst, fmi2OK, "terminated at t = %g s", *model_real(inst->model, KIND_TIME, 0));
    inst->state = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    Model *fresh;
    if (!inst) return fmi2Error;
    fresh = model_new(model_log, inst);
    if (!fresh) return fmi2Error;
    model_free(inst->model);
    inst->model = fresh;
    apply_start_values(inst);
    inst->t_start = 0.0;
    inst->state = ST_INSTANTIATED;
    return fmi2OK;
}

/* evaluate the outputs when a master reads any of them in initialization or step mode */
static fmi2Status refresh(Instance *inst)
{
    if (inst->state == ST_INIT) {
        /* outputs during initialization: from the start values, the state as it will start */
        if (model_initialize(inst->model, inst->t_start))
            return fmi2Error;
        return fmi2OK;
    }
    if (inst->state == ST_STEP && model_update(inst->model))
        return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *inst = (Instance *)c;
    size_t i;
    int refreshed = 0;
    if (!inst) return fmi2Error;
    if (inst->state == ST_ERROR) return fmi2Error;
    if (inst->state == ST_INSTANTIATED)
        return fail(inst, "%s: no values before fmi2EnterInitializationMode (FMI 2.0.4, 4.2.4)", "fmi2GetReal");
    for (i = 0; i < nvr; i++) {
        const VarInfo *v;
        double *p;
        if (vr[i] >= NV || VARS[vr[i]].type != T_REAL) {
            logf_(inst, fmi2Error, "fmi2GetReal: value reference %u is not a Real variable", vr[i]);
            inst->state = ST_ERROR;
            return fmi2Error;
        }
        v = &VARS[vr[i]];
        if (!refreshed && (v->causality == C_OUTPUT || v->causality == C_CALCULATED || v->causality == C_LOCAL)) {
            if (refresh(inst) != fmi2OK) {
                inst->state = ST_ERROR;
                return fmi2Error;
            }
            refreshed = 1;
        }
#ifdef MODEL_EXCHANGE
        if (v->kind == KIND_DER) {
            double dx[N_STATES];
            if (inst->state == ST_INIT && refresh(inst) != fmi2OK) {
                inst->state = ST_ERROR;
                return fmi2Error;
            }
            if (model_derivatives(inst->model, dx)) {
                inst->state = ST_ERROR;
                return fmi2Error;
            }
            value[i] = dx[v->index];
            continue;
        }
#endif
        p = model_real(inst->model, v->kind, v->index);
        value[i] = p ? *p : NAN;
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    Instance *inst = (Instance *)c;
    size_t i;
    if (!inst) return fmi2Error;
    if (inst->state == ST_ERROR) return fmi2Error;
    if (inst->state == ST_INSTANTIATED)
        return fail(inst, "%s: no values before fmi2EnterInitializationMode (FMI 2.0.4, 4.2.4)", "fmi2GetInteger");
    for (i = 0; i < nvr; i++) {
        int *p;
        if (vr[i] >= NV || (VARS[vr[i]].type != T_INTEGER && VARS[vr[i]].type != T_CODE)) {
            logf_(inst, fmi2Error, "fmi2GetInteger: value reference %u is not an Integer variable", vr[i]);
            inst->state = ST_ERROR;
            return fmi2Error;
        }
        if (VARS[vr[i]].type == T_CODE) {
            double *d = model_real(inst->model, VARS[vr[i]].kind, VARS[vr[i]].index);
            value[i] = d ? (fmi2Integer)*d : 0;
            continue;
        }
        p = model_int(inst->model, VARS[vr[i]].kind, VARS[vr[i]].index);
        value[i] = p ? *p : 0;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    (void)vr; (void)value;
    if (!c) return fmi2Error;
    return nvr == 0 ? fmi2OK : fail((Instance *)c, "%s: the model has no Boolean variables", "fmi2GetBoolean");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)vr; (void)value;
    if (!c) return fmi2Error;
    return nvr == 0 ? fmi2OK : fail((Instance *)c, "%s: the model has no String variables", "fmi2GetString");
}

/* may this variable be set now? */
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

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *inst = (Instance *)c;
    size_t i;
    int params = 0, inputs = 0;
    if (!inst) return fmi2Error;
    if (inst->state == ST_ERROR) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const VarInfo *v;
        double *p;
        if (vr[i] >= NV || VARS[vr[i]].type != T_REAL) {
            logf_(inst, fmi2Error, "fmi2SetReal: value reference %u is not a Real variable", vr[i]);
            inst->state = ST_ERROR;
            return fmi2Error;
        }
        v = &VARS[vr[i]];
        if (!settable(inst, v))
            return fail(inst, "fmi2SetReal: %s cannot be set now", v->name);
        if (!isfinite(value[i])) {
            logf_(inst, fmi2Error, "fmi2SetReal: %s = %g is not finite", v->name, value[i]);
            inst->state = ST_ERROR;
            return fmi2Error;
        }
        p = model_real(inst->model, v->kind, v->index);
        if (!p)
            return fail(inst, "fmi2SetReal: %s has no slot", v->name);
        *p = value[i];
        if (v->causality == C_INPUT) inputs = 1; else params = 1;
    }
    if (params) model_parameters_changed(inst->model);
    if (inputs) model_inputs_changed(inst->model);
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    Instance *inst = (Instance *)c;
    size_t i;
    if (!inst) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const VarInfo *v;
        int *p;
        if (vr[i] >= NV || (VARS[vr[i]].type != T_INTEGER && VARS[vr[i]].type != T_CODE)) {
            logf_(inst, fmi2Error, "fmi2SetInteger: value reference %u is not an Integer variable", vr[i]);
            inst->state = ST_ERROR;
            return fmi2Error;
        }
        v = &VARS[vr[i]];
        if (!settable(inst, v))
            return fail(inst, "fmi2SetInteger: %s cannot be set now", v->name);
        if (v->type == T_CODE) {
            double *d = model_real(inst->model, v->kind, v->index);
            if (!d)
                return fail(inst, "fmi2SetInteger: %s has no slot", v->name);
            *d = (double)value[i];
            continue;
        }
        p = model_int(inst->model, v->kind, v->index);
        if (!p)
            return fail(inst, "fmi2SetInteger: %s has no slot", v->name);
        *p = value[i];
    }
    model_parameters_changed(inst->model);
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    (void)vr; (void)value;
    if (!c) return fmi2Error;
    return nvr == 0 ? fmi2OK : fail((Instance *)c, "%s: the model has no Boolean variables", "fmi2SetBoolean");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)vr; (void)value;
    if (!c) return fmi2Error;
    return nvr == 0 ? fmi2OK : fail((Instance *)c, "%s: the model has no String variables", "fmi2SetString");
}

/* FMU state (canGetAndSetFMUstate, canSerializeFMUstate): the glue's step bookkeeping and every
 * byte of the model.  Serialised: a magic number, the size, the instantiation token's hash, then
 * those bytes, so that a state of another build or model is refused. */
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

static int can_use_state(Instance *inst, const char *fn)
{
    if (inst->state == ST_ERROR) {
        logf_(inst, fmi2Error, "%s: the instance is in the error state", fn);
        return 0;
    }
    return 1;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s)
{
    Instance *inst = (Instance *)c;
    StateHead *head;
    if (!inst || !s) return fmi2Error;
    if (!can_use_state(inst, "fmi2GetFMUstate")) return fmi2Error;
    head = (StateHead *)(*s ? *s : malloc(state_bytes()));
    if (!head) return fail(inst, "%s: out of memory", "fmi2GetFMUstate");
    head->magic = STATE_MAGIC;
    head->size = state_bytes();
    head->token = token_hash();
    head->state = (int)inst->state;
    head->t_start = inst->t_start;
    head->t_base = inst->t_base;
    head->h = inst->h;
    head->n = inst->n;
    model_state_get(inst->model, head + 1);
    *s = head;
    return fmi2OK;
}

static int state_ok(const StateHead *head)
{
    return head && head->magic == STATE_MAGIC && head->size == state_bytes() && head->token == token_hash();
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s)
{
    Instance *inst = (Instance *)c;
    const StateHead *head = (const StateHead *)s;
    if (!inst) return fmi2Error;
    if (!can_use_state(inst, "fmi2SetFMUstate")) return fmi2Error;
    if (!state_ok(head)) return fail(inst, "%s: not a state of this FMU", "fmi2SetFMUstate");
    inst->state = (State)head->state;
    inst->t_start = head->t_start;
    inst->t_base = head->t_base;
    inst->h = head->h;
    inst->n = head->n;
    model_state_set(inst->model, head + 1);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s)
{
    if (!c || !s) return fmi2Error;
    free(*s);
    *s = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n)
{
    if (!c || !n) return fmi2Error;
    if (!state_ok((const StateHead *)s)) return fail((Instance *)c, "%s: not a state of this FMU", "fmi2SerializedFMUstateSize");
    *n = state_bytes();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{
    if (!c || !b) return fmi2Error;
    if (!state_ok((const StateHead *)s)) return fail((Instance *)c, "%s: not a state of this FMU", "fmi2SerializeFMUstate");
    if (n < state_bytes()) return fail((Instance *)c, "%s: the buffer is too small", "fmi2SerializeFMUstate");
    memcpy(b, s, state_bytes());
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s)
{
    StateHead head;
    void *copy;
    if (!c || !b || !s) return fmi2Error;
    if (n != state_bytes()) return fail((Instance *)c, "%s: the size is not that of a state of this FMU", "fmi2DeSerializeFMUstate");
    memcpy(&head, b, sizeof head);
    if (!state_ok(&head)) return fail((Instance *)c, "%s: not a state of this FMU", "fmi2DeSerializeFMUstate");
    copy = *s ? *s : malloc(n);
    if (!copy) return fail((Instance *)c, "%s: out of memory", "fmi2DeSerializeFMUstate");
    memcpy(copy, b, n);
    *s = copy;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[])
{ (void)u; (void)nu; (void)k; (void)nk; (void)dk; (void)du; return c ? fail((Instance *)c, "%s not supported", "fmi2GetDirectionalDerivative") : fmi2Error; }

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], const fmi2Real value[])
{ (void)vr; (void)nvr; (void)order; (void)value; return c ? fail((Instance *)c, "%s not supported (inputs are held)", "fmi2SetRealInputDerivatives") : fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], fmi2Real value[])
{ (void)vr; (void)nvr; (void)order; (void)value; return c ? fail((Instance *)c, "%s not supported", "fmi2GetRealOutputDerivatives") : fmi2Error; }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *inst = (Instance *)c;
    double t_next;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!inst) return fmi2Error;
    if (inst->me)
        return fail(inst, "%s: the instance was instantiated for model exchange", "fmi2DoStep");
    if (inst->state != ST_STEP)
        return fail(inst, "%s: not in step mode", "fmi2DoStep");
    if (!(h > 0.0) || !isfinite(t) || !isfinite(h)) {
        logf_(inst, fmi2Error, "fmi2DoStep: bad step t = %g, h = %g", t, h);
        inst->state = ST_ERROR;
        return fmi2Error;
    }
    /* a step starts where the last one ended (FMI 2.0.4, 4.2.2: currentCommunicationPoint is the
       previous one + its communicationStepSize); a master that sums its steps (or converts integer
       time) passes it and h with round-off: keep the index and the step and use the exact
       t_base + n h; another step size starts a new base at the current time */
    {
        double now = inst->t_base + (double)inst->n * inst->h;
        if (fabs(t - now) > 1e-9 * fmax(1.0, fabs(now)) + 1e-6 * h) {
            logf_(inst, fmi2Error, "fmi2DoStep: currentCommunicationPoint = %.17g s, but the instance is at "
                  "t = %.17g s (a step starts where the last one ended)", t, now);
            inst->state = ST_ERROR;
            return fmi2Error;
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
        return fmi2Error;
    }
    inst->n += 1;
    *model_real(inst->model, KIND_TIME, 0) = t_next;
    model_inputs_changed(inst->model);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return c ? fail((Instance *)c, "%s: steps are never asynchronous", "fmi2CancelStep") : fmi2Error; }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) { (void)s; (void)value; return c ? fmi2Discard : fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = *model_real(inst->model, KIND_TIME, 0);
        return fmi2OK;
    }
    return fmi2Discard;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) { (void)s; (void)value; return c ? fmi2Discard : fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    if (!c) return fmi2Error;
    if (s == fmi2Terminated) { *value = fmi2False; return fmi2OK; }
    return fmi2Discard;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) { (void)s; (void)value; return c ? fmi2Discard : fmi2Error; }

/* ------------------------------------------------------------------ model exchange */
#ifdef MODEL_EXCHANGE
static Instance *me_instance(fmi2Component c, const char *fn)
{
    Instance *inst = (Instance *)c;
    if (!inst) return NULL;
    if (!inst->me) {
        fail(inst, "%s: the instance was instantiated for co-simulation", fn);
        return NULL;
    }
    if (inst->state == ST_ERROR) return NULL;
    return inst;
}

/* event mode and continuous-time mode are both ST_STEP: the model has no events, so nothing differs */
fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    Instance *inst = me_instance(c, "fmi2EnterEventMode");
    if (!inst) return fmi2Error;
    if (inst->state != ST_STEP) return fail(inst, "%s: not after initialization", "fmi2EnterEventMode");
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info)
{
    Instance *inst = me_instance(c, "fmi2NewDiscreteStates");
    if (!inst || !info) return fmi2Error;
    if (inst->state != ST_STEP) return fail(inst, "%s: not in event mode", "fmi2NewDiscreteStates");
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = model_next_event(inst->model, &info->nextEventTime) ? fmi2True : fmi2False;
    if (!info->nextEventTimeDefined)
        info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    Instance *inst = me_instance(c, "fmi2EnterContinuousTimeMode");
    if (!inst) return fmi2Error;
    if (inst->state != ST_STEP) return fail(inst, "%s: not in event mode", "fmi2EnterContinuousTimeMode");
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    Instance *inst = me_instance(c, "fmi2CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!inst) return fmi2Error;
    if (enterEventMode) *enterEventMode = fmi2False;
    if (terminateSimulation) *terminateSimulation = fmi2False;
    if (model_completed_step(inst->model)) {
        inst->state = ST_ERROR;
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    Instance *inst = me_instance(c, "fmi2SetTime");
    if (!inst) return fmi2Error;
    if (!isfinite(time)) return fail(inst, "%s: the time is not finite", "fmi2SetTime");
    *model_real(inst->model, KIND_TIME, 0) = time;
    model_inputs_changed(inst->model);
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    Instance *inst = me_instance(c, "fmi2SetContinuousStates");
    double *xs;
    size_t i;
    if (!inst || (!x && nx)) return fmi2Error;
    if (nx != N_STATES) return fail(inst, "%s: the model has 4 continuous states", "fmi2SetContinuousStates");
    if (inst->state != ST_STEP) return fail(inst, "%s: not after initialization", "fmi2SetContinuousStates");
    xs = model_states(inst->model);
    for (i = 0; i < nx; i++)
        xs[i] = x[i];
    model_inputs_changed(inst->model);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    Instance *inst = me_instance(c, "fmi2GetContinuousStates");
    size_t i;
    if (!inst || (!x && nx)) return fmi2Error;
    if (nx != N_STATES) return fail(inst, "%s: the model has 4 continuous states", "fmi2GetContinuousStates");
    if (inst->state == ST_INIT && refresh(inst) != fmi2OK) {
        inst->state = ST_ERROR;
        return fmi2Error;
    }
    for (i = 0; i < nx; i++)
        x[i] = model_states(inst->model)[i];
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx)
{
    Instance *inst = me_instance(c, "fmi2GetDerivatives");
    double d[N_STATES];
    size_t i;
    if (!inst || (!dx && nx)) return fmi2Error;
    if (nx != N_STATES) return fail(inst, "%s: the model has 4 continuous states", "fmi2GetDerivatives");
    if (inst->state == ST_INIT && refresh(inst) != fmi2OK) {
        inst->state = ST_ERROR;
        return fmi2Error;
    }
    if (model_derivatives(inst->model, d)) {
        inst->state = ST_ERROR;
        return fmi2Error;
    }
    for (i = 0; i < nx; i++)
        dx[i] = d[i];
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz)
{
    Instance *inst = me_instance(c, "fmi2GetEventIndicators");
    (void)z;
    if (!inst) return fmi2Error;
    return nz == 0 ? fmi2OK : fail(inst, "%s: the model has no event indicators", "fmi2GetEventIndicators");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real nominal[], size_t nx)
{
    Instance *inst = me_instance(c, "fmi2GetNominalsOfContinuousStates");
    size_t i;
    if (!inst || (!nominal && nx)) return fmi2Error;
    if (nx != N_STATES) return fail(inst, "%s: the model has 4 continuous states", "fmi2GetNominalsOfContinuousStates");
    for (i = 0; i < nx; i++)
        nominal[i] = 1.0;
    return fmi2OK;
}
#endif
