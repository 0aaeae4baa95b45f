/*
 * LqrController: a discrete LQR about hover for the planar quadcopter with a
 * cable-suspended payload, as an FMI 2.0 co-simulation FMU in plain C, the
 * way a C code generator exports one: no Python, no project code.
 *
 * Inputs (value references 0-13): the measured state x_Q, z_Q, vx_Q, vz_Q,
 * theta, omega_y, the swing phi_l, phi_l_dot (from the estimator) and the
 * commanded trajectory x_d, z_d, vx_d, vz_d, ax_d, az_d.  Unconnected, the
 * trajectory inputs keep their start values 0: the controller then holds
 * hover at the origin.  Outputs: u1 (14), tau_y (15).  Parameters: m_Q (16),
 * m_l (17), g (18), used by the feedforward.
 *
 * The law, with a = ax_d / g (the pitch and swing of a steady acceleration):
 *     e   = (x_Q - x_d, z_Q - z_d, phi_l - a, theta - a,
 *            vx_Q - vx_d, vz_Q - vz_d, phi_l_dot, omega_y)
 *     u1    = (m_Q + m_l)(g + az_d) - K[0] e
 *     tau_y =                       - K[1] e
 * K comes from lqr_gains.py (scipy's discrete Riccati solver on the model
 * linearized about hover; see there) through lqr_gains.h.
 *
 * The outputs are computed from the inputs at the end of each step
 * (fmi2DoStep) and on leaving initialization: the host holds them over the
 * next step.  A non-finite input, a parameter out of range or a step size
 * <= 0 is logged and returns fmi2Error.
 *
 *     gcc -shared -fPIC -O2 -I <fmpy>/c-code LqrController.c -o LqrController.so -lm
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "lqr_gains.h"

#define GUID "{b6f0a3de-2c61-4f0e-9d7a-5e1c3b8f2a47}"

enum {
    X_Q, Z_Q, VX_Q, VZ_Q, THETA, OMEGA_Y, PHI_L, PHI_L_DOT, X_D, Z_D, VX_D, VZ_D, AX_D, AZ_D,
    U1, TAU_Y, M_Q, M_L, G, N_VR
};
#define N_INPUTS 14
static const char *NAMES[N_VR] = {
    "x_Q", "z_Q", "vx_Q", "vz_Q", "theta", "omega_y", "phi_l", "phi_l_dot", "x_d", "z_d", "vx_d", "vz_d",
    "ax_d", "az_d", "u1", "tau_y", "m_Q", "m_l", "g"};
/* start values, as in modelDescription.xml: hover thrust of the paper's masses */
static const double START[N_VR] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 14.715, 0, 1.0, 0.5, 9.81};

typedef enum { INSTANTIATED, INITIALIZING, STEPPING, TERMINATED, BROKEN } Mode;

typedef struct {
    double value[N_VR];
    Mode mode;
    int logging;
    char name[64];
    fmi2CallbackFunctions callbacks;
} Controller;

static fmi2Status error(Controller *c, const char *fmt, ...) {
    char text[256];
    va_list args;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    /* The text is the message itself, without arguments: a host that does not
     * format it (fmpy's Python logger) shows it whole.  It holds no '%'. */
    if (c->callbacks.logger)
        c->callbacks.logger(c->callbacks.componentEnvironment, c->name, fmi2Error, "logStatusError", text);
    return fmi2Error;
}

/* The control law: the outputs from the current inputs and parameters. */
static fmi2Status control(Controller *c) {
    double *v = c->value;
    for (int i = 0; i < N_INPUTS; i++)
        if (!isfinite(v[i])) return error(c, "input %s must be finite, got %g", NAMES[i], v[i]);
    double a = v[AX_D] / v[G];
    double e[8] = {v[X_Q] - v[X_D], v[Z_Q] - v[Z_D], v[PHI_L] - a, v[THETA] - a,
                   v[VX_Q] - v[VX_D], v[VZ_Q] - v[VZ_D], v[PHI_L_DOT], v[OMEGA_Y]};
    double u[2] = {(v[M_Q] + v[M_L]) * (v[G] + v[AZ_D]), 0.0};
    for (int row = 0; row < 2; row++)
        for (int col = 0; col < 8; col++) u[row] -= K[row][col] * e[col];
    v[U1] = u[0];
    v[TAU_Y] = u[1];
    return fmi2OK;
}

