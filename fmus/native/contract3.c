/*
 * The FMI 3.0 contract layer: what every FMI 3.0 FMU of the build
 * (build/fmus3) puts in front of pythonfmu3's library, so that any host,
 * however it calls, gets what FMI 3.0.2 promises for co-simulation (section
 * 4.3, the co-simulation state machine), with the guarantees contract.c
 * gives the FMI 2.0 FMUs.
 *
 * build_fmus.py renames pythonfmu3's library to <id><CONTRACT_INNER_SUFFIX>
 * and compiles this file, with the FMU's own table (contract_table.h, from
 * the modelDescription the build wrote) and python_loader.c, into
 * binaries/x86_64-linux/<id>.so.  For each instance it
 *
 *   - tracks the state (instantiated, initialization mode, step mode,
 *     terminated, error, fatal) and answers a call that state does not allow
 *     with fmi3Error and one message naming the function and the state,
 *     without calling the inner library.  Configuration, reconfiguration,
 *     event, intermediate update and clock activation modes are never
 *     entered: these FMUs have no structural parameters, no event mode
 *     (hasEventMode is false, so fmi3InstantiateCoSimulation refuses
 *     eventModeUsed), no intermediate update and no clocks;
 *   - checks every value reference (FMI 3.0: unique over all types), its
 *     type, nValues (one per reference: every variable is a scalar), and what
 *     causality and variability allow to be set in the current state, before
 *     anything is forwarded (a set call is refused whole, never in part);
 *     the types the FMU has none of (Float32, Int8, ..., Binary, Clock) are
 *     refused here too: pythonfmu3 throws a C++ exception out of an extern "C"
 *     function for some of them, which aborts the host;
 *   - checks every step: finite, > 0, at most CONTRACT_MAX_STEP, starting
 *     where the previous one ended;
 *   - passes fmi3EnterInitializationMode's startTime on to the model as the
 *     value of the independent variable (pythonfmu3 drops it);
 *   - sees every error the inner library logs, whatever the host's logging
 *     setting (the inner instance logs everything to this layer, which
 *     passes errors always, the rest when logging is on, by category); a call
 *     during which an error was logged returns fmi3Error, because pythonfmu3
 *     returns fmi3OK from every call but fmi3DoStep whatever its slave did
 *     (fmus/fmi3_slave.py logs its errors instead of raising);
 *   - moves to the error state whenever it returns fmi3Error, from which only
 *     getters (for diagnosis), FMU state functions, fmi3Reset and
 *     fmi3FreeInstance are accepted;
 *   - holds the inputs and outputs of the Python component in C once its
 *     slave has attached to them (the exchange, as contract.c's), so that
 *     the host's fmi3Set* and fmi3Get* of a step do not enter Python at all;
 *   - wraps the inner FMU state with its own (state machine state, clock),
 *     refuses pointers it did not hand out, and frames serialized states with
 *     a checked header (magic, instantiation token, length, checksum).
 *
 * contract_common.h: what this layer shares with contract.c (logging,
 * refusals, the checks of sets and steps, FMU states and their framing).
 * python_loader.c: the libpython search in hosts without Python, and the
 * shutdown order (pythonfmu3's finalizePythonInterpreter, like pythonfmu's,
 * must run before its library's static destructors).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "python_loader.h"

typedef enum {
    T_FLOAT32, T_FLOAT64, T_INT8, T_UINT8, T_INT16, T_UINT16, T_INT32, T_UINT32, T_INT64, T_UINT64, T_BOOLEAN,
    T_STRING, T_BINARY, T_CLOCK, T_ENUMERATION, N_TYPES
} VariableType;
typedef enum { C_PARAMETER, C_CALCULATED_PARAMETER, C_INPUT, C_OUTPUT, C_LOCAL, C_INDEPENDENT,
               C_STRUCTURAL_PARAMETER } Causality;
typedef enum { V_CONSTANT, V_FIXED, V_TUNABLE, V_DISCRETE, V_CONTINUOUS } Variability;

typedef struct {
    VariableType type;
    fmi3ValueReference vr;
    Causality causality;
    Variability variability;
    const char *name;
    int slot; /* its place in the exchange's block (see below); -1: not exchanged */
} ContractVariable;

