/*
 * The FMI 2.0 contract layer: what every FMU of the build puts in front of
 * the library that does its work (pythonfmu's, or the closed loop's
 * container), so that any host, however it calls, gets what the standard
 * promises (FMI 2.0.4, section 4.2.4, the co-simulation state machine).
 *
 * build_fmus.py renames the inner library to <id><CONTRACT_INNER_SUFFIX> and
 * compiles this file, with the FMU's own table (contract_table.h, generated
 * from the modelDescription the build wrote: value references, types,
 * causalities, variabilities, log categories, the step sizes it accepts),
 * into binaries/linux64/<id>.so.  For each instance it
 *
 *   - tracks the state (instantiated, initialization mode, step complete,
 *     step failed, terminated, error, fatal) and answers a call that state
 *     does not allow with fmi2Error and one message naming the function and
 *     the state, without calling the inner library;
 *   - checks every value reference and its type, and what the variable's
 *     causality and variability allow to be set in the current state, before
 *     anything is forwarded (a set call is refused whole, never in part);
 *   - checks every communication step: finite, > 0, at most the component's
 *     largest step, and starting where the previous one ended;
 *   - sees every error the inner library logs, whatever the host's logging
 *     setting: the inner instance is always created with logging on, and this
 *     layer decides what reaches the host (errors always, as the Modelica
 *     Reference-FMUs do, the rest when logging is on, filtered by category).
 *     pythonfmu (0.7.0) cannot return fmi2Error; the Python slave logs its
 *     errors with that status instead (fmus/fmi_slave.py), so any call during
 *     which an error was logged returns fmi2Error;
 *   - moves to the error state whenever it returns fmi2Error, from which
 *     only getters (for diagnosis), FMU state functions, fmi2Reset and
 *     fmi2FreeInstance are accepted;
 *   - holds the inputs and outputs of a Python component in C once its
 *     slave has attached to them (see "The exchange" below), so that the
 *     host's fmi2Set* and fmi2Get* of a step do not enter Python at all;
 *   - wraps the inner FMU state with its own (the state machine's state and
 *     clock), keeps the list of the states it handed out so that a pointer it
 *     did not make is refused rather than followed, and frames serialized
 *     states with a header (magic, GUID, finite times, length, checksum)
 *     checked before any byte reaches the inner library; the slave parses
 *     the rest as its declared state (fmus/fmu_state.py) and answers bytes
 *     that are none with the reason, which fmi2DeSerializeFMUstate returns
 *     as fmi2Error at once;
 *   - refuses, before loading anything, an instantiation whose GUID is
 *     empty or another FMU's, or whose resource location is no folder
 *     holding the FMU's entry script (python_loader.c, resources_ok).
 *
 * The Python-specific part (a libpython in hosts without Python, pythonfmu's
 * shutdown order) is in python_loader.c; what this layer shares with the
 * FMI 3.0 one (contract3.c), in contract_common.h.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "python_loader.h"

typedef enum { T_REAL, T_INTEGER, T_BOOLEAN, T_STRING } VariableType;
typedef enum { C_PARAMETER, C_CALCULATED_PARAMETER, C_INPUT, C_OUTPUT, C_LOCAL, C_INDEPENDENT } Causality;
typedef enum { V_CONSTANT, V_FIXED, V_TUNABLE, V_DISCRETE, V_CONTINUOUS } Variability;

typedef struct {
    VariableType type;
    fmi2ValueReference vr;
    Causality causality;
    Variability variability;
    const char *name;
    int slot; /* its place in the exchange's block (see below); -1: not exchanged */
} ContractVariable;

/* CONTRACT_IDENTIFIER, CONTRACT_GUID, CONTRACT_INNER_SUFFIX, CONTRACT_RUNS_PYTHON, CONTRACT_ERRORS_FROM_LOG,
   CONTRACT_CAN_SAVE_STATE, CONTRACT_MAX_STEP, CONTRACT_STEP_QUANTUM, CONTRACT_N_START, CONTRACT_START_VR,
   CONTRACT_START_VALUE,
   CONTRACT_VARIABLES (sorted by type, then value reference), CONTRACT_CATEGORIES. */
#include "contract_table.h"

