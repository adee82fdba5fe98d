/* FMI 3.0 wrapper (Model Exchange and Co-Simulation in one binary).
 * Compile with -DMODEL_SOURCE='"vanderpol.c"' (or another model file). */
#include "fmi3Functions.h"
#include "common.h"

#ifndef MODEL_SOURCE
#error "define MODEL_SOURCE, e.g. -DMODEL_SOURCE=\"vanderpol.c\""
#endif
#include MODEL_SOURCE
#include "engine.h"

static void emit3(Instance *inst, int is_error, const char *msg) {
    fmi3LogMessageCallback cb = (fmi3LogMessageCallback)inst->logfn;
    if (!cb) return;
    cb(inst->env, is_error ? fmi3Error : fmi3OK, is_error ? "logStatusError" : "logEvents", msg);
}

#define BIT(m) (1u << (m))
#define ANY_MODE 0xffffu
#define ME_ONLY 1
#define CS_ONLY 2
static int bad_call(fmi3Instance c, const char *fn, unsigned modes, int need) {
    Instance *inst = (Instance *)c;
    if (!inst) return 1;
    if (need == ME_ONLY && inst->is_cs) {
        log_error(inst, "%s: only for Model Exchange, this instance is Co-Simulation", fn);
        return 1;
    }
    if (need == CS_ONLY && !inst->is_cs) {
        log_error(inst, "%s: only for Co-Simulation, this instance is Model Exchange", fn);
        return 1;
    }
    if (!(modes & BIT(inst->mode))) {
        log_error(inst, "%s: not allowed in %s", fn, mode_name(inst->mode));
        return 1;
    }
    return 0;
}

static fmi3Status fail(fmi3Instance c) {
    Instance *inst = (Instance *)c;
    if (inst) inst->mode = M_ERROR;
    return fmi3Error;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[]) {
    (void)nCategories; (void)categories;
    if (!c) return fmi3Error;
    ((Instance *)c)->logging_on = loggingOn ? 1 : 0;
    return fmi3OK;
}

static Instance *instantiate(fmi3String instanceName, fmi3String token, int is_cs, fmi3Boolean loggingOn,
                             fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage, const char *fn) {
    Instance tmp, *inst;
    memset(&tmp, 0, sizeof tmp);
    tmp.name = (char *)(instanceName ? instanceName : "?");
    tmp.emit = emit3;
    tmp.logfn = (void (*)(void))logMessage;
    tmp.env = env;
    if (!instanceName || !*instanceName) {
        log_error(&tmp, "%s: missing instance name", fn);
        return NULL;
    }
    if (!token || strcmp(token, MODEL_TOKEN) != 0) {
        log_error(&tmp, "%s: wrong instantiationToken \"%s\", expected \"%s\"", fn, token ? token : "(null)", MODEL_TOKEN);
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof *inst);
    if (!inst) return NULL;
    inst->name = (char *)malloc(strlen(instanceName) + 1);
    if (!inst->name) { free(inst); return NULL; }
    strcpy(inst->name, instanceName);
    inst->is_cs = is_cs;
    inst->mode = M_INSTANTIATED;
    inst->logging_on = loggingOn ? 1 : 0;
    inst->emit = emit3;
    inst->logfn = (void (*)(void))logMessage;
    inst->env = env;
    set_start_values(&inst->s);
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                          fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath; (void)visible;
    return instantiate(instanceName, instantiationToken, 0, loggingOn, instanceEnvironment, logMessage, "fmi3InstantiateModelExchange");
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance tmp;
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    if (eventModeUsed) {
        memset(&tmp, 0, sizeof tmp);
        tmp.name = (char *)"?";
        tmp.emit = emit3;
        tmp.logfn = (void (*)(void))logMessage;
        tmp.env = instanceEnvironment;
        log_error(&tmp, "fmi3InstantiateCoSimulation: eventModeUsed is not supported (hasEventMode=false)");
        return NULL;
    }
    return instantiate(instanceName, instantiationToken, 1, loggingOn, instanceEnvironment, logMessage, "fmi3InstantiateCoSimulation");
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                               fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "fmi3InstantiateScheduledExecution: not supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) {
    Instance *inst = (Instance *)c;
    if (!inst) return;
    free(inst->name);
    free(inst);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (bad_call(c, "fmi3EnterInitializationMode", BIT(M_INSTANTIATED), 0)) return fail(c);
    ((Instance *)c)->s.time = startTime;
    ((Instance *)c)->mode = M_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    Instance *inst = (Instance *)c;
    if (bad_call(c, "fmi3ExitInitializationMode", BIT(M_INIT), 0)) return fail(c);
    if (model_check(inst, &inst->s)) return fail(c);
    update(&inst->s);
    inst->mode = inst->is_cs ? M_STEP : M_EVENT;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    if (bad_call(c, "fmi3EnterEventMode", BIT(M_EVENT) | BIT(M_CONT), ME_ONLY)) return fail(c);
    ((Instance *)c)->mode = M_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    if (bad_call(c, "fmi3Terminate", BIT(M_EVENT) | BIT(M_CONT) | BIT(M_STEP), 0)) return fail(c);
    ((Instance *)c)->mode = M_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c) {
    Instance *inst = (Instance *)c;
    if (!inst) return fmi3Error;
    set_start_values(&inst->s);
    inst->mode = M_INSTANTIATED;
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[], size_t nValues) {
    if (bad_call(c, "fmi3GetFloat64", ANY_MODE, 0)) return fmi3Error;
    if (nValues != nvr) { log_error((Instance *)c, "fmi3GetFloat64: nValues %lu != nValueReferences %lu (all scalars)", (unsigned long)nValues, (unsigned long)nvr); return fmi3Error; }
    if (get_reals((Instance *)c, vr, nvr, values, 1, "fmi3GetFloat64")) return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[], size_t nValues) {
    if (bad_call(c, "fmi3SetFloat64", BIT(M_INSTANTIATED) | BIT(M_INIT) | BIT(M_EVENT) | BIT(M_CONT) | BIT(M_STEP), 0)) return fmi3Error;
    if (nValues != nvr) { log_error((Instance *)c, "fmi3SetFloat64: nValues %lu != nValueReferences %lu (all scalars)", (unsigned long)nValues, (unsigned long)nvr); return fmi3Error; }
    if (set_reals((Instance *)c, vr, nvr, values, 1, "fmi3SetFloat64")) return fmi3Error;
    return fmi3OK;
}

