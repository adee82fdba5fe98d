/* FMI 2.0 wrapper (Model Exchange and Co-Simulation in one binary).
 * Compile with -DMODEL_SOURCE='"vanderpol.c"' (or another model file). */
#include "fmi2Functions.h"
#include "common.h"

#ifndef MODEL_SOURCE
#error "define MODEL_SOURCE, e.g. -DMODEL_SOURCE=\"vanderpol.c\""
#endif
#include MODEL_SOURCE
#include "engine.h"

/* The message goes as the format string itself, with '%' doubled and no
 * variadic arguments, so that loggers that do not format (ctypes, Rust
 * without a C shim) still see the text. */
static void emit2(Instance *inst, int is_error, const char *msg) {
    const fmi2CallbackFunctions *cb = (const fmi2CallbackFunctions *)inst->callbacks;
    char buf[1024];
    size_t i, j = 0;
    if (!cb || !cb->logger) return;
    for (i = 0; msg[i] && j + 2 < sizeof buf; i++) {
        if (msg[i] == '%') buf[j++] = '%';
        buf[j++] = msg[i];
    }
    buf[j] = 0;
    cb->logger(cb->componentEnvironment, inst->name, is_error ? fmi2Error : fmi2OK,
               is_error ? "logStatusError" : "logEvents", buf);
}

/* Check the instance and that the call is allowed in the current state.
 * `modes` is a bit set of M_* values. */
#define BIT(m) (1u << (m))
#define ANY_MODE 0xffffu
static int bad_call(fmi2Component c, const char *fn, unsigned modes, int need) {
    Instance *inst = (Instance *)c;
    if (!inst) return 1;
    if (need == 1 && inst->is_cs) {
        log_error(inst, "%s: only for Model Exchange, this instance is Co-Simulation", fn);
        return 1;
    }
    if (need == 2 && !inst->is_cs) {
        log_error(inst, "%s: only for Co-Simulation, this instance is Model Exchange", fn);
        return 1;
    }
    if (!(modes & BIT(inst->mode))) {
        log_error(inst, "%s: not allowed in %s", fn, mode_name(inst->mode));
        return 1;
    }
    return 0;
}
#define ME_ONLY 1
#define CS_ONLY 2

static fmi2Status fail(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst) inst->mode = M_ERROR;
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    (void)nCategories; (void)categories;
    if (!c) return fmi2Error;
    ((Instance *)c)->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance tmp, *inst;
    (void)fmuResourceLocation; (void)visible;
    memset(&tmp, 0, sizeof tmp);
    tmp.name = (char *)(instanceName ? instanceName : "?");
    tmp.emit = emit2;
    tmp.callbacks = functions;
    if (!instanceName || !*instanceName) {
        log_error(&tmp, "fmi2Instantiate: missing instance name");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_TOKEN) != 0) {
        log_error(&tmp, "fmi2Instantiate: wrong GUID \"%s\", expected \"%s\"", fmuGUID ? fmuGUID : "(null)", MODEL_TOKEN);
        return NULL;
    }
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        log_error(&tmp, "fmi2Instantiate: unknown fmuType %d", (int)fmuType);
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof *inst);
    if (!inst) return NULL;
    inst->name = (char *)malloc(strlen(instanceName) + 1);
    if (!inst->name) { free(inst); return NULL; }
    strcpy(inst->name, instanceName);
    inst->is_cs = fmuType == fmi2CoSimulation;
    inst->mode = M_INSTANTIATED;
    inst->logging_on = loggingOn ? 1 : 0;
    inst->emit = emit2;
    inst->callbacks = functions;
    inst->env = functions ? functions->componentEnvironment : NULL;
    set_start_values(&inst->s);
    log_info(inst, "fmi2Instantiate: %s as %s", MODEL_IDENTIFIER, inst->is_cs ? "Co-Simulation" : "Model Exchange");
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return;
    free(inst->name);
    free(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (bad_call(c, "fmi2SetupExperiment", BIT(M_INSTANTIATED), 0)) return fail(c);
    ((Instance *)c)->s.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    if (bad_call(c, "fmi2EnterInitializationMode", BIT(M_INSTANTIATED), 0)) return fail(c);
    ((Instance *)c)->mode = M_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (bad_call(c, "fmi2ExitInitializationMode", BIT(M_INIT), 0)) return fail(c);
    if (model_check(inst, &inst->s)) return fail(c);
    update(&inst->s);
    inst->mode = inst->is_cs ? M_STEP : M_EVENT;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    if (bad_call(c, "fmi2Terminate", BIT(M_EVENT) | BIT(M_CONT) | BIT(M_STEP), 0)) return fail(c);
    ((Instance *)c)->mode = M_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    set_start_values(&inst->s);
    inst->mode = M_INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    if (bad_call(c, "fmi2GetReal", ANY_MODE, 0)) return fmi2Error;
    if (get_reals((Instance *)c, vr, nvr, value, 0, "fmi2GetReal")) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    if (bad_call(c, "fmi2SetReal", BIT(M_INSTANTIATED) | BIT(M_INIT) | BIT(M_EVENT) | BIT(M_CONT) | BIT(M_STEP), 0)) return fmi2Error;
    if (set_reals((Instance *)c, vr, nvr, value, 0, "fmi2SetReal")) return fmi2Error;
    return fmi2OK;
}