typedef enum {
    INSTANTIATED = 1 << 0,
    INITIALIZATION_MODE = 1 << 1,
    STEP_COMPLETE = 1 << 2,
    STEP_FAILED = 1 << 3,
    TERMINATED = 1 << 4,
    ERROR_STATE = 1 << 5,
    FATAL_STATE = 1 << 6,
} State;

/* Where each function may be called (FMI 2.0.4, table of section 4.2.4; the
   Modelica Reference-FMUs' MASK_fmi2* say the same, plus the error column:
   "always, but retrieved values are usable for debugging only").  This FMU
   never returns fmi2Pending, so it is never in stepInProgress or
   stepCanceled. */
#define ANY_BUT_FATAL (INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR_STATE)
#define MASK_SetDebugLogging ANY_BUT_FATAL
#define MASK_SetupExperiment INSTANTIATED
#define MASK_EnterInitializationMode INSTANTIATED
#define MASK_ExitInitializationMode INITIALIZATION_MODE
#define MASK_Terminate (STEP_COMPLETE | STEP_FAILED)
#define MASK_Reset ANY_BUT_FATAL
#define MASK_Get (INITIALIZATION_MODE | STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR_STATE)
#define MASK_Set (INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE)
#define MASK_FMUstate ANY_BUT_FATAL
#define MASK_GetDirectionalDerivative MASK_Get
#define MASK_SetRealInputDerivatives (INSTANTIATED | INITIALIZATION_MODE | STEP_COMPLETE)
#define MASK_GetRealOutputDerivatives (STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR_STATE)
#define MASK_DoStep STEP_COMPLETE
#define MASK_CancelStep 0 /* stepInProgress only */
#define MASK_GetStatus (STEP_COMPLETE | STEP_FAILED | TERMINATED)

static const char *state_name(int state) {
    switch (state) {
    case INSTANTIATED: return "instantiated";
    case INITIALIZATION_MODE: return "initialization mode";
    case STEP_COMPLETE: return "step complete";
    case STEP_FAILED: return "step failed";
    case TERMINATED: return "terminated";
    case ERROR_STATE: return "error";
    case FATAL_STATE: return "fatal";
    default: return "unknown";
    }
}

#define STATE_MAGIC 0x51504653u /* "QPFS" */

/* A message of the inner library, held until its call returns (the container's). */
#define HELD_MESSAGES 64
typedef struct {
    fmi2Status status;
    char *category, *text;
} Held;

/* The exchange: once the Python slave of a component has attached
   (fmus/fmi_slave.py, at the end of its initialization), the values of its
   inputs and outputs live here.  A set of an input writes its block, a get of
   an input or output reads it, without a call into Python; the slave's
   do_step reads the inputs from the blocks and writes the outputs into them,
   and its FMU-state, error and reset paths keep them and its own attributes
   equal.  Slots are assigned in table order by contract_table (fmus/build.py);
   Integers and Booleans share the int blocks (both are C ints in FMI 2.0).
   `attached` is 0 until the slave attaches and again after fmi2Reset or the
   restoring of a state from before initialization ended: the slave reads it
   before every step, so both sides always agree on where the values are. */
#define AT_LEAST_1(n) ((n) > 0 ? (n) : 1)
typedef struct {
    int attached;
    double real_in[AT_LEAST_1(CONTRACT_N_REAL_IN)], real_out[AT_LEAST_1(CONTRACT_N_REAL_OUT)];
    int int_in[AT_LEAST_1(CONTRACT_N_INT_IN)], int_out[AT_LEAST_1(CONTRACT_N_INT_OUT)];
} Exchange;

/* What contract_common.h needs (see its top). */
typedef fmi2Status Status;
typedef fmi2Component InnerInstance;
typedef fmi2FMUstate InnerState;
#define STATUS_OK fmi2OK
#define STATUS_WARNING fmi2Warning
#define STATUS_ERROR fmi2Error
#define STATUS_FATAL fmi2Fatal
#define EXIT_INITIALIZATION "fmi2ExitInitializationMode"
#define STATE_WORD "FMUstate"
#define CONTRACT_ID CONTRACT_GUID
#define CONTRACT_ID_WORD "GUID"
#define SERIAL_MAGIC "QPFMU2S1"
#define INSTANCE_ARG c
#define FREE_INNER_STATE(s, p) \
    do { if ((s)->FreeFMUstate) (s)->FreeFMUstate((s)->inner, (p)); } while (0)