/* CONTRACT_IDENTIFIER, CONTRACT_TOKEN, CONTRACT_INNER_SUFFIX, CONTRACT_MAX_STEP, CONTRACT_TIME_VR,
   CONTRACT_N_REAL_IN, CONTRACT_N_REAL_OUT, CONTRACT_N_INT_IN, CONTRACT_N_INT_OUT,
   CONTRACT_VARIABLES (sorted by value reference), CONTRACT_CATEGORIES. */
#include "contract_table.h"

typedef enum {
    INSTANTIATED = 1 << 0,
    INITIALIZATION_MODE = 1 << 1,
    STEP_MODE = 1 << 2,
    TERMINATED = 1 << 3,
    ERROR_STATE = 1 << 4,
    FATAL_STATE = 1 << 5,
} State;

/* Where each function may be called (FMI 3.0.2, section 4.3, restricted to
   the states these FMUs can reach; see the top of this file). */
#define ANY_BUT_FATAL (INSTANTIATED | INITIALIZATION_MODE | STEP_MODE | TERMINATED | ERROR_STATE)
#define MASK_SetDebugLogging ANY_BUT_FATAL
#define MASK_EnterInitializationMode INSTANTIATED
#define MASK_ExitInitializationMode INITIALIZATION_MODE
#define MASK_Terminate STEP_MODE
#define MASK_Reset ANY_BUT_FATAL
#define MASK_Get (INITIALIZATION_MODE | STEP_MODE | TERMINATED | ERROR_STATE)
#define MASK_Set (INSTANTIATED | INITIALIZATION_MODE | STEP_MODE)
#define MASK_FMUState ANY_BUT_FATAL
#define MASK_DoStep STEP_MODE
#define MASK_EnterStepMode 0 /* event mode only */
#define MASK_EnterEventMode 0 /* eventModeUsed only */
#define MASK_ConfigurationMode 0 /* structural parameters only */
#define MASK_Derivatives (INITIALIZATION_MODE | STEP_MODE | TERMINATED | ERROR_STATE)

static const char *state_name(int state) {
    switch (state) {
    case INSTANTIATED: return "instantiated";
    case INITIALIZATION_MODE: return "initialization mode";
    case STEP_MODE: return "step mode";
    case TERMINATED: return "terminated";
    case ERROR_STATE: return "error";
    case FATAL_STATE: return "fatal";
    default: return "unknown";
    }
}

#define STATE_MAGIC 0x51503353u /* "QP3S" */

/* The exchange, as contract.c's (see "The exchange" there): once the
   Python slave has attached (fmus/fmi3_slave.py, at the end of its
   initialization), the values of its inputs and outputs live here, Float64
   in the real blocks, Int32 and Boolean in the int ones.  `attached` is 0
   until the slave attaches and again after fmi3Reset or the restoring of a
   state from before initialization ended. */
#define AT_LEAST_1(n) ((n) > 0 ? (n) : 1)
typedef struct {
    int attached;
    double real_in[AT_LEAST_1(CONTRACT_N_REAL_IN)], real_out[AT_LEAST_1(CONTRACT_N_REAL_OUT)];
    int int_in[AT_LEAST_1(CONTRACT_N_INT_IN)], int_out[AT_LEAST_1(CONTRACT_N_INT_OUT)];
} Exchange;

/* What contract_common.h needs (see its top). */
typedef fmi3Status Status;
typedef fmi3Instance InnerInstance;
typedef fmi3FMUState InnerState;
#define STATUS_OK fmi3OK
#define STATUS_WARNING fmi3Warning
#define STATUS_ERROR fmi3Error
#define STATUS_FATAL fmi3Fatal
#define EXIT_INITIALIZATION "fmi3ExitInitializationMode"
#define STATE_WORD "FMUState"
#define CONTRACT_ID CONTRACT_TOKEN
#define CONTRACT_ID_WORD "instantiation token"
#define SERIAL_MAGIC "QPFMU3S1"
#define INSTANCE_ARG instance
#define FREE_INNER_STATE(s, p) \
    do { if ((s)->FreeFMUState) (s)->FreeFMUState((s)->inner, (p)); } while (0)
#define INNER_FUNCTIONS(F)                                                                                    \
    F(FreeInstance) F(EnterInitializationMode) F(ExitInitializationMode) F(Terminate) F(Reset) F(GetFloat64) \
    F(GetInt32) F(GetBoolean) F(SetFloat64) F(SetInt32) F(SetBoolean) F(GetFMUState) F(SetFMUState)          \
    F(FreeFMUState) F(SerializedFMUStateSize) F(SerializeFMUState) F(DeserializeFMUState) F(DoStep)
