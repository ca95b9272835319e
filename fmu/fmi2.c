/* FMI 2.0 co-simulation (and, for a model that defines MODEL_EXCHANGE, model-exchange) functions:
 * the adapter of the version-independent glue (instance.h, which says what an instance does) to
 * FMI 2's argument types, statuses and logger, with the calls only FMI 2 has (setupExperiment,
 * the status inquiries, newDiscreteStates).
 */
#include "fmi2Functions.h"
#include "nfexp_layout.h"
#include "config.h"
#include "model.h"

/* what an instance keeps of its importer */
typedef fmi2CallbackFunctions Callbacks;

#include "instance.h"

typedef char status_values_agree[(fmi2OK == (int)S_OK && fmi2Discard == (int)S_DISCARD && fmi2Error == (int)S_ERROR)
                                 ? 1 : -1];

/* the FMI 2 logger's message is a format string: pass the text with every % doubled */
static void emit(const Callbacks *cb, const char *instance_name, Status status, const char *category,
                 const char *message)
{
    char esc[1024];
    size_t i, j = 0;
    if (!cb->logger)
        return;
    for (i = 0; message[i] && j + 2 < sizeof esc; i++) {
        if (message[i] == '%') esc[j++] = '%';
        esc[j++] = message[i];
    }
    esc[j] = 0;
    cb->logger(cb->componentEnvironment, instance_name, (fmi2Status)status, category, esc);
}

#define I(c) ((Instance *)(c))
#define R(status) ((fmi2Status)(status))

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[])
{
    return R(set_debug_logging(I(c), "fmi2SetDebugLogging", loggingOn, nCategories, categories));
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    char refusal[160];
    int ok;
    (void)fmuResourceLocation; (void)visible;
    if (!functions || !functions->logger)
        return NULL;
#ifdef MODEL_EXCHANGE
    ok = fmuType == fmi2CoSimulation || fmuType == fmi2ModelExchange;
#else
    ok = fmuType == fmi2CoSimulation;
#endif
    snprintf(refusal, sizeof refusal, "%s: fmuType %d is not an interface of this FMU", MODEL_IDENTIFIER, (int)fmuType);
    return instantiate(instanceName, functions, loggingOn, fmuType == fmi2ModelExchange, ok ? NULL : refusal, fmuGUID,
                       "GUID");
}