#define INNER_FUNCTIONS(F)                                                                               \
    F(FreeInstance) F(SetupExperiment) F(EnterInitializationMode) F(ExitInitializationMode) F(Terminate) \
    F(Reset) F(GetReal) F(GetInteger) F(GetBoolean) F(GetString) F(SetReal) F(SetInteger) F(SetBoolean) \
    F(SetString) F(GetFMUstate) F(SetFMUstate) F(FreeFMUstate) F(SerializedFMUstateSize)                \
    F(SerializeFMUstate) F(DeSerializeFMUstate) F(DoStep)
#define DECLARE(name) fmi2##name##TYPE *name;
/* Instance: its common part in contract_common.h, then these. */
#define INSTANCE_FIELDS                                                                            \
    Exchange exchange;                                                                             \
    const char *name;                                                                              \
    fmi2CallbackFunctions host; /* the importer's callbacks */                                     \
    fmi2CallbackFunctions mine; /* what the inner library gets */                                  \
    Held held[HELD_MESSAGES];   /* the inner library's messages of the current call */             \
    int n_held;                                                                                    \
    INNER_FUNCTIONS(DECLARE)
#include "contract_common.h"
#undef DECLARE

/* -- logging ------------------------------------------------------------------------------ */

/* Pass finished text to the host's logger with its '%' escaped, so that it
   stays text for any importer, formatting logger or not. */
static void log_text(const fmi2CallbackFunctions *host, fmi2String instanceName, fmi2Status status,
                     fmi2String category, const char *message) {
    if (!host->logger || !message) return;
    size_t n = strlen(message), k = 0;
    char *text = (char *)malloc(2 * n + 1);
    if (!text) return;
    /* The host's logger reads the text as a printf format ('%' doubled) and,
       by the FMI 2.0 standard (2.1.5), '#' as the start of a variable
       reference (#r12#): a literal '#' is written "##" (the container's
       "FMU#0: loading" otherwise draws the Compliance Checker's warnings). */
    for (size_t i = 0; i < n; i++) {
        if (message[i] == '%' || message[i] == '#') text[k++] = message[i];
        text[k++] = message[i];
    }
    text[k] = '\0';
    host->logger(host->componentEnvironment, instanceName ? instanceName : "", status, category ? category : "",
                 text);
    free(text);
}

static void inner_logger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status,
                         fmi2String category, fmi2String message, ...) {
    Instance *s = (Instance *)env;
    if (!s) return;
#if CONTRACT_ERRORS_FROM_LOG
    if (status >= fmi2Error) s->error_logged = 1;
    int shown = reaches_host(s, status, category);
#else
    /* An inner library that returns its own statuses (the container) and
       logs chatter with the error status ("Solver configure...."): its
       messages follow the logging setting, whatever their status. */
    int shown = reaches_host(s, fmi2OK, category);
#endif
    if (!shown || !message) return;
#if CONTRACT_RUNS_PYTHON
    /* pythonfmu hands over finished text as the format string. */
    log_text(&s->host, instanceName, status, category, message);
#else
    /* Held until the call returns (pass_on_held): a message logged during a
       call that succeeds is information, whatever status it was logged with. */
    (void)instanceName;
    char text[4096];
    va_list ap;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
    if (s->n_held < HELD_MESSAGES && (s->held[s->n_held].text = strdup(text))) {
        s->held[s->n_held].status = status;
        s->held[s->n_held].category = strdup(category ? category : "");
        s->n_held++;
    }
#endif
}

/* The messages the inner library logged during a call, passed on with the
   call's outcome: fmi2OK if it returned fmi2OK, else their own status. */
static void pass_on_held(Instance *s, fmi2Status outcome) {
#if !CONTRACT_RUNS_PYTHON
    for (int i = 0; i < s->n_held; i++) {
        Held *m = &s->held[i];
        log_text(&s->host, s->name, outcome == fmi2OK ? fmi2OK : m->status, m->category, m->text);
        free(m->text);
        free(m->category);
    }
    s->n_held = 0;
#else
    (void)s;
    (void)outcome;
#endif
}

static void host_log(Instance *s, fmi2Status status, const char *category, const char *text) {
    log_text(&s->host, s->name, status, category, text);
}

