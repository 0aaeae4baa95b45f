/*
 * AlphaBetaObserver: a fixed-gain alpha-beta observer of the swing angle, as
 * an FMI 2.0 co-simulation FMU in plain C (no Python anywhere), with the
 * ports of the project's estimators, so that it can take the estimator's
 * place in the system (cosim/run.py --swap estimator=AlphaBetaObserver.fmu).
 *
 *   parameters  alpha (vr 0), beta (vr 1), both dimensionless
 *   input       phi_l_meas (vr 2, rad)
 *   outputs     phi_l_hat (vr 3, rad), phi_l_dot_hat (vr 4, rad/s)
 *
 * fmi2ExitInitializationMode starts the estimate at the first measurement,
 * x = y, v = 0.  fmi2DoStep(t, h), with the measurement y of t + h as input:
 *     x = x + v h;  r = y - x;  x = x + alpha r;  v = v + (beta / h) r
 *
 * Errors (a gain out of range, a non-finite input, a step size <= 0) are
 * logged with status fmi2Error and the call returns fmi2Error.
 *
 *     gcc -shared -fPIC -O2 -ffp-contract=off -I <fmpy>/c-code AlphaBetaObserver.c -o AlphaBetaObserver.so
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define GUID "{4d1f6c1e-8a51-4e44-9b0c-a1fa7be7a0b5}"

enum { VR_ALPHA, VR_BETA, VR_PHI_L_MEAS, VR_PHI_L_HAT, VR_PHI_L_DOT_HAT, N_VARS };
static const double DEFAULTS[N_VARS] = {0.3, 0.05, 0.0, 0.0, 0.0};

typedef enum { INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED, FAILED } Phase;

typedef struct {
    double v[N_VARS];
    Phase phase;
    char *name;
    fmi2CallbackFunctions cb;
    int logging;
} Observer;

static void logf_(Observer *o, fmi2Status status, const char *category, const char *fmt, double value) {
    if (!o->cb.logger) return;
    if (status == fmi2OK && !o->logging) return;
    o->cb.logger(o->cb.componentEnvironment, o->name, status, category, fmt, value);
}

static fmi2Status fail(Observer *o, const char *fmt, double value) {
    logf_(o, fmi2Error, "logStatusError", fmt, value);
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation; (void)visible;
    const char *name = instanceName ? instanceName : "AlphaBetaObserver";
    if (fmuType != fmi2CoSimulation || !fmuGUID || strcmp(fmuGUID, GUID) != 0) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              fmuType != fmi2CoSimulation ? "only co-simulation is supported"
                                                          : "wrong GUID: this binary is " GUID);
        return NULL;
    }
    Observer *o = (Observer *)calloc(1, sizeof *o);
    if (!o) return NULL;
    o->name = (char *)malloc(strlen(name) + 1);
    if (!o->name) { free(o); return NULL; }
    strcpy(o->name, name);
    if (functions) o->cb = *functions;
    o->logging = loggingOn;
    memcpy(o->v, DEFAULTS, sizeof o->v);
    o->phase = INSTANTIATED;
    return o;
}

void fmi2FreeInstance(fmi2Component c) {
    Observer *o = (Observer *)c;
    if (!o) return;
    free(o->name);
    free(o);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    (void)n; (void)categories;
    ((Observer *)c)->logging = on;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDefined, fmi2Real stop) {
    (void)tolDefined; (void)tol; (void)start; (void)stopDefined; (void)stop;
    Observer *o = (Observer *)c;
    return o->phase == INSTANTIATED ? fmi2OK : fail(o, "fmi2SetupExperiment: not in the instantiated state", 0);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Observer *o = (Observer *)c;
    if (o->phase != INSTANTIATED) return fail(o, "fmi2EnterInitializationMode: not in the instantiated state", 0);
    o->phase = INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Observer *o = (Observer *)c;
    if (o->phase != INITIALIZATION) return fail(o, "fmi2ExitInitializationMode: not in initialization mode", 0);
    double alpha = o->v[VR_ALPHA], beta = o->v[VR_BETA], y = o->v[VR_PHI_L_MEAS];
    if (!(alpha > 0.0 && alpha <= 1.0)) { o->phase = FAILED; return fail(o, "invalid parameter: alpha must be in (0, 1], got %g", alpha); }
    if (!(beta > 0.0 && beta < 2.0)) { o->phase = FAILED; return fail(o, "invalid parameter: beta must be in (0, 2), got %g", beta); }
    if (!isfinite(y)) { o->phase = FAILED; return fail(o, "input phi_l_meas must be finite, got %g", y); }
    o->v[VR_PHI_L_HAT] = y;
    o->v[VR_PHI_L_DOT_HAT] = 0.0;
    o->phase = STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ((Observer *)c)->phase = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Observer *o = (Observer *)c;
    memcpy(o->v, DEFAULTS, sizeof o->v);
    o->phase = INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Observer *o = (Observer *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VARS) return fail(o, "fmi2GetReal: no Real variable with value reference %g", (double)vr[i]);
        value[i] = o->v[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Observer *o = (Observer *)c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case VR_ALPHA:
        case VR_BETA:
            if (o->phase != INSTANTIATED && o->phase != INITIALIZATION)
                return fail(o, "fmi2SetReal: the parameter with value reference %g is fixed after initialization", (double)vr[i]);
            break;
        case VR_PHI_L_MEAS:
            break;
        default:
            return fail(o, "fmi2SetReal: value reference %g is not a parameter or input", (double)vr[i]);
        }
        o->v[vr[i]] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)t; (void)noSetFMUStatePriorToCurrentPoint;
    Observer *o = (Observer *)c;
    if (o->phase != STEPPING) return fail(o, "fmi2DoStep: not in step mode (initialization failed or not done)", 0);
    if (!(h > 0.0)) return fail(o, "fmi2DoStep: the step size must be > 0, got %g", h);
    double y = o->v[VR_PHI_L_MEAS];
    if (!isfinite(y)) return fail(o, "input phi_l_meas must be finite, got %g", y);
    double x = o->v[VR_PHI_L_HAT], v = o->v[VR_PHI_L_DOT_HAT];
    x = x + v * h;
    double r = y - x;
    x = x + o->v[VR_ALPHA] * r;
    v = v + (o->v[VR_BETA] / h) * r;
    o->v[VR_PHI_L_HAT] = x;
    o->v[VR_PHI_L_DOT_HAT] = v;
    return fmi2OK;
}

/* No Integer, Boolean or String variables. */
#define NONE_OF(type, kind)                                                               \
    fmi2Status fmi2Get##kind(fmi2Component c, const fmi2ValueReference vr[], size_t n, type v[]) { \
        (void)vr; (void)v;                                                                      \
        return n ? fail((Observer *)c, "fmi2Get" #kind ": there are no " #kind " variables", 0) : fmi2OK; \
    }                                                                                           \
    fmi2Status fmi2Set##kind(fmi2Component c, const fmi2ValueReference vr[], size_t n, const type v[]) { \
        (void)vr; (void)v;                                                                      \
        return n ? fail((Observer *)c, "fmi2Set" #kind ": there are no " #kind " variables", 0) : fmi2OK; \
    }