static fmi2Status no_vars(fmi2Component c, size_t nvr, const char *fn) {
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    log_error((Instance *)c, "%s: this FMU has no variables of this type", fn);
    return fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)vr; (void)value;
    return no_vars(c, nvr, "fmi2GetInteger");
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr; (void)value;
    return no_vars(c, nvr, "fmi2GetBoolean");
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    return no_vars(c, nvr, "fmi2GetString");
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)vr; (void)value;
    return no_vars(c, nvr, "fmi2SetInteger");
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr; (void)value;
    return no_vars(c, nvr, "fmi2SetBoolean");
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    return no_vars(c, nvr, "fmi2SetString");
}

/* ---- FMU state ---- */
typedef struct { ModelState s; int mode; } Snapshot;

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *inst = (Instance *)c;
    Snapshot *snap;
    if (bad_call(c, "fmi2GetFMUstate", ANY_MODE & ~BIT(M_ERROR), 0)) return fmi2Error;
    if (!state) { log_error(inst, "fmi2GetFMUstate: null argument"); return fmi2Error; }
    snap = (Snapshot *)*state;
    if (!snap) snap = (Snapshot *)malloc(sizeof *snap);
    if (!snap) { log_error(inst, "fmi2GetFMUstate: out of memory"); return fmi2Error; }
    snap->s = inst->s;
    snap->mode = inst->mode;
    *state = snap;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    Instance *inst = (Instance *)c;
    const Snapshot *snap = (const Snapshot *)state;
    if (bad_call(c, "fmi2SetFMUstate", ANY_MODE, 0)) return fmi2Error; /* allowed after an error */
    if (!snap) { log_error(inst, "fmi2SetFMUstate: null state"); return fmi2Error; }
    inst->s = snap->s;
    inst->mode = snap->mode;
    if (inst->is_cs && (inst->mode == M_EVENT || inst->mode == M_CONT)) inst->mode = M_STEP;
    if (!inst->is_cs && inst->mode == M_STEP) inst->mode = M_EVENT;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (!c) return fmi2Error;
    if (state && *state) { free(*state); *state = NULL; }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)state;
    if (!c || !size) return fmi2Error;
    *size = sizeof(Snapshot);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    if (!c || !state || !bytes) return fmi2Error;
    if (size != sizeof(Snapshot)) {
        log_error((Instance *)c, "fmi2SerializeFMUstate: size %lu, expected %lu", (unsigned long)size, (unsigned long)sizeof(Snapshot));
        return fmi2Error;
    }
    memcpy(bytes, state, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    Snapshot *snap;
    if (!c || !bytes || !state) return fmi2Error;
    if (size != sizeof(Snapshot)) {
        log_error((Instance *)c, "fmi2DeSerializeFMUstate: size %lu, expected %lu", (unsigned long)size, (unsigned long)sizeof(Snapshot));
        return fmi2Error;
    }
    snap = (Snapshot *)*state;
    if (!snap) snap = (Snapshot *)malloc(sizeof *snap);
    if (!snap) return fmi2Error;
    memcpy(snap, bytes, sizeof *snap);
    *state = snap;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    if (c) log_error((Instance *)c, "fmi2GetDirectionalDerivative: not supported (providesDirectionalDerivative=false)");
    return fmi2Error;
}