/* -- variables ------------------------------------------------------------------------------ */

static const char *type_name(VariableType t) {
    static const char *names[] = {"Real", "Integer", "Boolean", "String"};
    return names[t];
}

static const ContractVariable *find_variable(VariableType type, fmi2ValueReference vr) {
    size_t lo = 0, hi = N_VARIABLES;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        const ContractVariable *v = &CONTRACT_VARIABLES[mid];
        if (v->type < type || (v->type == type && v->vr < vr)) lo = mid + 1;
        else hi = mid;
    }
    if (lo < N_VARIABLES && CONTRACT_VARIABLES[lo].type == type && CONTRACT_VARIABLES[lo].vr == vr)
        return &CONTRACT_VARIABLES[lo];
    return NULL;
}

/* 1 if every value reference is a variable of `type`; else refuse, naming the first that is not. */
static int known(Instance *s, const char *function, VariableType type, const fmi2ValueReference vr[], size_t n,
                 const void *values) {
    if (n == 0) return 1;
    if (!vr || !values) {
        refuse(s, "%s: %s is NULL for %zu values", function, vr ? "the value array" : "the value reference array", n);
        return 0;
    }
    for (size_t i = 0; i < n; i++) {
        if (find_variable(type, vr[i])) continue;
        for (int t = T_REAL; t <= T_STRING; t++) {
            const ContractVariable *other = find_variable((VariableType)t, vr[i]);
            if (other) {
                refuse(s, "%s: value reference %u is the %s variable '%s', not a%s %s", function, (unsigned)vr[i],
                       type_name(other->type), other->name, type == T_INTEGER ? "n" : "", type_name(type));
                return 0;
            }
        }
        refuse(s, "%s: unknown value reference %u (this FMU has no %s variable with it)", function, (unsigned)vr[i],
               type_name(type));
        return 0;
    }
    return 1;
}

static const ContractVariable *variable_of(VariableType type, unsigned vr) { return find_variable(type, vr); }

/* The instance whose fmi2ExitInitializationMode is running on this thread:
   the only one its slave can attach to. */
static __thread Instance *initializing;

/* -- instantiation -------------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

static void log_to_host(const fmi2CallbackFunctions *functions, fmi2String name, const char *text) {
    if (functions) log_text(functions, name, fmi2Error, "logStatusError", text);
}

/* The start values this layer gives the inner library after its fmi2Instantiate
   and its fmi2Reset (CONTRACT_N_START of them, Real only; none for a Python
   component).  The closed loop's container applies start values of its own
   only in fmi2SetupExperiment, overwriting what a host set before that call,
   and not at all when a host skips the call after fmi2Reset; set here, the
   modelDescription's start values hold from instantiation on, as the standard
   says, and a host's fmi2SetReal overrides them in any order. */
static fmi2Status set_start_values(Instance *s) {
#if CONTRACT_N_START > 0
    static const fmi2ValueReference vr[CONTRACT_N_START] = CONTRACT_START_VR;
    static const fmi2Real value[CONTRACT_N_START] = CONTRACT_START_VALUE;
    return s->SetReal ? s->SetReal(s->inner, vr, CONTRACT_N_START, value) : fmi2Error;
#else
    (void)s;
    return fmi2OK;
#endif
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    char path[4096], text[8192];
    const char *name = instanceName ? instanceName : "";
    if (fmuType != fmi2CoSimulation) {
        log_to_host(functions, name, "fmi2Instantiate: " CONTRACT_IDENTIFIER " is a co-simulation FMU only "
                                     "(fmuType must be fmi2CoSimulation)");
        return NULL;
    }
    if (fmuGUID && !*fmuGUID) {
        log_to_host(functions, name, "fmi2Instantiate: the GUID is empty: give this FMU's, " CONTRACT_GUID);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, CONTRACT_GUID)) {
        snprintf(text, sizeof text, "fmi2Instantiate: GUID %s is not this FMU's (%s): the modelDescription and the "
                 "binary do not belong together", fmuGUID ? fmuGUID : "(NULL)", CONTRACT_GUID);
        log_to_host(functions, name, text);
        return NULL;
    }
    Text resources = {{0}, 0};
    if (!resources_ok("fmi2Instantiate", "fmuResourceLocation", fmuResourceLocation, 1, CONTRACT_RUNS_PYTHON,
                      &resources)) {
        log_to_host(functions, name, resources.text);
        return NULL;
    }
    Instance *s = (Instance *)calloc(1, sizeof(Instance));
    if (!s) return NULL;
    s->name = strdup(name);
    if (functions) s->host = *functions;
    s->mine = s->host;
    s->mine.logger = inner_logger;
    s->mine.componentEnvironment = s;
    s->logging_on = loggingOn ? 1 : 0;
    s->errors_on = 1;
