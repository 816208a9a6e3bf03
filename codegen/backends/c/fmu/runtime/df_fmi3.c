/* df_fmi3.c - the FMI 3.0 co-simulation interface of a Dualflow FMU (docs/fmu.md) over
 * the core of df_fmu.h. The instance is allocated once, by fmi3InstantiateCoSimulation;
 * fmi3DoStep allocates nothing. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "df_fmu.h"
#include "df_fmu_model.h"
#include "fmi3Functions.h"

enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR };

typedef struct {
    df_fmu F;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    int state;
    int logging;
} inst3;

static void say(inst3 *c, fmi3Status status, const char *category, const char *text)
{
    if (c->log != NULL && (c->logging || status != fmi3OK)) {
        c->log(c->env, status, category, text);
    }
}

static fmi3Status fail(inst3 *c, const char *text)
{
    say(c, fmi3Error, "logStatusError", text);
    return fmi3Error;
}

const char *fmi3GetVersion(void)
{
    return fmi3Version;
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    (void)nCategories;
    (void)categories;
    ((inst3 *)instance)->logging = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    inst3 *c;
    (void)instanceName;
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    if (instantiationToken == NULL || strcmp(instantiationToken, DFM_GUID) != 0 || eventModeUsed) {
        if (logMessage != NULL) {
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       eventModeUsed ? "this FMU has no event mode"
                                     : "the instantiation token is not this FMU's");
        }
        return NULL;
    }
    c = (inst3 *)calloc(1, sizeof(inst3));
    if (c == NULL) {
        return NULL;
    }
    c->env = instanceEnvironment;
    c->log = logMessage;
    c->logging = loggingOn;
    df_fmu_reset(&c->F);
    c->state = ST_INSTANTIATED;
    return c;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    inst3 *x = (inst3 *)instance;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (x->state != ST_INSTANTIATED) {
        return fail(x, "fmi3EnterInitializationMode out of order");
    }
    if (startTime != 0.0) {
        return fail(x, "the controller starts at time 0");
    }
    x->state = ST_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    inst3 *x = (inst3 *)instance;
    if (x->state != ST_INIT) {
        return fail(x, "fmi3ExitInitializationMode out of order");
    }
    if (df_fmu_start(&x->F) < 0) {
        x->state = ST_ERROR;
        return fail(x, x->F.msg);
    }
    x->state = ST_STEP;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    (void)instance;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    ((inst3 *)instance)->state = ST_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    inst3 *x = (inst3 *)instance;
    df_fmu_reset(&x->F);
    x->state = ST_INSTANTIATED;
    return fmi3OK;
}

#define GETTER(NAME, T, CT, FN)                                                                 \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, T values[], \
                    size_t nValues)                                                             \
    {                                                                                           \
        inst3 *x = (inst3 *)instance;                                                           \
        size_t i;                                                                               \
        if (nValues < nvr) {                                                                    \
            return fail(x, "fewer values than value references");                               \
        }                                                                                       \
        for (i = 0; i < nvr; i++) {                                                             \
            CT v;                                                                               \
            if (FN(&x->F, vr[i], &v) < 0) {                                                     \
                return fail(x, x->F.msg);                                                       \
            }                                                                                   \
            values[i] = (T)v;                                                                   \
        }                                                                                       \
        return fmi3OK;                                                                          \
    }

static int get_real3(df_fmu *F, unsigned vr, double *v)
{
    if (vr == DFM_TIME_VR) { /* the independent variable */
        *v = (double)F->k * DF_PROGRAM.tick;
        return 0;
    }
    return df_fmu_get_real(F, vr, v);
}

GETTER(fmi3GetFloat64, fmi3Float64, double, get_real3)
GETTER(fmi3GetInt32, fmi3Int32, int32_t, df_fmu_get_int)
GETTER(fmi3GetBoolean, fmi3Boolean, bool, df_fmu_get_bool)
GETTER(fmi3GetString, fmi3String, const char *, df_fmu_get_string)

#define SETTER(NAME, T, CT, FN)                                                                 \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,            \
                    const T values[], size_t nValues)                                           \
    {                                                                                           \
        inst3 *x = (inst3 *)instance;                                                           \
        size_t i;                                                                               \
        if (x->state == ST_TERMINATED || x->state == ST_ERROR) {                                \
            return fail(x, "the instance is terminated");                                       \
        }                                                                                       \
        if (nValues < nvr) {                                                                    \
            return fail(x, "fewer values than value references");                               \
        }                                                                                       \
        for (i = 0; i < nvr; i++) {                                                             \
            if (vr[i] < DFM_NVARS && DFM_VARS[vr[i]].role == DFM_PARAM && x->state == ST_STEP) { \
                return fail(x, "a parameter is fixed after initialisation");                    \
            }                                                                                   \
            if (FN(&x->F, vr[i], (CT)values[i]) < 0) {                                          \
                return fail(x, x->F.msg);                                                       \
            }                                                                                   \
        }                                                                                       \
        return fmi3OK;                                                                          \
    }

