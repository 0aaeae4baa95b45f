/*
 * FMI 2.0 status shim around pythonfmu's native library.
 *
 * Why: pythonfmu (0.7.0) maps every Python exception to fmi2Fatal and a
 * do_step() that returns False to fmi2Discard; a Python model has no way to
 * return fmi2Error, which is what FMI 2.0 prescribes for "this instance cannot
 * go on" (a bad parameter at initialization, a NaN input in a step), while
 * fmi2Fatal tells the importer that every FMU in the process is corrupted.
 *
 * How: build_fmus.py renames pythonfmu's library to <id>_pythonfmu.so and
 * installs this shim as <id>.so.  The shim forwards every call unchanged,
 * but gives the inner library its own logger callback, which passes each
 * message on to the importer and notes whether one was logged with status
 * fmi2Error.  The model logs its errors with that status and returns
 * normally (it never raises: see fmus/fmi_slave.py), so any call during which
 * an error was logged returns fmi2Error.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

/* Every function forwarded to pythonfmu's library, except fmi2Instantiate. */
#define INNER_FUNCTIONS(F)                                                                         \
    F(FreeInstance) F(SetDebugLogging) F(SetupExperiment) F(EnterInitializationMode)               \
    F(ExitInitializationMode) F(Terminate) F(Reset) F(GetReal) F(GetInteger) F(GetBoolean)         \
    F(GetString) F(SetReal) F(SetInteger) F(SetBoolean) F(SetString) F(GetFMUstate)                \
    F(SetFMUstate) F(FreeFMUstate) F(SerializedFMUstateSize) F(SerializeFMUstate)                  \
    F(DeSerializeFMUstate) F(GetDirectionalDerivative) F(SetRealInputDerivatives)                  \
    F(GetRealOutputDerivatives) F(DoStep) F(CancelStep) F(GetStatus) F(GetRealStatus)              \
    F(GetIntegerStatus) F(GetBooleanStatus) F(GetStringStatus)

typedef struct {
    void *lib;
    fmi2Component inner;
    fmi2CallbackFunctions host;  /* the importer's callbacks */
    fmi2CallbackFunctions mine;  /* what the inner library gets */
    int error_logged;
#define DECLARE(name) fmi2##name##TYPE *name;
    INNER_FUNCTIONS(DECLARE)
#undef DECLARE
} Shim;

static void shim_logger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    Shim *s = (Shim *)env;
    if (status == fmi2Error) s->error_logged = 1;
    if (!s->host.logger || !message) return;
    /* pythonfmu hands over the finished text as the format string.  Escape its
       '%' so that it stays text for any importer, formatting logger or not. */
    size_t n = strlen(message), k = 0;
    char *text = (char *)malloc(2 * n + 1);
    if (!text) return;
    for (size_t i = 0; i < n; i++) {
        if (message[i] == '%') text[k++] = '%';
        text[k++] = message[i];
    }
    text[k] = '\0';
    s->host.logger(s->host.componentEnvironment, instanceName, status, category, text);
    free(text);
}

static fmi2Status judged(Shim *s, fmi2Status status) {
    if (s->error_logged) status = fmi2Error;
    s->error_logged = 0;
    return status;
}

/*
 * pythonfmu 0.7.0 releases its global PyState twice when its library is
 * finalized (at dlclose or at process exit): once in the C++ destructor of the
 * static std::shared_ptr and again in its __attribute__((destructor))
 * finalizePythonInterpreter(), which assigns nullptr to the already destroyed
 * shared_ptr.  The double free corrupts the heap; glibc then aborts at exit
 * ("corrupted double-linked list" in libgfortran's fini, seen in every run of
 * case 2 here; valgrind shows finalizePythonInterpreter reading freed memory).
 * Calling finalizePythonInterpreter() *before* the static destructors makes
 * both later steps no-ops.  So the shim (1) never unloads pythonfmu's library,
 * (2) pins itself in memory (RTLD_NODELETE), so that (3) an atexit handler it
 * registers after loading that library runs at exit before the library's
 * static destructors (atexit handlers run last registered, first).
 */
typedef void finalize_fn(void);
static finalize_fn *inner_finalize = NULL;

static void finalize_inner_first(void) {
    if (inner_finalize) inner_finalize();
}