#if CONTRACT_RUNS_PYTHON
    Text no_python = {{0}, 0};
    if (!have_python(fmuResourceLocation, &no_python)) {
        log_to_host(functions, name, no_python.text);
        free((void *)s->name);
        free(s);
        return NULL;
    }
#endif
    if (!inner_library_path(path, sizeof path, CONTRACT_INNER_SUFFIX) || !(s->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL))) {
        const char *error = dlerror();
        snprintf(text, sizeof text, "fmi2Instantiate: cannot load %s: %s", path, error ? error : "not found");
        log_to_host(functions, name, text);
        free((void *)s->name);
        free(s);
        return NULL;
    }
#if CONTRACT_RUNS_PYTHON
    arrange_orderly_exit(s->lib);
#endif
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)dlsym(s->lib, "fmi2Instantiate");
#define LOAD(f) s->f = (fmi2##f##TYPE *)dlsym(s->lib, "fmi2" #f);
    INNER_FUNCTIONS(LOAD)
#undef LOAD
    /* Logging on inside: this layer filters (see the top of this file). */
    if (instantiate)
        s->inner = instantiate(s->name, fmuType, fmuGUID, fmuResourceLocation, &s->mine, visible, fmi2True);
    if (s->inner && set_start_values(s) > fmi2Warning) {
        log_to_host(functions, name, "fmi2Instantiate: the inner library refused this FMU's start values");
        free_inner(s);
        s->inner = NULL;
    }
    pass_on_held(s, s->inner ? fmi2OK : fmi2Error);
    if (!s->inner) {
        if (!s->error_logged) log_to_host(functions, name, "fmi2Instantiate: the inner library refused to instantiate");
        /* The inner library stays loaded (pythonfmu's must: python_loader.c). */
        free((void *)s->name);
        free(s);
        return NULL;
    }
    s->error_logged = 0;
    s->state = INSTANTIATED;
    return s;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *s = (Instance *)c;
    if (!s) return;
    free_inner(s);
    pass_on_held(s, fmi2OK);
    /* The inner library is never dlclose'd: the next fmi2Instantiate gets the same handle. */
    free((void *)s->name);
    free(s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    BEGIN(MASK_SetDebugLogging, "fmi2SetDebugLogging")
    return set_debug_logging(s, "fmi2SetDebugLogging", loggingOn, nCategories, categories);
}

/* -- initialization, termination ------------------------------------------------------------ */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    BEGIN(MASK_SetupExperiment, "fmi2SetupExperiment")
    if (!experiment_ok(s, "fmi2SetupExperiment", startTime, stopTimeDefined, stopTime)) return fmi2Error;
    fmi2Status status = judged(s, s->SetupExperiment(s->inner, toleranceDefined, tolerance, startTime, stopTimeDefined,
                                                     stopTime));
    if (status <= fmi2Warning) s->start_time = startTime;
    return status;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    BEGIN(MASK_EnterInitializationMode, "fmi2EnterInitializationMode")
    return moved(s, judged(s, s->EnterInitializationMode(s->inner)), INITIALIZATION_MODE);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    BEGIN(MASK_ExitInitializationMode, "fmi2ExitInitializationMode")
    initializing = s;
    fmi2Status status = s->ExitInitializationMode(s->inner);
    initializing = NULL;
    return started(s, judged(s, status), STEP_COMPLETE);
}

fmi2Status fmi2Terminate(fmi2Component c) {
    BEGIN(MASK_Terminate, "fmi2Terminate")
    return moved(s, judged(s, s->Terminate(s->inner)), TERMINATED);
}