static fmi2Status check_parameters(Controller *c) {
    const double *v = c->value;
    if (!(v[M_Q] > 0 && isfinite(v[M_Q]))) return error(c, "parameter %s must be > 0, got %g", "m_Q", v[M_Q]);
    if (!(v[M_L] >= 0 && isfinite(v[M_L]))) return error(c, "parameter %s must be >= 0, got %g", "m_l", v[M_L]);
    if (!(v[G] > 0 && isfinite(v[G]))) return error(c, "parameter %s must be > 0, got %g", "g", v[G]);
    return fmi2OK;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation; (void)visible;
    const char *problem = fmuType != fmi2CoSimulation ? "LqrController is a co-simulation FMU only"
                          : (!fmuGUID || strcmp(fmuGUID, GUID) != 0) ? "GUID does not match this binary's " GUID
                          : NULL;
    if (problem) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "LqrController",
                              fmi2Error, "logStatusError", problem);
        return NULL;
    }
    Controller *c = calloc(1, sizeof *c);
    if (!c) return NULL;
    snprintf(c->name, sizeof c->name, "%s", instanceName ? instanceName : "LqrController");
    if (functions) c->callbacks = *functions;
    c->logging = loggingOn;
    memcpy(c->value, START, sizeof c->value);
    c->mode = INSTANTIATED;
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    (void)n; (void)categories;
    ((Controller *)c)->logging = on;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)startTime; (void)stopTimeDefined; (void)stopTime;
    Controller *s = c;
    return s->mode == INSTANTIATED ? fmi2OK : error(s, "fmi2SetupExperiment: not in the instantiated state");
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Controller *s = c;
    if (s->mode != INSTANTIATED) return error(s, "fmi2EnterInitializationMode: not in the instantiated state");
    s->mode = INITIALIZING;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Controller *s = c;
    if (s->mode != INITIALIZING) return error(s, "fmi2ExitInitializationMode: not in initialization mode");
    fmi2Status status = check_parameters(s);
    if (status == fmi2OK) status = control(s);
    s->mode = status == fmi2OK ? STEPPING : BROKEN;
    return status;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ((Controller *)c)->mode = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Controller *s = c;
    memcpy(s->value, START, sizeof s->value);
    s->mode = INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Controller *s = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VR) return error(s, "fmi2GetReal: no variable with value reference %u", (unsigned)vr[i]);
        value[i] = s->value[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Controller *s = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VR || vr[i] == U1 || vr[i] == TAU_Y)
            return error(s, "fmi2SetReal: value reference %u is not an input or a parameter", (unsigned)vr[i]);
        if (vr[i] >= M_Q && s->mode != INSTANTIATED && s->mode != INITIALIZING)
            return error(s, "fmi2SetReal: parameter %s is fixed after initialization", NAMES[vr[i]]);
        s->value[vr[i]] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    (void)currentCommunicationPoint; (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    Controller *s = c;
    if (s->mode != STEPPING) return error(s, "fmi2DoStep: not initialized (or initialization failed)");
    if (!(communicationStepSize > 0))
        return error(s, "fmi2DoStep: the step size must be > 0, got %g", communicationStepSize);
    return control(s);
}

/* The FMU has Real variables only. */
#define NO_VARIABLES(Kind, Type)                                                                          \
    fmi2Status fmi2Get##Kind(fmi2Component c, const fmi2ValueReference vr[], size_t n, Type value[]) {   \
        (void)vr; (void)value;                                                                            \
        return n ? error(c, "fmi2Get" #Kind ": the FMU has no variables of this type") : fmi2OK; \
    }                                                                                                     \
    fmi2Status fmi2Set##Kind(fmi2Component c, const fmi2ValueReference vr[], size_t n, const Type value[]) { \
        (void)vr; (void)value;                                                                            \
        return n ? error(c, "fmi2Set" #Kind ": the FMU has no variables of this type") : fmi2OK; \
    }
NO_VARIABLES(Integer, fmi2Integer)
NO_VARIABLES(Boolean, fmi2Boolean)
NO_VARIABLES(String, fmi2String)

/* What the modelDescription does not claim (canGetAndSetFMUstate="false", ...). */
#define NOT_SUPPORTED(function) return error(c, #function " is not supported by LqrController")
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) { (void)state; NOT_SUPPORTED(fmi2GetFMUstate); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) { (void)state; NOT_SUPPORTED(fmi2SetFMUstate); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) { (void)state; NOT_SUPPORTED(fmi2FreeFMUstate); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)state; (void)size; NOT_SUPPORTED(fmi2SerializedFMUstateSize);
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    (void)state; (void)bytes; (void)size; NOT_SUPPORTED(fmi2SerializeFMUstate);
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    (void)bytes; (void)size; (void)state; NOT_SUPPORTED(fmi2DeSerializeFMUstate);
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknown[], size_t nUnknown,
                                        const fmi2ValueReference known[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)unknown; (void)nUnknown; (void)known; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    NOT_SUPPORTED(fmi2GetDirectionalDerivative);
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value; NOT_SUPPORTED(fmi2SetRealInputDerivatives);
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value; NOT_SUPPORTED(fmi2GetRealOutputDerivatives);
}
fmi2Status fmi2CancelStep(fmi2Component c) { NOT_SUPPORTED(fmi2CancelStep); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value; NOT_SUPPORTED(fmi2GetStatus);
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    (void)s; (void)value; NOT_SUPPORTED(fmi2GetRealStatus);
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value; NOT_SUPPORTED(fmi2GetIntegerStatus);
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s; (void)value; NOT_SUPPORTED(fmi2GetBooleanStatus);
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value; NOT_SUPPORTED(fmi2GetStringStatus);
}