#define DECLARE(name) fmi3##name##TYPE *name;
/* Instance: its common part in contract_common.h, then these. */
#define INSTANCE_FIELDS                                       \
    Exchange exchange;                                        \
    fmi3InstanceEnvironment env; /* the host's */             \
    fmi3LogMessageCallback logger;                            \
    INNER_FUNCTIONS(DECLARE)
#include "contract_common.h"
#undef DECLARE

/* -- logging ------------------------------------------------------------------------------ */

static void inner_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    Instance *s = (Instance *)env;
    if (!s) return;
    if (status >= fmi3Error) s->error_logged = 1;
    if (s->logger && message && reaches_host(s, status, category))
        s->logger(s->env, status, category ? category : "", message);
}

static void host_log(Instance *s, fmi3Status status, const char *category, const char *text) {
    if (s->logger) s->logger(s->env, status, category, text);
}

/* pythonfmu3's messages reach the host as they are logged. */
static void pass_on_held(Instance *s, fmi3Status outcome) {
    (void)s;
    (void)outcome;
}

/* -- variables ------------------------------------------------------------------------------ */

static const char *type_name(VariableType t) {
    static const char *names[] = {"Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
                                  "Int64", "UInt64", "Boolean", "String", "Binary", "Clock", "Enumeration"};
    return t < N_TYPES ? names[t] : "?";
}

static const ContractVariable *find_variable(fmi3ValueReference vr) {
    size_t lo = 0, hi = N_VARIABLES;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (CONTRACT_VARIABLES[mid].vr < vr) lo = mid + 1;
        else hi = mid;
    }
    return lo < N_VARIABLES && CONTRACT_VARIABLES[lo].vr == vr ? &CONTRACT_VARIABLES[lo] : NULL;
}

/* 1 if every value reference is a scalar variable of `type` and nValues is their number; else refuse. */
static int known(Instance *s, const char *function, VariableType type, const fmi3ValueReference vr[], size_t n,
                 const void *values, size_t n_values) {
    if (n_values != n)
        return refuse(s, "%s: nValues is %zu, but the %zu value references are of scalars: %zu values", function,
                      n_values, n, n), 0;
    if (n == 0) return 1;
    if (!vr || !values)
        return refuse(s, "%s: %s is NULL for %zu values", function, vr ? "the value array" : "the value reference array",
                      n), 0;
    for (size_t i = 0; i < n; i++) {
        const ContractVariable *v = find_variable(vr[i]);
        if (!v)
            return refuse(s, "%s: unknown value reference %u (this FMU has no variable with it)", function,
                          (unsigned)vr[i]), 0;
        if (v->type != type)
            return refuse(s, "%s: value reference %u is the %s variable '%s', not a%s %s", function, (unsigned)vr[i],
                          type_name(v->type), v->name, type == T_INT32 || type == T_INT8 || type == T_INT16 ||
                          type == T_INT64 ? "n" : "", type_name(type)), 0;
    }
    return 1;
}

static const ContractVariable *variable_of(VariableType type, unsigned vr) {
    (void)type; /* value references are unique over all types */
    return find_variable(vr);
}