fmi2Status fmi2Reset(fmi2Component c) {
    BEGIN(MASK_Reset, "fmi2Reset")
    s->exchange.attached = 0; /* the slave is back to its attributes, set before initialization */
    fmi2Status status = judged(s, s->Reset(s->inner));
    if (CONTRACT_N_START > 0 && status <= fmi2Warning) {
        fmi2Status started_again = judged(s, set_start_values(s));
        if (started_again > status) status = started_again;
    }
    return was_reset(s, status);
}

/* -- getters and setters -------------------------------------------------------------------- */

/* With the exchange attached, exchanged variables are read and written in
   their blocks; the others (parameters) are forwarded one by one. */
#define EXCHANGED(Name, T, type, block, store)                                                                \
    static fmi2Status exchanged_get##Name(Instance *s, const fmi2ValueReference vr[], size_t n, T value[]) {  \
        fmi2Status worst = fmi2OK;                                                                          \
        for (size_t i = 0; i < n; i++) {                                                                    \
            const ContractVariable *v = find_variable(type, vr[i]);                                         \
            if (v->slot >= 0) {                                                                             \
                value[i] = v->causality == C_INPUT ? s->exchange.block##_in[v->slot] : s->exchange.block##_out[v->slot]; \
                continue;                                                                                   \
            }                                                                                               \
            fmi2Status status = judged(s, s->Get##Name(s->inner, &vr[i], 1, &value[i]));                     \
            if (status > worst) worst = status;                                                             \
            if (status >= fmi2Error) return status;                                                         \
        }                                                                                                   \
        return worst;                                                                                       \
    }                                                                                                       \
    static fmi2Status exchanged_set##Name(Instance *s, const fmi2ValueReference vr[], size_t n, const T value[]) { \
        fmi2Status worst = fmi2OK;                                                                          \
        for (size_t i = 0; i < n; i++) {                                                                    \
            const ContractVariable *v = find_variable(type, vr[i]);                                         \
            if (v->slot >= 0 && v->causality == C_INPUT) {                                                  \
                s->exchange.block##_in[v->slot] = store;                                                    \
                continue;                                                                                   \
            }                                                                                               \
            fmi2Status status = judged(s, s->Set##Name(s->inner, &vr[i], 1, &value[i]));                     \
            if (status > worst) worst = status;                                                             \
            if (status >= fmi2Error) return status;                                                         \
        }                                                                                                   \
        return worst;                                                                                       \
    }

EXCHANGED(Real, fmi2Real, T_REAL, real, value[i])
EXCHANGED(Integer, fmi2Integer, T_INTEGER, int, value[i])
EXCHANGED(Boolean, fmi2Boolean, T_BOOLEAN, int, value[i] ? fmi2True : fmi2False)