static void arrange_orderly_exit(void *lib) {
    static int arranged = 0;
    Dl_info info;
    if (arranged) return;
    arranged = 1;
    inner_finalize = (finalize_fn *)dlsym(lib, "finalizePythonInterpreter");
    if (dladdr((void *)&arrange_orderly_exit, &info) && info.dli_fname)
        dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
    atexit(finalize_inner_first);
}

static int inner_library_path(char *out, size_t size) {
    Dl_info info;
    if (!dladdr((void *)&inner_library_path, &info) || !info.dli_fname) return 0;
    const char *dot = strrchr(info.dli_fname, '.');
    size_t stem = dot ? (size_t)(dot - info.dli_fname) : strlen(info.dli_fname);
    const char *suffix = "_pythonfmu.so";
    if (stem + strlen(suffix) + 1 > size) return 0;
    memcpy(out, info.dli_fname, stem);
    strcpy(out + stem, suffix);
    return 1;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    char path[4096];
    Shim *s = (Shim *)calloc(1, sizeof(Shim));
    if (!s) return NULL;
    if (functions) s->host = *functions;
    s->mine = s->host;
    s->mine.logger = shim_logger;
    s->mine.componentEnvironment = s;
    if (!inner_library_path(path, sizeof path) || !(s->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL))) {
        if (s->host.logger)
            s->host.logger(s->host.componentEnvironment, instanceName, fmi2Fatal, "logStatusFatal",
                           "cannot load the pythonfmu library %s: %s", path, dlerror());
        free(s);
        return NULL;
    }
    arrange_orderly_exit(s->lib);
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)dlsym(s->lib, "fmi2Instantiate");
#define LOAD(name) s->name = (fmi2##name##TYPE *)dlsym(s->lib, "fmi2" #name);
    INNER_FUNCTIONS(LOAD)
#undef LOAD
    if (instantiate)
        s->inner = instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &s->mine, visible, loggingOn);
    if (!s->inner) {
        free(s);
        return NULL;
    }
    return s;
}

void fmi2FreeInstance(fmi2Component c) {
    Shim *s = (Shim *)c;
    if (!s) return;
    if (s->FreeInstance) s->FreeInstance(s->inner);
    /* pythonfmu's library is not dlclose'd (see arrange_orderly_exit); the
       next fmi2Instantiate dlopens the same file and gets the same handle. */
    free(s);
}

/* Forward a call; map the status as described at the top of this file. */
#define CALL(name, ...)                                                   \
    Shim *s = (Shim *)c;                                                  \
    if (!s || !s->name) return fmi2Error;                                 \
    s->error_logged = 0;                                                  \
    return judged(s, s->name(s->inner, ##__VA_ARGS__));

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { CALL(SetDebugLogging, on, n, cat) }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start, fmi2Boolean stopDef, fmi2Real stop) { CALL(SetupExperiment, tolDef, tol, start, stopDef, stop) }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { CALL(EnterInitializationMode) }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { CALL(ExitInitializationMode) }
fmi2Status fmi2Terminate(fmi2Component c) { CALL(Terminate) }
fmi2Status fmi2Reset(fmi2Component c) { CALL(Reset) }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) { CALL(GetReal, vr, n, v) }
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) { CALL(GetInteger, vr, n, v) }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { CALL(GetBoolean, vr, n, v) }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { CALL(GetString, vr, n, v) }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) { CALL(SetReal, vr, n, v) }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { CALL(SetInteger, vr, n, v) }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { CALL(SetBoolean, vr, n, v) }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { CALL(SetString, vr, n, v) }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) { CALL(GetFMUstate, st) }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) { CALL(SetFMUstate, st) }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) { CALL(FreeFMUstate, st) }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *size) { CALL(SerializedFMUstateSize, st, size) }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[], size_t size) { CALL(SerializeFMUstate, st, b, size) }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *st) { CALL(DeSerializeFMUstate, b, size, st) }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) { CALL(GetDirectionalDerivative, u, nu, z, nz, dv, dz) }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], const fmi2Real v[]) { CALL(SetRealInputDerivatives, vr, n, order, v) }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], fmi2Real v[]) { CALL(GetRealOutputDerivatives, vr, n, order, v) }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) { CALL(DoStep, t, h, noSetPrior) }
fmi2Status fmi2CancelStep(fmi2Component c) { CALL(CancelStep) }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { CALL(GetStatus, k, v) }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { CALL(GetRealStatus, k, v) }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { CALL(GetIntegerStatus, k, v) }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { CALL(GetBooleanStatus, k, v) }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { CALL(GetStringStatus, k, v) }