/* -- instantiation -------------------------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

static void tell_host(fmi3LogMessageCallback logger, fmi3InstanceEnvironment env, const char *text) {
    if (logger) logger(env, fmi3Error, "logStatusError", text);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    char path[4096], text[8192];
    (void)earlyReturnAllowed; /* allowed, never used: no step returns early */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    if (!instantiationToken || strcmp(instantiationToken, CONTRACT_TOKEN)) {
        snprintf(text, sizeof text, "fmi3InstantiateCoSimulation: instantiationToken %s is not this FMU's (%s): the "
                 "modelDescription and the binary do not belong together",
                 instantiationToken ? instantiationToken : "(NULL)", CONTRACT_TOKEN);
        tell_host(logMessage, instanceEnvironment, text);
        return NULL;
    }
    if (eventModeUsed) {
        tell_host(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation: eventModeUsed must be false: "
                  CONTRACT_IDENTIFIER " has no event mode (hasEventMode is false)");
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        tell_host(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation: " CONTRACT_IDENTIFIER
                  " provides no intermediate update (nRequiredIntermediateVariables must be 0)");
        return NULL;
    }
    Text resources = {{0}, 0};
    if (!resources_ok("fmi3InstantiateCoSimulation", "resourcePath", resourcePath, 0, 1, &resources)) {
        tell_host(logMessage, instanceEnvironment, resources.text);
        return NULL;
    }
    Instance *s = (Instance *)calloc(1, sizeof(Instance));
    if (!s) return NULL;
    s->env = instanceEnvironment;
    s->logger = logMessage;
    s->logging_on = loggingOn ? 1 : 0;
    s->errors_on = 1;
    Text no_python = {{0}, 0};
    if (!have_python(resourcePath, &no_python)) {
        tell_host(logMessage, instanceEnvironment, no_python.text);
        free(s);
        return NULL;
    }
    if (!inner_library_path(path, sizeof path, CONTRACT_INNER_SUFFIX) || !(s->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL))) {
        const char *error = dlerror();
        snprintf(text, sizeof text, "fmi3InstantiateCoSimulation: cannot load %s: %s", path, error ? error : "not found");
        tell_host(logMessage, instanceEnvironment, text);
        free(s);
        return NULL;
    }
    arrange_orderly_exit(s->lib);
    fmi3InstantiateCoSimulationTYPE *instantiate =
        (fmi3InstantiateCoSimulationTYPE *)dlsym(s->lib, "fmi3InstantiateCoSimulation");
#define LOAD(f) s->f = (fmi3##f##TYPE *)dlsym(s->lib, "fmi3" #f);
    INNER_FUNCTIONS(LOAD)
#undef LOAD
    if (instantiate)
        s->inner = instantiate(instanceName ? instanceName : "", instantiationToken, resourcePath, visible, fmi3True,
                               fmi3False, fmi3False, NULL, 0, s, inner_logger, NULL);
    if (!s->inner) {
        if (!s->error_logged)
            tell_host(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation: the inner library refused to "
                      "instantiate");
        free(s); /* the inner library stays loaded (python_loader.c) */
        return NULL;
    }
    s->error_logged = 0;
    s->state = INSTANTIATED;
    return s;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    tell_host(logMessage, instanceEnvironment, "fmi3InstantiateModelExchange: " CONTRACT_IDENTIFIER
              " is a co-simulation FMU only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    tell_host(logMessage, instanceEnvironment, "fmi3InstantiateScheduledExecution: " CONTRACT_IDENTIFIER
              " is a co-simulation FMU only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *s = (Instance *)instance;
    if (!s) return;
    free_inner(s);
    free(s);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    BEGIN(MASK_SetDebugLogging, "fmi3SetDebugLogging")
    return set_debug_logging(s, "fmi3SetDebugLogging", loggingOn, nCategories, categories);
}

/* -- initialization, termination ------------------------------------------------------------ */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    BEGIN(MASK_EnterInitializationMode, "fmi3EnterInitializationMode")
    if (!experiment_ok(s, "fmi3EnterInitializationMode", startTime, stopTimeDefined, stopTime)) return fmi3Error;
    fmi3Status status = judged(s, s->EnterInitializationMode(s->inner, toleranceDefined, tolerance, startTime,
                                                             stopTimeDefined, stopTime));
    if (status > fmi3Warning) return status;
    const fmi3ValueReference time_vr = CONTRACT_TIME_VR;
    fmi3Status told = judged(s, s->SetFloat64(s->inner, &time_vr, 1, &startTime, 1));
    if (told > fmi3Warning) return told;
    s->start_time = startTime;
    s->state = INITIALIZATION_MODE;
    return status > told ? status : told;
}

/* The instance whose fmi3ExitInitializationMode runs: the one its slave attaches to. */
static Instance *initializing = NULL;

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    BEGIN(MASK_ExitInitializationMode, "fmi3ExitInitializationMode")
    initializing = s;
    fmi3Status status = s->ExitInitializationMode(s->inner);
    initializing = NULL;
    return started(s, judged(s, status), STEP_MODE);
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    BEGIN(MASK_Terminate, "fmi3Terminate")
    return moved(s, judged(s, s->Terminate(s->inner)), TERMINATED);
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    BEGIN(MASK_Reset, "fmi3Reset")
    s->exchange.attached = 0; /* the slave is back to its attributes, set before initialization */
    return was_reset(s, judged(s, s->Reset(s->inner)));
}