#define GETTER(Name, T, type)                                                                         \
    fmi2Status fmi2Get##Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, T value[]) { \
        BEGIN(MASK_Get, "fmi2Get" #Name)                                                              \
        if (!has_values(s, "fmi2Get" #Name)) return fmi2Error;                                       \
        if (!known(s, "fmi2Get" #Name, type, vr, nvr, value)) return fmi2Error;                      \
        if (nvr == 0) return fmi2OK;                                                                  \
        if (s->exchange.attached) return exchanged_get##Name(s, vr, nvr, value);                      \
        return judged(s, s->Get##Name(s->inner, vr, nvr, value));                                     \
    }

#define SETTER(Name, T, type)                                                                               \
    fmi2Status fmi2Set##Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const T value[]) { \
        BEGIN(MASK_Set, "fmi2Set" #Name)                                                                    \
        if (!known(s, "fmi2Set" #Name, type, vr, nvr, value)) return fmi2Error;                            \
        if (!settable(s, "fmi2Set" #Name, type, vr, nvr)) return fmi2Error;                                \
        if (nvr == 0) return fmi2OK;                                                                        \
        if (s->exchange.attached) return exchanged_set##Name(s, vr, nvr, value);                            \
        return judged(s, s->Set##Name(s->inner, vr, nvr, value));                                           \
    }

GETTER(Real, fmi2Real, T_REAL)
GETTER(Integer, fmi2Integer, T_INTEGER)
GETTER(Boolean, fmi2Boolean, T_BOOLEAN)

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    BEGIN(MASK_Get, "fmi2GetString")
    if (!has_values(s, "fmi2GetString")) return fmi2Error;
    if (!known(s, "fmi2GetString", T_STRING, vr, nvr, value)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    return judged(s, s->GetString(s->inner, vr, nvr, value)); /* Strings are never exchanged */
}

SETTER(Real, fmi2Real, T_REAL)
SETTER(Integer, fmi2Integer, T_INTEGER)
SETTER(Boolean, fmi2Boolean, T_BOOLEAN)

/* -- the exchange, from the Python slave's side (fmus/fmi_slave.py, through ctypes) ----------- */

/* The exchange of the instance being initialized, attached from now on;
   NULL outside fmi2ExitInitializationMode (or in a layer without Python). */
void *quadpayload_exchange_attach(void) {
    if (!CONTRACT_RUNS_PYTHON || !initializing) return NULL;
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

/* The slot of a variable (type 0 Real, 1 Integer, 2 Boolean), -1 if it has none. */
int quadpayload_exchange_slot(int type, unsigned vr) {
    if (type < T_REAL || type > T_BOOLEAN) return -1;
    const ContractVariable *v = find_variable((VariableType)type, vr);
    return v ? v->slot : -1;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    BEGIN(MASK_Set, "fmi2SetString")
    if (!known(s, "fmi2SetString", T_STRING, vr, nvr, value)) return fmi2Error;
    if (!settable(s, "fmi2SetString", T_STRING, vr, nvr)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (!value[i]) return refuse(s, "fmi2SetString: value %zu is NULL", i);
    if (nvr == 0) return fmi2OK;
    return judged(s, s->SetString(s->inner, vr, nvr, value));
}

/* -- stepping ------------------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    BEGIN(MASK_DoStep, "fmi2DoStep")
    if (!step_ok(s, "fmi2DoStep", t, h)) return fmi2Error;
    fmi2Status status = judged(s, s->DoStep(s->inner, t, h, noSetFMUStatePriorToCurrentPoint));
    if (status <= fmi2Warning) {
        s->next_time = t + h;
    } else if (status == fmi2Discard) {
        s->state = STEP_FAILED;
    }
    return status;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    BEGIN(MASK_CancelStep, "fmi2CancelStep")
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Status *value) {
    BEGIN(MASK_GetStatus, "fmi2GetStatus")
    (void)value;
    return refuse(s, "fmi2GetStatus: status kind %d is available only after fmi2Pending, which this FMU never "
                  "returns", (int)kind);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Real *value) {
    BEGIN(MASK_GetStatus, "fmi2GetRealStatus")
    if (kind != fmi2LastSuccessfulTime || !value)
        return refuse(s, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is available, with a value pointer");
    *value = s->next_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Integer *value) {
    BEGIN(MASK_GetStatus, "fmi2GetIntegerStatus")
    (void)value;
    return refuse(s, "fmi2GetIntegerStatus: status kind %d is not available (no integer status is defined)", (int)kind);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Boolean *value) {
    BEGIN(MASK_GetStatus, "fmi2GetBooleanStatus")
    if (kind != fmi2Terminated || !value)
        return refuse(s, "fmi2GetBooleanStatus: only fmi2Terminated is available, with a value pointer");
    *value = fmi2False; /* this FMU never asks to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind kind, fmi2String *value) {
    BEGIN(MASK_GetStatus, "fmi2GetStringStatus")
    (void)value;
    return refuse(s, "fmi2GetStringStatus: status kind %d is available only after fmi2Pending, which this FMU never "
                  "returns", (int)kind);
}

/* -- what the modelDescription says this FMU does not provide ------------------------------- */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    BEGIN(MASK_GetDirectionalDerivative, "fmi2GetDirectionalDerivative")
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return refuse(s, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative is false)");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) {
    BEGIN(MASK_SetRealInputDerivatives, "fmi2SetRealInputDerivatives")
    (void)vr; (void)n; (void)order; (void)v;
    return refuse(s, "fmi2SetRealInputDerivatives: not provided (canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) {
    BEGIN(MASK_GetRealOutputDerivatives, "fmi2GetRealOutputDerivatives")
    (void)vr; (void)n; (void)order; (void)v;
    return refuse(s, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder is 0)");
}

/* -- FMU state ------------------------------------------------------------------------------ */

#if CONTRACT_CAN_SAVE_STATE
#define BEGIN_STATE(function)                             \
    BEGIN(MASK_FMUstate, function)
#else
#define BEGIN_STATE(function)                                                               \
    BEGIN(MASK_FMUstate, function)                                                          \
    return refuse(s, "%s: not provided (canGetAndSetFMUstate is false for this FMU)", function);
#endif

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    BEGIN_STATE("fmi2GetFMUstate")
    if (!state) return refuse(s, "fmi2GetFMUstate: the FMUstate pointer is NULL");
    Saved *saved = claim(s, "fmi2GetFMUstate", *state);
    if (!saved) return fmi2Error;
    int was = s->state;
    fmi2FMUstate inner = NULL;
    fmi2Status status = judged(s, s->GetFMUstate(s->inner, &inner));
    if (status > fmi2Warning) {
        if (!*state) free_saved(s, saved);
        return status;
    }
    keep(s, saved, inner, was, s->start_time, s->next_time, state);
    return status;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    BEGIN_STATE("fmi2SetFMUstate")
    Saved *saved = ours(s, state);
    if (!saved) return refuse(s, "fmi2SetFMUstate: not a state of this instance (get one with fmi2GetFMUstate or "
                              "fmi2DeSerializeFMUstate)");
    fmi2Status status = judged(s, s->SetFMUstate(s->inner, saved->inner));
    if (status <= fmi2Warning) {
        /* A state from before the end of initialization: inputs are set in the slave's attributes again. */
        if (saved->state & (INSTANTIATED | INITIALIZATION_MODE)) s->exchange.attached = 0;
        restore(s, saved);
    }
    return status;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    BEGIN_STATE("fmi2FreeFMUstate")
    return free_state(s, "fmi2FreeFMUstate", state);
}

/* A serialized state: a Header (contract_common.h), then the inner library's bytes. */

static fmi2Status inner_size(Instance *s, Saved *saved, size_t *size) {
    *size = 0;
    fmi2Status status = judged(s, s->SerializedFMUstateSize(s->inner, saved->inner, size));
    if (status <= fmi2Warning && *size == 0)
        return refuse(s, "fmi2SerializeFMUstate: the model's state could not be serialized");
    return status;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    BEGIN_STATE("fmi2SerializedFMUstateSize")
    Saved *saved = ours(s, state);
    if (!saved || !size) return refuse(s, "fmi2SerializedFMUstateSize: not a state of this instance, or size is NULL");
    size_t n;
    fmi2Status status = inner_size(s, saved, &n);
    if (status > fmi2Warning) return status;
    *size = sizeof(Header) + n;
    return status;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    BEGIN_STATE("fmi2SerializeFMUstate")
    Saved *saved = ours(s, state);
    if (!saved || !bytes) return refuse(s, "fmi2SerializeFMUstate: not a state of this instance, or bytes is NULL");
    size_t n;
    fmi2Status status = inner_size(s, saved, &n);
    if (status > fmi2Warning) return status;
    if (size < sizeof(Header) + n)
        return refuse(s, "fmi2SerializeFMUstate: %zu bytes given, %zu needed (fmi2SerializedFMUstateSize)", size,
                      sizeof(Header) + n);
    status = judged(s, s->SerializeFMUstate(s->inner, saved->inner, bytes + sizeof(Header), n));
    if (status > fmi2Warning) return status;
    write_header(bytes, saved, n);
    return status;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    BEGIN_STATE("fmi2DeSerializeFMUstate")
    Header header;
    if (!read_header(s, "fmi2DeSerializeFMUstate", bytes, size, state, &header)) return fmi2Error;
    Saved *saved = claim(s, "fmi2DeSerializeFMUstate", *state);
    if (!saved) return fmi2Error;
    fmi2FMUstate inner = NULL;
    fmi2Status status = judged(s, s->DeSerializeFMUstate(s->inner, bytes + sizeof header, (size_t)header.length, &inner));
    if (status > fmi2Warning) {
        if (!*state) free_saved(s, saved);
        return status;
    }
#if CONTRACT_RUNS_PYTHON
    char why[1024];
    if (python_refusal(inner, why, sizeof why)) {
        if (s->FreeFMUstate) s->FreeFMUstate(s->inner, &inner);
        if (!*state) free_saved(s, saved);
        return refuse(s, "fmi2DeSerializeFMUstate: not a state of this FMU: %s", why);
    }
#endif
    keep(s, saved, inner, header.state, header.start_time, header.next_time, state);
    return status;
}