static fmi3Status no_vars(fmi3Instance c, size_t nvr, const char *fn) {
    if (!c) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    log_error((Instance *)c, "%s: this FMU has no variables of this type", fn);
    return fmi3Error;
}

#define NO_GET(NAME, T) \
    fmi3Status fmi3Get##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, T values[], size_t nValues) { \
        (void)vr; (void)values; (void)nValues; return no_vars(c, nvr, "fmi3Get" #NAME); }
#define NO_SET(NAME, T) \
    fmi3Status fmi3Set##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const T values[], size_t nValues) { \
        (void)vr; (void)values; (void)nValues; return no_vars(c, nvr, "fmi3Set" #NAME); }
NO_GET(Float32, fmi3Float32) NO_GET(Int8, fmi3Int8) NO_GET(UInt8, fmi3UInt8) NO_GET(Int16, fmi3Int16)
NO_GET(UInt16, fmi3UInt16) NO_GET(Int32, fmi3Int32) NO_GET(UInt32, fmi3UInt32) NO_GET(Int64, fmi3Int64)
NO_GET(UInt64, fmi3UInt64) NO_GET(Boolean, fmi3Boolean) NO_GET(String, fmi3String)
NO_SET(Float32, fmi3Float32) NO_SET(Int8, fmi3Int8) NO_SET(UInt8, fmi3UInt8) NO_SET(Int16, fmi3Int16)
NO_SET(UInt16, fmi3UInt16) NO_SET(Int32, fmi3Int32) NO_SET(UInt32, fmi3UInt32) NO_SET(Int64, fmi3Int64)
NO_SET(UInt64, fmi3UInt64) NO_SET(Boolean, fmi3Boolean) NO_SET(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return no_vars(c, nvr, "fmi3GetBinary");
}
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return no_vars(c, nvr, "fmi3SetBinary");
}
fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr; (void)values;
    return no_vars(c, nvr, "fmi3GetClock");
}
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr; (void)values;
    return no_vars(c, nvr, "fmi3SetClock");
}

static fmi3Status unsupported(fmi3Instance c, const char *fn) {
    if (c) log_error((Instance *)c, "%s: not supported by this FMU", fn);
    return fmi3Error;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference, size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    return unsupported(c, "fmi3GetNumberOfVariableDependencies");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return unsupported(c, "fmi3GetVariableDependencies");
}