void fmi2FreeInstance(fmi2Component c) { free_instance(I(c)); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    return R(setup_experiment(I(c), "fmi2SetupExperiment", "setupExperiment only after instantiate or reset", startTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return R(enter_initialization(I(c), "fmi2EnterInitializationMode")); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return R(exit_initialization(I(c), "fmi2ExitInitializationMode")); }
fmi2Status fmi2Terminate(fmi2Component c) { return R(terminate(I(c))); }
fmi2Status fmi2Reset(fmi2Component c) { return R(reset(I(c))); }

/* ------------------------------------------------------------------ variables */

#define FIRST "fmi2EnterInitializationMode", "FMI 2.0.4, 4.2.4"

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Status s = can_get(I(c), "fmi2GetReal", FIRST, nvr, nvr);
    return R(s ? s : get_reals(I(c), "fmi2GetReal", "a Real", vr, nvr, value));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    Status s = can_get(I(c), "fmi2GetInteger", FIRST, nvr, nvr);
    return R(s ? s : get_ints(I(c), "fmi2GetInteger", "an Integer", vr, nvr, value));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return R(set_reals(I(c), "fmi2SetReal", "a Real", vr, nvr, value, nvr));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    return R(set_ints(I(c), "fmi2SetInteger", "an Integer", vr, nvr, value, nvr));
}

/* the types this FMU has no variable of: only the empty call succeeds */
static fmi2Status none_of(fmi2Component c, const char *fn, size_t nvr, const char *type)
{
    if (!c) return fmi2Error;
    return nvr == 0 ? fmi2OK : R(fail(I(c), "%s: the model has no %s variables", fn, type));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{ (void)vr; (void)value; return none_of(c, "fmi2GetBoolean", nvr, "Boolean"); }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{ (void)vr; (void)value; return none_of(c, "fmi2GetString", nvr, "String"); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{ (void)vr; (void)value; return none_of(c, "fmi2SetBoolean", nvr, "Boolean"); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{ (void)vr; (void)value; return none_of(c, "fmi2SetString", nvr, "String"); }

/* ------------------------------------------------------------------ FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return R(get_state(I(c), "fmi2GetFMUstate", s)); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return R(set_state(I(c), "fmi2SetFMUstate", s)); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return R(free_state(I(c), s)); }

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n)
{
    return R(serialized_state_size(I(c), "fmi2SerializedFMUstateSize", s, n));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{
    return R(serialize_state(I(c), "fmi2SerializeFMUstate", s, (unsigned char *)b, n));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s)
{
    return R(deserialize_state(I(c), "fmi2DeSerializeFMUstate", (const unsigned char *)b, n, s));
}

/* ------------------------------------------------------------------ not supported */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[])
{ (void)u; (void)nu; (void)k; (void)nk; (void)dk; (void)du; return c ? R(fail(I(c), "%s not supported", "fmi2GetDirectionalDerivative")) : fmi2Error; }

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], const fmi2Real value[])
{ (void)vr; (void)nvr; (void)order; (void)value; return c ? R(fail(I(c), "%s not supported (inputs are held)", "fmi2SetRealInputDerivatives")) : fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], fmi2Real value[])
{ (void)vr; (void)nvr; (void)order; (void)value; return c ? R(fail(I(c), "%s not supported", "fmi2GetRealOutputDerivatives")) : fmi2Error; }

/* ------------------------------------------------------------------ co-simulation */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    return R(do_step(I(c), "fmi2DoStep", t, h, NULL));
}

fmi2Status fmi2CancelStep(fmi2Component c) { return c ? R(fail(I(c), "%s: steps are never asynchronous", "fmi2CancelStep")) : fmi2Error; }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) { (void)s; (void)value; return c ? fmi2Discard : fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    if (!c) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = *model_real(I(c)->model, KIND_TIME, 0);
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
fmi2Status fmi2EnterEventMode(fmi2Component c) { return R(me_mode(I(c), "fmi2EnterEventMode", "not after initialization")); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info)
{
    Instance *inst = me_instance(I(c), "fmi2NewDiscreteStates");
    int defined;
    Status s;
    if (!inst || !info) return fmi2Error;
    if (inst->at.state != ST_STEP) return R(fail(inst, "%s: not in event mode", "fmi2NewDiscreteStates"));
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    s = next_event(inst, "fmi2NewDiscreteStates", &defined, &info->nextEventTime);
    info->nextEventTimeDefined = defined ? fmi2True : fmi2False;
    return R(s);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    return R(me_mode(I(c), "fmi2EnterContinuousTimeMode", "not in event mode"));
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    Instance *inst = me_instance(I(c), "fmi2CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!inst) return fmi2Error;
    if (enterEventMode) *enterEventMode = fmi2False;
    if (terminateSimulation) *terminateSimulation = fmi2False;
    return R(completed_integrator_step(inst, "fmi2CompletedIntegratorStep"));
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) { return R(set_time(I(c), "fmi2SetTime", time)); }

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    return R(set_continuous_states(I(c), "fmi2SetContinuousStates", x, nx));
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    return R(get_continuous_states(I(c), "fmi2GetContinuousStates", x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx)
{
    return R(get_derivatives(I(c), "fmi2GetDerivatives", dx, nx));
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz)
{
    (void)z;
    return R(get_event_indicators(I(c), "fmi2GetEventIndicators", nz));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real nominal[], size_t nx)
{
    return R(get_nominals(I(c), "fmi2GetNominalsOfContinuousStates", nominal, nx));
}
#endif
