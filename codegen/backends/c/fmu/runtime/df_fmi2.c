/* df_fmi2.c - the FMI 2.0 co-simulation interface of a Dualflow FMU (docs/fmu.md) over
 * the core of df_fmu.h. The instance is allocated once, by fmi2Instantiate, with the
 * environment's allocateMemory; fmi2DoStep allocates nothing. */
#include <stdio.h>
#include <string.h>

#include "df_fmu.h"
#include "df_fmu_model.h"
#include "fmi2Functions.h"

enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR };

typedef struct {
    df_fmu F;
    fmi2CallbackFunctions cb;
    int state;
    int logging;
    char name[128];
} inst2;

static void say(inst2 *c, fmi2Status status, const char *category, const char *text)
{
    if (c->cb.logger != NULL && (c->logging || status != fmi2OK)) {
        c->cb.logger(c->cb.componentEnvironment, c->name, status, category, "%s", text);
    }
}

static fmi2Status fail(inst2 *c, const char *text)
{
    say(c, fmi2Error, "logStatusError", text);
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    (void)nCategories;
    (void)categories;
    ((inst2 *)c)->logging = loggingOn != fmi2False;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    inst2 *c;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        return NULL;
    }
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, DFM_GUID) != 0) {
        if (functions->logger != NULL) {
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "%s", fmuType != fmi2CoSimulation ? "this FMU is for co-simulation only"
                                                                : "the GUID is not this FMU's");
        }
        return NULL;
    }
    c = (inst2 *)functions->allocateMemory(1, sizeof(inst2));
    if (c == NULL) {
        return NULL;
    }
    memset(c, 0, sizeof *c);
    c->cb = *functions;
    c->logging = loggingOn != fmi2False;
    (void)snprintf(c->name, sizeof c->name, "%s", instanceName != NULL ? instanceName : "");
    df_fmu_reset(&c->F);
    c->state = ST_INSTANTIATED;
    return c;
}

void fmi2FreeInstance(fmi2Component c)
{
    inst2 *x = (inst2 *)c;
    if (x != NULL) {
        x->cb.freeMemory(x);
    }
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (startTime != 0.0) {
        return fail((inst2 *)c, "the controller starts at time 0");
    }
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    inst2 *x = (inst2 *)c;
    if (x->state != ST_INSTANTIATED) {
        return fail(x, "fmi2EnterInitializationMode out of order");
    }
    x->state = ST_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    inst2 *x = (inst2 *)c;
    if (x->state != ST_INIT) {
        return fail(x, "fmi2ExitInitializationMode out of order");
    }
    if (df_fmu_start(&x->F) < 0) {
        x->state = ST_ERROR;
        return fail(x, x->F.msg);
    }
    x->state = ST_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    ((inst2 *)c)->state = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    inst2 *x = (inst2 *)c;
    df_fmu_reset(&x->F);
    x->state = ST_INSTANTIATED;
    return fmi2OK;
}

#define GETTER(NAME, T, CT, FN)                                                                 \
    fmi2Status NAME(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, T value[])      \
    {                                                                                           \
        inst2 *x = (inst2 *)c;                                                                  \
        size_t i;                                                                               \
        for (i = 0; i < nvr; i++) {                                                             \
            CT v;                                                                               \
            if (FN(&x->F, vr[i], &v) < 0) {                                                     \
                return fail(x, x->F.msg);                                                       \
            }                                                                                   \
            value[i] = (T)v;                                                                    \
        }                                                                                       \
        return fmi2OK;                                                                          \
    }

GETTER(fmi2GetReal, fmi2Real, double, df_fmu_get_real)
GETTER(fmi2GetInteger, fmi2Integer, int32_t, df_fmu_get_int)
GETTER(fmi2GetBoolean, fmi2Boolean, bool, df_fmu_get_bool)
GETTER(fmi2GetString, fmi2String, const char *, df_fmu_get_string)

static fmi2Status settable(inst2 *x)
{
    if (x->state == ST_TERMINATED || x->state == ST_ERROR) {
        return fail(x, "the instance is terminated");
    }
    return fmi2OK;
}