/* ---- FMU state ---- */
typedef struct { ModelState s; int mode; } Snapshot;

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
    Instance *inst = (Instance *)c;
    Snapshot *snap;
    if (bad_call(c, "fmi3GetFMUState", ANY_MODE & ~BIT(M_ERROR), 0)) return fmi3Error;
    if (!state) { log_error(inst, "fmi3GetFMUState: null argument"); return fmi3Error; }
    snap = (Snapshot *)*state;
    if (!snap) snap = (Snapshot *)malloc(sizeof *snap);
    if (!snap) { log_error(inst, "fmi3GetFMUState: out of memory"); return fmi3Error; }
    snap->s = inst->s;
    snap->mode = inst->mode;
    *state = snap;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
    Instance *inst = (Instance *)c;
    const Snapshot *snap = (const Snapshot *)state;
    if (bad_call(c, "fmi3SetFMUState", ANY_MODE, 0)) return fmi3Error; /* allowed after an error */
    if (!snap) { log_error(inst, "fmi3SetFMUState: null state"); return fmi3Error; }
    inst->s = snap->s;
    inst->mode = snap->mode;
    if (inst->is_cs && (inst->mode == M_EVENT || inst->mode == M_CONT)) inst->mode = M_STEP;
    if (!inst->is_cs && inst->mode == M_STEP) inst->mode = M_EVENT;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) {
    if (!c) return fmi3Error;
    if (state && *state) { free(*state); *state = NULL; }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size) {
    (void)state;
    if (!c || !size) return fmi3Error;
    *size = sizeof(Snapshot);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    if (!c || !state || !bytes) return fmi3Error;
    if (size != sizeof(Snapshot)) {
        log_error((Instance *)c, "fmi3SerializeFMUState: size %lu, expected %lu", (unsigned long)size, (unsigned long)sizeof(Snapshot));
        return fmi3Error;
    }
    memcpy(bytes, state, sizeof(Snapshot));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte bytes[], size_t size, fmi3FMUState *state) {
    Snapshot *snap;
    if (!c || !bytes || !state) return fmi3Error;
    if (size != sizeof(Snapshot)) {
        log_error((Instance *)c, "fmi3DeserializeFMUState: size %lu, expected %lu", (unsigned long)size, (unsigned long)sizeof(Snapshot));
        return fmi3Error;
    }
    snap = (Snapshot *)malloc(sizeof *snap);
    if (!snap) return fmi3Error;
    memcpy(snap, bytes, sizeof *snap);
    *state = snap;
    return fmi3OK;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return unsupported(c, "fmi3GetDirectionalDerivative");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return unsupported(c, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) { return unsupported(c, "fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) { return unsupported(c, "fmi3ExitConfigurationMode"); }

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)intervals; (void)qualifiers;
    return no_vars(c, nvr, "fmi3GetIntervalDecimal");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)counters; (void)resolutions; (void)qualifiers;
    return no_vars(c, nvr, "fmi3GetIntervalFraction");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) {
    (void)vr; (void)shifts;
    return no_vars(c, nvr, "fmi3GetShiftDecimal");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr; (void)counters; (void)resolutions;
    return no_vars(c, nvr, "fmi3GetShiftFraction");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 intervals[]) {
    (void)vr; (void)intervals;
    return no_vars(c, nvr, "fmi3SetIntervalDecimal");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)counters; (void)resolutions;
    return no_vars(c, nvr, "fmi3SetIntervalFraction");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[]) {
    (void)vr; (void)shifts;
    return no_vars(c, nvr, "fmi3SetShiftDecimal");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)counters; (void)resolutions;
    return no_vars(c, nvr, "fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
    if (bad_call(c, "fmi3EvaluateDiscreteStates", BIT(M_EVENT) | BIT(M_CONT) | BIT(M_STEP), 0)) return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged, fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
    Instance *inst = (Instance *)c;
    int changed;
    if (bad_call(c, "fmi3UpdateDiscreteStates", BIT(M_EVENT), ME_ONLY)) return fail(c);
    if (!discreteStatesNeedUpdate || !terminateSimulation || !nominalsOfContinuousStatesChanged ||
        !valuesOfContinuousStatesChanged || !nextEventTimeDefined || !nextEventTime) {
        log_error(inst, "fmi3UpdateDiscreteStates: null argument");
        return fail(c);
    }
    changed = model_event(&inst->s);
    update(&inst->s);
    if (changed) log_info(inst, "event at t = %.17g", inst->s.time);
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = changed ? fmi3True : fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

/* ---- Model Exchange ---- */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    if (bad_call(c, "fmi3EnterContinuousTimeMode", BIT(M_EVENT), ME_ONLY)) return fail(c);
    ((Instance *)c)->mode = M_CONT;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    Instance *inst = (Instance *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (bad_call(c, "fmi3CompletedIntegratorStep", BIT(M_CONT), ME_ONLY)) return fail(c);
    if (!enterEventMode || !terminateSimulation) { log_error(inst, "fmi3CompletedIntegratorStep: null argument"); return fail(c); }
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    if (model_fails(inst, &inst->s)) return fail(c);
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    if (bad_call(c, "fmi3SetTime", BIT(M_EVENT) | BIT(M_CONT), ME_ONLY)) return fail(c);
    ((Instance *)c)->s.time = time;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (bad_call(c, "fmi3SetContinuousStates", BIT(M_CONT) | BIT(M_EVENT), ME_ONLY)) return fail(c);
    if (nx != (size_t)NX || (nx > 0 && !x)) {
        log_error(inst, "fmi3SetContinuousStates: got %lu states, this FMU has %d", (unsigned long)nx, NX);
        return fmi3Error;
    }
    for (i = 0; i < nx; i++) inst->s.r[STATE_VR[i]] = x[i];
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (bad_call(c, "fmi3GetContinuousStateDerivatives", ANY_MODE & ~BIT(M_INSTANTIATED) & ~BIT(M_ERROR), ME_ONLY)) return fmi3Error;
    if (nx != (size_t)NX || (nx > 0 && !dx)) {
        log_error(inst, "fmi3GetContinuousStateDerivatives: asked for %lu derivatives, this FMU has %d", (unsigned long)nx, NX);
        return fmi3Error;
    }
    if (model_fails(inst, &inst->s)) return fail(c);
    update(&inst->s);
    for (i = 0; i < nx; i++) dx[i] = inst->s.r[DER_VR[i]];
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t nz) {
    Instance *inst = (Instance *)c;
    double zz[MAX_Z];
    size_t i;
    if (bad_call(c, "fmi3GetEventIndicators", ANY_MODE & ~BIT(M_INSTANTIATED) & ~BIT(M_ERROR), ME_ONLY)) return fmi3Error;
    if (nz != (size_t)NZ || (nz > 0 && !z)) {
        log_error(inst, "fmi3GetEventIndicators: asked for %lu event indicators, this FMU has %d", (unsigned long)nz, NZ);
        return fmi3Error;
    }
    model_z(&inst->s, zz);
    for (i = 0; i < nz; i++) z[i] = zz[i];
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (bad_call(c, "fmi3GetContinuousStates", ANY_MODE & ~BIT(M_ERROR), ME_ONLY)) return fmi3Error;
    if (nx != (size_t)NX || (nx > 0 && !x)) {
        log_error(inst, "fmi3GetContinuousStates: asked for %lu states, this FMU has %d", (unsigned long)nx, NX);
        return fmi3Error;
    }
    for (i = 0; i < nx; i++) x[i] = inst->s.r[STATE_VR[i]];
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nx) {
    Instance *inst = (Instance *)c;
    size_t i;
    if (bad_call(c, "fmi3GetNominalsOfContinuousStates", ANY_MODE & ~BIT(M_ERROR), ME_ONLY)) return fmi3Error;
    if (nx != (size_t)NX || (nx > 0 && !nominals)) {
        log_error(inst, "fmi3GetNominalsOfContinuousStates: asked for %lu nominals, this FMU has %d", (unsigned long)nx, NX);
        return fmi3Error;
    }
    for (i = 0; i < nx; i++) nominals[i] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) {
    if (!c || !n) return fmi3Error;
    *n = NZ;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) {
    if (!c || !n) return fmi3Error;
    *n = NX;
    return fmi3OK;
}

/* ---- Co-Simulation ---- */
fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    if (bad_call(c, "fmi3EnterStepMode", BIT(M_STEP), CS_ONLY)) return fail(c);
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues) {
    (void)vr; (void)orders; (void)values; (void)nValues;
    if (!c) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    return unsupported(c, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance *inst = (Instance *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (bad_call(c, "fmi3DoStep", BIT(M_STEP), CS_ONLY)) return fail(c);
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        log_error(inst, "fmi3DoStep: null argument");
        return fail(c);
    }
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = inst->s.time;
    if (!(communicationStepSize > 0.0)) {
        log_error(inst, "fmi3DoStep: communicationStepSize must be positive, got %g", communicationStepSize);
        return fmi3Error;
    }
    if (fabs(currentCommunicationPoint - inst->s.time) > 1e-9 * (1.0 + fabs(inst->s.time))) {
        log_error(inst, "fmi3DoStep: currentCommunicationPoint %.17g is not the FMU's time %.17g",
                  currentCommunicationPoint, inst->s.time);
        return fmi3Error;
    }
    inst->s.time = currentCommunicationPoint;
    if (model_step(inst, &inst->s, communicationStepSize)) return fail(c);
    inst->s.time = currentCommunicationPoint + communicationStepSize;
    update(&inst->s);
    *lastSuccessfulTime = inst->s.time;
    return fmi3OK;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference, fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    return unsupported(c, "fmi3ActivateModelPartition");
}