/* ---- Model Exchange ---- */
fmi2Status fmi2EnterEventMode(fmi2Component c) {
    if (bad_call(c, "fmi2EnterEventMode", BIT(M_EVENT) | BIT(M_CONT), ME_ONLY)) return fail(c);
    ((Instance *)c)->mode = M_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    Instance *inst = (Instance *)c;
    int changed;
    if (bad_call(c, "fmi2NewDiscreteStates", BIT(M_EVENT), ME_ONLY)) return fail(c);
    if (!info) { log_error(inst, "fmi2NewDiscreteStates: null eventInfo"); return fail(c); }
    changed = model_event(&inst->s);
    update(&inst->s);
    if (changed) log_info(inst, "event at t = %.17g", inst->s.time);
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = changed ? fmi2True : fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    if (bad_call(c, "fmi2EnterContinuousTimeMode", BIT(M_EVENT), ME_ONLY)) return fail(c);
    ((Instance *)c)->mode = M_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    Instance *inst = (Instance *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (bad_call(c, "fmi2CompletedIntegratorStep", BIT(M_CONT), ME_ONLY)) return fail(c);
    if (!enterEventMode || !terminateSimulation) { log_error(inst, "fmi2CompletedIntegratorStep: null argument"); return fail(c); }
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    if (model_fails(inst, &inst->s)) return fail(c);
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    if (bad_call(c, "fmi2SetTime", BIT(M_EVENT) | BIT(M_CONT), ME_ONLY)) return fail(c);
    ((Instance *)c)->s.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (bad_call(c, "fmi2SetContinuousStates", BIT(M_CONT) | BIT(M_EVENT), ME_ONLY)) return fail(c);
    if (nx != (size_t)NX || (nx > 0 && !x)) {
        log_error(inst, "fmi2SetContinuousStates: got %lu states, this FMU has %d", (unsigned long)nx, NX);
        return fmi2Error;
    }
    for (i = 0; i < nx; i++) inst->s.r[STATE_VR[i]] = x[i];
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (bad_call(c, "fmi2GetDerivatives", ANY_MODE & ~BIT(M_INSTANTIATED) & ~BIT(M_ERROR), ME_ONLY)) return fmi2Error;
    if (nx != (size_t)NX || (nx > 0 && !dx)) {
        log_error(inst, "fmi2GetDerivatives: asked for %lu derivatives, this FMU has %d", (unsigned long)nx, NX);
        return fmi2Error;
    }
    if (model_fails(inst, &inst->s)) return fail(c);
    update(&inst->s);
    for (i = 0; i < nx; i++) dx[i] = inst->s.r[DER_VR[i]];
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    Instance *inst = (Instance *)c;
    double zz[MAX_Z];
    size_t i;
    if (bad_call(c, "fmi2GetEventIndicators", ANY_MODE & ~BIT(M_INSTANTIATED) & ~BIT(M_ERROR), ME_ONLY)) return fmi2Error;
    if (nz != (size_t)NZ || (nz > 0 && !z)) {
        log_error(inst, "fmi2GetEventIndicators: asked for %lu event indicators, this FMU has %d", (unsigned long)nz, NZ);
        return fmi2Error;
    }
    model_z(&inst->s, zz);
    for (i = 0; i < nz; i++) z[i] = zz[i];
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (bad_call(c, "fmi2GetContinuousStates", ANY_MODE & ~BIT(M_ERROR), ME_ONLY)) return fmi2Error;
    if (nx != (size_t)NX || (nx > 0 && !x)) {
        log_error(inst, "fmi2GetContinuousStates: asked for %lu states, this FMU has %d", (unsigned long)nx, NX);
        return fmi2Error;
    }
    for (i = 0; i < nx; i++) x[i] = inst->s.r[STATE_VR[i]];
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real nominals[], size_t nx) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (bad_call(c, "fmi2GetNominalsOfContinuousStates", ANY_MODE & ~BIT(M_ERROR), ME_ONLY)) return fmi2Error;
    if (nx != (size_t)NX || (nx > 0 && !nominals)) {
        log_error(inst, "fmi2GetNominalsOfContinuousStates: asked for %lu nominals, this FMU has %d", (unsigned long)nx, NX);
        return fmi2Error;
    }
    for (i = 0; i < nx; i++) nominals[i] = 1.0;
    return fmi2OK;
}

/* ---- Co-Simulation ---- */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)order; (void)value;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    log_error((Instance *)c, "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)order; (void)value;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    log_error((Instance *)c, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    Instance *inst = (Instance *)c;
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    if (bad_call(c, "fmi2DoStep", BIT(M_STEP), CS_ONLY)) return fail(c);
    if (!(communicationStepSize > 0.0)) {
        log_error(inst, "fmi2DoStep: communicationStepSize must be positive, got %g", communicationStepSize);
        return fmi2Error;
    }
    if (fabs(currentCommunicationPoint - inst->s.time) > 1e-9 * (1.0 + fabs(inst->s.time))) {
        log_error(inst, "fmi2DoStep: currentCommunicationPoint %.17g is not the FMU's time %.17g",
                  currentCommunicationPoint, inst->s.time);
        return fmi2Error;
    }
    inst->s.time = currentCommunicationPoint;
    if (model_step(inst, &inst->s, communicationStepSize)) return fail(c);
    inst->s.time = currentCommunicationPoint + communicationStepSize;
    update(&inst->s);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    if (c) log_error((Instance *)c, "fmi2CancelStep: doStep never returns fmi2Pending");
    return fmi2Error;
}

static fmi2Status no_status(fmi2Component c, const char *fn) {
    if (c) log_error((Instance *)c, "%s: no asynchronous status (doStep never returns fmi2Pending)", fn);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return no_status(c, "fmi2GetStatus");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = (Instance *)c;
    if (inst && value && s == fmi2LastSuccessfulTime) { *value = inst->s.time; return fmi2OK; }
    return no_status(c, "fmi2GetRealStatus");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return no_status(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *inst = (Instance *)c;
    if (inst && value && s == fmi2Terminated) { *value = fmi2False; return fmi2OK; }
    return no_status(c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return no_status(c, "fmi2GetStringStatus");
}