SETTER(fmi3SetFloat64, fmi3Float64, double, df_fmu_set_real)
SETTER(fmi3SetInt32, fmi3Int32, int32_t, df_fmu_set_int)
SETTER(fmi3SetBoolean, fmi3Boolean, bool, df_fmu_set_bool)

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    inst3 *x = (inst3 *)instance;
    int rc;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (x->state != ST_STEP) {
        return fail(x, "fmi3DoStep before initialisation ended");
    }
    rc = df_fmu_step(&x->F, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *earlyReturn = fmi3False;
    *terminateSimulation = df_fmu_finished(&x->F) ? fmi3True : fmi3False;
    *lastSuccessfulTime = currentCommunicationPoint + (rc < 0 ? 0.0 : communicationStepSize);
    if (rc < 0) {
        return fail(x, x->F.msg);
    }
    if (rc == 1) {
        say(x, fmi3Warning, "logStatusWarning", x->F.msg);
        return fmi3Warning;
    }
    return fmi3OK;
}

/* ---- what this FMU does not offer (its modelDescription.xml says so): an error ---- */

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"

#define NOPE(call) return fail((inst3 *)instance, call " is not supported by this FMU")

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    return NULL;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) { NOPE("fmi3EnterEventMode"); }

#define UNSUPPORTED_GET(NAME, T)                                                                \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, T values[], \
                    size_t nValues)                                                             \
    {                                                                                           \
        if (nvr == 0) {                                                                         \
            return fmi3OK;                                                                      \
        }                                                                                       \
        NOPE(#NAME " (no variable of this type)");                                              \
    }
#define UNSUPPORTED_SET(NAME, T)                                                                \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,            \
                    const T values[], size_t nValues)                                           \
    {                                                                                           \
        if (nvr == 0) {                                                                         \
            return fmi3OK;                                                                      \
        }                                                                                       \
        NOPE(#NAME " (no input of this type)");                                                 \
    }

UNSUPPORTED_GET(fmi3GetFloat32, fmi3Float32)
UNSUPPORTED_GET(fmi3GetInt8, fmi3Int8)
UNSUPPORTED_GET(fmi3GetUInt8, fmi3UInt8)
UNSUPPORTED_GET(fmi3GetInt16, fmi3Int16)
UNSUPPORTED_GET(fmi3GetUInt16, fmi3UInt16)
UNSUPPORTED_GET(fmi3GetUInt32, fmi3UInt32)
UNSUPPORTED_GET(fmi3GetInt64, fmi3Int64)
UNSUPPORTED_GET(fmi3GetUInt64, fmi3UInt64)
UNSUPPORTED_SET(fmi3SetFloat32, fmi3Float32)
UNSUPPORTED_SET(fmi3SetInt8, fmi3Int8)
UNSUPPORTED_SET(fmi3SetUInt8, fmi3UInt8)
UNSUPPORTED_SET(fmi3SetInt16, fmi3Int16)
UNSUPPORTED_SET(fmi3SetUInt16, fmi3UInt16)
UNSUPPORTED_SET(fmi3SetUInt32, fmi3UInt32)
UNSUPPORTED_SET(fmi3SetInt64, fmi3Int64)
UNSUPPORTED_SET(fmi3SetUInt64, fmi3UInt64)
UNSUPPORTED_SET(fmi3SetString, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues)
{
    if (nvr == 0) {
        return fmi3OK;
    }
    NOPE("fmi3GetBinary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    if (nvr == 0) {
        return fmi3OK;
    }
    NOPE("fmi3SetBinary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
{
    NOPE("fmi3GetClock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    NOPE("fmi3SetClock");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    NOPE("fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    NOPE("fmi3GetVariableDependencies");
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) { NOPE("fmi3GetFMUState"); }
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) { NOPE("fmi3SetFMUState"); }
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) { NOPE("fmi3FreeFMUState"); }

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    NOPE("fmi3SerializedFMUStateSize");
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    NOPE("fmi3SerializeFMUState");
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    NOPE("fmi3DeserializeFMUState");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity)
{
    NOPE("fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    NOPE("fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { NOPE("fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { NOPE("fmi3ExitConfigurationMode"); }

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    NOPE("fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    NOPE("fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[])
{
    NOPE("fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    NOPE("fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[])
{
    NOPE("fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    NOPE("fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[])
{
    NOPE("fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    NOPE("fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { NOPE("fmi3EvaluateDiscreteStates"); }

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    NOPE("fmi3UpdateDiscreteStates");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { NOPE("fmi3EnterContinuousTimeMode"); }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    NOPE("fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { NOPE("fmi3SetTime"); }

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    NOPE("fmi3SetContinuousStates");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    NOPE("fmi3GetContinuousStateDerivatives");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    NOPE("fmi3GetEventIndicators");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    NOPE("fmi3GetContinuousStates");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    NOPE("fmi3GetNominalsOfContinuousStates");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    NOPE("fmi3GetNumberOfEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    NOPE("fmi3GetNumberOfContinuousStates");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    NOPE("fmi3GetOutputDerivatives");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    NOPE("fmi3ActivateModelPartition");
}

#pragma GCC diagnostic pop