/* -- getters and setters -------------------------------------------------------------------- */

/* With the exchange attached, exchanged variables are read and written in
   their blocks; the others (parameters, time) are forwarded one by one. */
#define EXCHANGED(Name, T, block, store)                                                                          \
    static fmi3Status exchanged_get##Name(Instance *s, const fmi3ValueReference vr[], size_t n, T values[]) {   \
        fmi3Status worst = fmi3OK;                                                                              \
        for (size_t i = 0; i < n; i++) {                                                                        \
            const ContractVariable *v = find_variable(vr[i]);                                                   \
            if (v->slot >= 0) {                                                                                 \
                values[i] = v->causality == C_INPUT ? s->exchange.block##_in[v->slot]                           \
                                                    : s->exchange.block##_out[v->slot];                         \
                continue;                                                                                       \
            }                                                                                                   \
            fmi3Status status = judged(s, s->Get##Name(s->inner, &vr[i], 1, &values[i], 1));                    \
            if (status > worst) worst = status;                                                                 \
            if (status >= fmi3Error) return status;                                                             \
        }                                                                                                       \
        return worst;                                                                                           \
    }                                                                                                           \
    static fmi3Status exchanged_set##Name(Instance *s, const fmi3ValueReference vr[], size_t n,                 \
                                          const T values[]) {                                                   \
        fmi3Status worst = fmi3OK;                                                                              \
        for (size_t i = 0; i < n; i++) {                                                                        \
            const ContractVariable *v = find_variable(vr[i]);                                                   \
            if (v->slot >= 0 && v->causality == C_INPUT) {                                                      \
                s->exchange.block##_in[v->slot] = store;                                                        \
                continue;                                                                                       \
            }                                                                                                   \
            fmi3Status status = judged(s, s->Set##Name(s->inner, &vr[i], 1, &values[i], 1));                    \
            if (status > worst) worst = status;                                                                 \
            if (status >= fmi3Error) return status;                                                             \
        }                                                                                                       \
        return worst;                                                                                           \
    }

EXCHANGED(Float64, fmi3Float64, real, values[i])
EXCHANGED(Int32, fmi3Int32, int, values[i])
EXCHANGED(Boolean, fmi3Boolean, int, values[i] ? 1 : 0)

#define GETTER(Name, T, type)                                                                                    \
    fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, T values[],      \
                             size_t nValues) {                                                                   \
        BEGIN(MASK_Get, "fmi3Get" #Name)                                                                         \
        if (!has_values(s, "fmi3Get" #Name)) return fmi3Error;                                                   \
        if (!known(s, "fmi3Get" #Name, type, vr, nvr, values, nValues)) return fmi3Error;                        \
        if (nvr == 0) return fmi3OK;                                                                             \
        if (s->exchange.attached) return exchanged_get##Name(s, vr, nvr, values);                                \
        return judged(s, s->Get##Name(s->inner, vr, nvr, values, nValues));                                     \
    }

#define SETTER(Name, T, type)                                                                                    \
    fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const T values[], \
                             size_t nValues) {                                                                   \
        BEGIN(MASK_Set, "fmi3Set" #Name)                                                                         \
        if (!known(s, "fmi3Set" #Name, type, vr, nvr, values, nValues)) return fmi3Error;                        \
        if (!settable(s, "fmi3Set" #Name, type, vr, nvr)) return fmi3Error;                                            \
        if (nvr == 0) return fmi3OK;                                                                             \
        if (s->exchange.attached) return exchanged_set##Name(s, vr, nvr, values);                                \
        return judged(s, s->Set##Name(s->inner, vr, nvr, values, nValues));                                     \
    }

GETTER(Float64, fmi3Float64, T_FLOAT64)
GETTER(Int32, fmi3Int32, T_INT32)
GETTER(Boolean, fmi3Boolean, T_BOOLEAN)
SETTER(Float64, fmi3Float64, T_FLOAT64)
SETTER(Int32, fmi3Int32, T_INT32)
SETTER(Boolean, fmi3Boolean, T_BOOLEAN)

/* -- the exchange, from the Python slave's side (fmus/io_blocks.py, through ctypes) ----------- */

/* The exchange of the instance being initialized, attached from now on;
   NULL outside fmi3ExitInitializationMode. */
void *quadpayload_exchange_attach(void) {
    if (!initializing) return NULL;
    initializing->exchange.attached = 1;
    return &initializing->exchange;
}

/* Where a block of an exchange is: 0 real inputs, 1 real outputs, 2 int inputs, 3 int outputs. */
void *quadpayload_exchange_block(void *exchange, int block) {
    Exchange *e = (Exchange *)exchange;
    switch (block) {
    case 0: return e->real_in;
    case 1: return e->real_out;
    case 2: return e->int_in;
    case 3: return e->int_out;
    default: return NULL;
    }
}

/* The slot of a variable (type 0 Float64, 1 Int32, 2 Boolean, as contract.c's Real, Integer, Boolean), -1 if
   it has none. */
int quadpayload_exchange_slot(int type, unsigned vr) {
    static const VariableType types[] = {T_FLOAT64, T_INT32, T_BOOLEAN};
    if (type < 0 || type > 2) return -1;
    const ContractVariable *v = find_variable(vr);
    return v && v->type == types[type] ? v->slot : -1;
}

/* The types this FMU has no variable of: `known` names what the reference is. */
#define NO_GETTER(Name, T, type)                                                                                 \
    fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, T values[],      \
                             size_t nValues) {                                                                   \
        BEGIN(MASK_Get, "fmi3Get" #Name)                                                                         \
        if (!known(s, "fmi3Get" #Name, type, vr, nvr, values, nValues)) return fmi3Error;                        \
        return nvr == 0 ? fmi3OK : fmi3Error;                                                                    \
    }
#define NO_SETTER(Name, T, type)                                                                                 \
    fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const T values[], \
                             size_t nValues) {                                                                   \
        BEGIN(MASK_Set, "fmi3Set" #Name)                                                                         \
        if (!known(s, "fmi3Set" #Name, type, vr, nvr, values, nValues)) return fmi3Error;                        \
        return nvr == 0 ? fmi3OK : fmi3Error;                                                                    \
    }
#define NO_TYPE(Name, T, type) NO_GETTER(Name, T, type) NO_SETTER(Name, T, type)
NO_TYPE(Float32, fmi3Float32, T_FLOAT32)
NO_TYPE(Int8, fmi3Int8, T_INT8)
NO_TYPE(UInt8, fmi3UInt8, T_UINT8)
NO_TYPE(Int16, fmi3Int16, T_INT16)
NO_TYPE(UInt16, fmi3UInt16, T_UINT16)
NO_TYPE(UInt32, fmi3UInt32, T_UINT32)
NO_TYPE(Int64, fmi3Int64, T_INT64)
NO_TYPE(UInt64, fmi3UInt64, T_UINT64)
NO_TYPE(String, fmi3String, T_STRING)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    BEGIN(MASK_Get, "fmi3GetBinary")
    (void)valueSizes;
    if (!known(s, "fmi3GetBinary", T_BINARY, vr, nvr, values, nValues)) return fmi3Error;
    return nvr == 0 ? fmi3OK : fmi3Error;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    BEGIN(MASK_Set, "fmi3SetBinary")
    (void)valueSizes;
    if (!known(s, "fmi3SetBinary", T_BINARY, vr, nvr, values, nValues)) return fmi3Error;
    return nvr == 0 ? fmi3OK : fmi3Error;
}

/* -- stepping ------------------------------------------------------------------------------- */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    BEGIN(MASK_DoStep, "fmi3DoStep")
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return refuse(s, "fmi3DoStep: eventHandlingNeeded, terminateSimulation, earlyReturn and lastSuccessfulTime "
                      "must not be NULL");
    *eventHandlingNeeded = *terminateSimulation = *earlyReturn = fmi3False;
    *lastSuccessfulTime = s->next_time;
    if (!step_ok(s, "fmi3DoStep", t, h)) return fmi3Error;
    fmi3Boolean event = fmi3False, stop = fmi3False, early = fmi3False;
    fmi3Float64 reached = t;
    fmi3Status status = judged(s, s->DoStep(s->inner, t, h, noSetFMUStatePriorToCurrentPoint, &event, &stop, &early,
                                            &reached));
    if (status <= fmi3Warning) s->next_time = t + h;
    *lastSuccessfulTime = s->next_time;
    return status;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    BEGIN(MASK_EnterStepMode, "fmi3EnterStepMode")
    return fmi3Error;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    BEGIN(MASK_EnterEventMode, "fmi3EnterEventMode")
    return fmi3Error;
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    BEGIN(MASK_ConfigurationMode, "fmi3EnterConfigurationMode")
    return fmi3Error;
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    BEGIN(MASK_ConfigurationMode, "fmi3ExitConfigurationMode")
    return fmi3Error;
}

/* -- what the modelDescription says this FMU does not provide ------------------------------- */

#define NOT_PROVIDED(function, why)                                                     \
    Instance *s = (Instance *)instance;                                                 \
    if (!s) return fmi3Error;                                                           \
    if (s->state == FATAL_STATE) return fmi3Error;                                      \
    return refuse(s, function ": not provided (" why ")");

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    NOT_PROVIDED("fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0")
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    NOT_PROVIDED("fmi3GetDirectionalDerivative", "providesDirectionalDerivatives is false")
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    NOT_PROVIDED("fmi3GetAdjointDerivative", "providesAdjointDerivatives is false")
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    NOT_PROVIDED("fmi3GetNumberOfVariableDependencies", "providesPerElementDependencies is false")
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    NOT_PROVIDED("fmi3GetVariableDependencies", "providesPerElementDependencies is false")
}

#define NO_CLOCKS "this FMU has no clocks"
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr; (void)nvr; (void)values;
    NOT_PROVIDED("fmi3GetClock", NO_CLOCKS)
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr; (void)nvr; (void)values;
    NOT_PROVIDED("fmi3SetClock", NO_CLOCKS)
}
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    NOT_PROVIDED("fmi3GetIntervalDecimal", NO_CLOCKS)
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    NOT_PROVIDED("fmi3GetIntervalFraction", NO_CLOCKS)
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    NOT_PROVIDED("fmi3GetShiftDecimal", NO_CLOCKS)
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    NOT_PROVIDED("fmi3GetShiftFraction", NO_CLOCKS)
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr; (void)nvr; (void)intervals;
    NOT_PROVIDED("fmi3SetIntervalDecimal", NO_CLOCKS)
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    NOT_PROVIDED("fmi3SetIntervalFraction", NO_CLOCKS)
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    NOT_PROVIDED("fmi3SetShiftDecimal", NO_CLOCKS)
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    NOT_PROVIDED("fmi3SetShiftFraction", NO_CLOCKS)
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    NOT_PROVIDED("fmi3ActivateModelPartition", "this FMU is not for scheduled execution")
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    NOT_PROVIDED("fmi3EvaluateDiscreteStates", "this FMU has no event mode")
}
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    NOT_PROVIDED("fmi3UpdateDiscreteStates", "this FMU has no event mode")
}

#define NOT_ME "this FMU is not for model exchange"
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { NOT_PROVIDED("fmi3EnterContinuousTimeMode", NOT_ME) }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    NOT_PROVIDED("fmi3CompletedIntegratorStep", NOT_ME)
}
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    NOT_PROVIDED("fmi3SetTime", NOT_ME)
}
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t nx) {
    (void)x; (void)nx;
    NOT_PROVIDED("fmi3SetContinuousStates", NOT_ME)
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nx) {
    (void)derivatives; (void)nx;
    NOT_PROVIDED("fmi3GetContinuousStateDerivatives", NOT_ME)
}
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 indicators[], size_t n) {
    (void)indicators; (void)n;
    NOT_PROVIDED("fmi3GetEventIndicators", NOT_ME)
}
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx) {
    (void)x; (void)nx;
    NOT_PROVIDED("fmi3GetContinuousStates", NOT_ME)
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nx) {
    (void)nominals; (void)nx;
    NOT_PROVIDED("fmi3GetNominalsOfContinuousStates", NOT_ME)
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    (void)n;
    NOT_PROVIDED("fmi3GetNumberOfEventIndicators", NOT_ME)
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    (void)n;
    NOT_PROVIDED("fmi3GetNumberOfContinuousStates", NOT_ME)
}

/* -- FMU state ------------------------------------------------------------------------------ */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state) {
    BEGIN(MASK_FMUState, "fmi3GetFMUState")
    if (!state) return refuse(s, "fmi3GetFMUState: the FMUState pointer is NULL");
    Saved *saved = claim(s, "fmi3GetFMUState", *state);
    if (!saved) return fmi3Error;
    int was = s->state;
    fmi3FMUState inner = NULL;
    fmi3Status status = judged(s, s->GetFMUState(s->inner, &inner));
    if (status > fmi3Warning || !inner) {
        if (!*state) free_saved(s, saved);
        return status > fmi3Warning ? status : refuse(s, "fmi3GetFMUState: the model's state could not be saved");
    }
    keep(s, saved, inner, was, s->start_time, s->next_time, state);
    return status;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state) {
    BEGIN(MASK_FMUState, "fmi3SetFMUState")
    Saved *saved = ours(s, state);
    if (!saved)
        return refuse(s, "fmi3SetFMUState: not a state of this instance (get one with fmi3GetFMUState or "
                      "fmi3DeserializeFMUState)");
    fmi3Status status = judged(s, s->SetFMUState(s->inner, saved->inner));
    if (status <= fmi3Warning) {
        /* A state from before the end of initialization: inputs are set in the slave's attributes again. */
        if (saved->state & (INSTANTIATED | INITIALIZATION_MODE)) s->exchange.attached = 0;
        restore(s, saved);
    }
    return status;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state) {
    BEGIN(MASK_FMUState, "fmi3FreeFMUState")
    return free_state(s, "fmi3FreeFMUState", state);
}

/* A serialized state: a Header (contract_common.h), then the inner library's bytes. */

static fmi3Status inner_size(Instance *s, Saved *saved, size_t *size) {
    *size = 0;
    fmi3Status status = judged(s, s->SerializedFMUStateSize(s->inner, saved->inner, size));
    /* pythonfmu3 reports PyBytes_Size of whatever the slave returned: (size_t)-1 if that was no bytes */
    if (status <= fmi3Warning && (*size == 0 || *size == (size_t)-1))
        return refuse(s, "fmi3SerializeFMUState: the model's state could not be serialized");
    return status;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state, size_t *size) {
    BEGIN(MASK_FMUState, "fmi3SerializedFMUStateSize")
    Saved *saved = ours(s, state);
    if (!saved || !size) return refuse(s, "fmi3SerializedFMUStateSize: not a state of this instance, or size is NULL");
    size_t n;
    fmi3Status status = inner_size(s, saved, &n);
    if (status > fmi3Warning) return status;
    *size = sizeof(Header) + n;
    return status;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    BEGIN(MASK_FMUState, "fmi3SerializeFMUState")
    Saved *saved = ours(s, state);
    if (!saved || !bytes) return refuse(s, "fmi3SerializeFMUState: not a state of this instance, or bytes is NULL");
    size_t n;
    fmi3Status status = inner_size(s, saved, &n);
    if (status > fmi3Warning) return status;
    if (size < sizeof(Header) + n)
        return refuse(s, "fmi3SerializeFMUState: %zu bytes given, %zu needed (fmi3SerializedFMUStateSize)", size,
                      sizeof(Header) + n);
    status = judged(s, s->SerializeFMUState(s->inner, saved->inner, bytes + sizeof(Header), n));
    if (status > fmi3Warning) return status;
    write_header(bytes, saved, n);
    return status;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte bytes[], size_t size, fmi3FMUState *state) {
    BEGIN(MASK_FMUState, "fmi3DeserializeFMUState")
    Header header;
    if (!read_header(s, "fmi3DeserializeFMUState", bytes, size, state, &header)) return fmi3Error;
    Saved *saved = claim(s, "fmi3DeserializeFMUState", *state);
    if (!saved) return fmi3Error;
    fmi3FMUState inner = NULL;
    fmi3Status status = judged(s, s->DeserializeFMUState(s->inner, bytes + sizeof header, (size_t)header.length, &inner));
    if (status > fmi3Warning || !inner) {
        if (!*state) free_saved(s, saved);
        return status > fmi3Warning ? status : refuse(s, "fmi3DeserializeFMUState: the model's state could not be read");
    }
    char why[1024];
    if (python_refusal(inner, why, sizeof why)) {
        if (s->FreeFMUState) s->FreeFMUState(s->inner, &inner);
        if (!*state) free_saved(s, saved);
        return refuse(s, "fmi3DeserializeFMUState: not a state of this FMU: %s", why);
    }
    keep(s, saved, inner, header.state, header.start_time, header.next_time, state);
    return status;
}