static fmi2Status set_param_ok(inst2 *x, unsigned vr)
{
    if (vr < DFM_NVARS && DFM_VARS[vr].role == DFM_PARAM && x->state == ST_STEP) {
        return fail(x, "a parameter is fixed after initialisation");
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    inst2 *x = (inst2 *)c;
    size_t i;
    if (settable(x) != fmi2OK) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        if (set_param_ok(x, vr[i]) != fmi2OK) {
            return fmi2Error;
        }
        if (df_fmu_set_real(&x->F, vr[i], value[i]) < 0) {
            return fail(x, x->F.msg);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    inst2 *x = (inst2 *)c;
    size_t i;
    if (settable(x) != fmi2OK) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        if (set_param_ok(x, vr[i]) != fmi2OK) {
            return fmi2Error;
        }
        if (df_fmu_set_int(&x->F, vr[i], (int32_t)value[i]) < 0) {
            return fail(x, x->F.msg);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    inst2 *x = (inst2 *)c;
    size_t i;
    if (settable(x) != fmi2OK) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        if (df_fmu_set_bool(&x->F, vr[i], value[i] != fmi2False) < 0) {
            return fail(x, x->F.msg);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    (void)vr;
    (void)value;
    if (nvr == 0) {
        return fmi2OK;
    }
    return fail((inst2 *)c, "no string variable is an input");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint)
{
    inst2 *x = (inst2 *)c;
    int rc;
    (void)currentCommunicationPoint;
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    if (x->state != ST_STEP) {
        return fail(x, "fmi2DoStep before initialisation ended");
    }
    rc = df_fmu_step(&x->F, communicationStepSize);
    if (rc < 0) {
        return fail(x, x->F.msg);
    }
    if (rc == 1) {
        say(x, fmi2Warning, "logStatusWarning", x->F.msg);
        return fmi2Warning;
    }
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return fail((inst2 *)c, "fmi2CancelStep: a step is never asynchronous");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return fail((inst2 *)c, "fmi2GetStatus: a step is never asynchronous");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    inst2 *x = (inst2 *)c;
    if (s != fmi2LastSuccessfulTime) {
        return fail(x, "fmi2GetRealStatus: only fmi2LastSuccessfulTime");
    }
    *value = (fmi2Real)x->F.k * DF_PROGRAM.tick;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return fail((inst2 *)c, "fmi2GetIntegerStatus: no integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    inst2 *x = (inst2 *)c;
    if (s != fmi2Terminated) {
        return fail(x, "fmi2GetBooleanStatus: only fmi2Terminated");
    }
    *value = df_fmu_finished(&x->F) ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return fail((inst2 *)c, "fmi2GetStringStatus: no string status");
}

/* not supported (canGetAndSetFMUstate, providesDirectionalDerivative, ... are false) */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s)
{
    (void)s;
    return fail((inst2 *)c, "fmi2GetFMUstate is not supported");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s)
{
    (void)s;
    return fail((inst2 *)c, "fmi2SetFMUstate is not supported");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s)
{
    (void)s;
    return fail((inst2 *)c, "fmi2FreeFMUstate is not supported");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size)
{
    (void)s;
    (void)size;
    return fail((inst2 *)c, "fmi2SerializedFMUstateSize is not supported");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte out[], size_t size)
{
    (void)s;
    (void)out;
    (void)size;
    return fail((inst2 *)c, "fmi2SerializeFMUstate is not supported");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte in[], size_t size, fmi2FMUstate *s)
{
    (void)in;
    (void)size;
    (void)s;
    return fail((inst2 *)c, "fmi2DeSerializeFMUstate is not supported");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                        fmi2Real dz[])
{
    (void)u;
    (void)nu;
    (void)z;
    (void)nz;
    (void)dv;
    (void)dz;
    return fail((inst2 *)c, "fmi2GetDirectionalDerivative is not supported");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fail((inst2 *)c, "fmi2SetRealInputDerivatives is not supported");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fail((inst2 *)c, "fmi2GetRealOutputDerivatives is not supported");
}