NONE_OF(fmi2Integer, Integer)
NONE_OF(fmi2Boolean, Boolean)
NONE_OF(fmi2String, String)

/* Capabilities the modelDescription does not claim. */
#define UNSUPPORTED(name) return fail((Observer *)c, #name " is not supported", 0)
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; UNSUPPORTED(fmi2GetFMUstate); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; UNSUPPORTED(fmi2SetFMUstate); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; UNSUPPORTED(fmi2FreeFMUstate); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { (void)s; (void)n; UNSUPPORTED(fmi2SerializedFMUstateSize); }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { (void)s; (void)b; (void)n; UNSUPPORTED(fmi2SerializeFMUstate); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { (void)b; (void)n; (void)s; UNSUPPORTED(fmi2DeSerializeFMUstate); }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[],
                                        size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; UNSUPPORTED(fmi2GetDirectionalDerivative);
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v; UNSUPPORTED(fmi2SetRealInputDerivatives);
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v; UNSUPPORTED(fmi2GetRealOutputDerivatives);
}
fmi2Status fmi2CancelStep(fmi2Component c) { UNSUPPORTED(fmi2CancelStep); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { (void)k; (void)v; UNSUPPORTED(fmi2GetStatus); }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { (void)k; (void)v; UNSUPPORTED(fmi2GetRealStatus); }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { (void)k; (void)v; UNSUPPORTED(fmi2GetIntegerStatus); }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { (void)k; (void)v; UNSUPPORTED(fmi2GetBooleanStatus); }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { (void)k; (void)v; UNSUPPORTED(fmi2GetStringStatus); }
