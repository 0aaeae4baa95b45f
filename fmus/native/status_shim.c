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
 *
 * It also makes the Python C API available to pythonfmu's library in a host
 * that does not run Python (see have_python below), and orders pythonfmu's
 * shutdown at exit (see arrange_orderly_exit).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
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

/* Log finished text through the host's logger.  The text is the format
   string, its '%' escaped, so that it stays text for any importer,
   formatting logger or not. */
static void log_text(const fmi2CallbackFunctions *host, fmi2String instanceName, fmi2Status status,
                     fmi2String category, const char *message) {
    size_t n = strlen(message), k = 0;
    char *text = (char *)malloc(2 * n + 1);
    if (!text) return;
    for (size_t i = 0; i < n; i++) {
        if (message[i] == '%') text[k++] = '%';
        text[k++] = message[i];
    }
    text[k] = '\0';
    host->logger(host->componentEnvironment, instanceName, status, category, text);
    free(text);
}

static void shim_logger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    Shim *s = (Shim *)env;
    if (status == fmi2Error) s->error_logged = 1;
    if (!s->host.logger || !message) return;
    /* pythonfmu hands over the finished text as the format string. */
    log_text(&s->host, instanceName, status, category, message);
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

/*
 * pythonfmu's library calls the Python C API without linking libpython, so
 * loading it fails ("undefined symbol: _Py_NoneStruct") unless the process
 * already has Python's symbols global.  A Python host (fmpy, libcosimpy,
 * ecospy) has them; a C or C++ host (fmuCheck, fmusim, OMSimulator) does not.
 * So, unless the process has them, the shim loads a shared libpython with
 * RTLD_GLOBAL before pythonfmu's library, taking the first that loads of:
 *   1. the file named by the environment variable QUADPAYLOAD_LIBPYTHON;
 *   2. the libpython of the interpreter that built the FMU, recorded in
 *      resources/build_python.txt (line "libpython PATH");
 *   3. that Python version's soname (line "soname", e.g. libpython3.11.so.1.0)
 *      on the dynamic loader's path (Debian/Ubuntu: package libpython3.11).
 * It is loaded once per process and never unloaded.  If none loads,
 * fmi2Instantiate logs one message saying where it looked and what to
 * install or set, and returns NULL.  (numpy: see fmus/build_python.py.)
 */
#define LIBPYTHON_VARIABLE "QUADPAYLOAD_LIBPYTHON"
#define BUILD_RECORD "build_python.txt"

typedef struct {
    char text[8192];
    size_t used;
} Text;

static void append(Text *t, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void append(Text *t, const char *fmt, ...) {
    va_list ap;
    if (t->used >= sizeof t->text) return;
    va_start(ap, fmt);
    int n = vsnprintf(t->text + t->used, sizeof t->text - t->used, fmt, ap);
    va_end(ap);
    if (n > 0) t->used += (size_t)n;
    if (t->used >= sizeof t->text) t->used = sizeof t->text - 1;
}

/* The file path of a file: URI (file:///a%20b, file:/a, file://localhost/a). */
static int uri_to_path(const char *uri, char *out, size_t size) {
    if (!uri) return 0;
    if (!strncmp(uri, "file://localhost/", 17)) uri += 16;
    else if (!strncmp(uri, "file:///", 8)) uri += 7;
    else if (!strncmp(uri, "file:/", 6)) uri += 5;
    size_t k = 0;
    for (const char *c = uri; *c; c++) {
        if (k + 1 >= size) return 0;
        unsigned hex;
        if (c[0] == '%' && c[1] && c[2] && sscanf(c + 1, "%2x", &hex) == 1) {
            out[k++] = (char)hex;
            c += 2;
        } else {
            out[k++] = *c;
        }
    }
    out[k] = '\0';
    while (k > 1 && out[k - 1] == '/') out[--k] = '\0';
    return 1;
}

/* The value of "key value" in resources/build_python.txt, or 0. */
static int recorded(const char *resources, const char *key, char *out, size_t size) {
    char path[4096], line[4096];
    size_t n = strlen(key);
    int found = 0;
    if ((size_t)snprintf(path, sizeof path, "%s/%s", resources, BUILD_RECORD) >= sizeof path) return 0;
    FILE *in = fopen(path, "r");
    if (!in) return 0;
    while (!found && fgets(line, sizeof line, in)) {
        line[strcspn(line, "\r\n")] = '\0';
        if (!strncmp(line, key, n) && line[n] == ' ' && line[n + 1] && strlen(line + n + 1) < size) {
            strcpy(out, line + n + 1);
            found = 1;
        }
    }
    fclose(in);
    return found;
}

/* Load a libpython with global symbols; on failure note why in `why`.  It
   is first loaded locally, so that a file that is no libpython leaves no
   global symbols behind. */
static int load_libpython(const char *file, Text *why) {
    void *lib = dlopen(file, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        const char *error = dlerror();
        append(why, " (%s)", error ? error : "cannot be loaded");
        return 0;
    }
    /* _Py_Dealloc: exported by CPython 3.8 and newer, which pythonfmu's
       stable-ABI library needs; Python 2 and other libraries lack it. */
    if (!dlsym(lib, "Py_IsInitialized") || !dlsym(lib, "_Py_Dealloc")) {
        append(why, " (not a libpython of Python 3.8 or newer)");
        dlclose(lib);
        return 0;
    }
    if (!dlopen(file, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL | RTLD_NODELETE)) {
        const char *error = dlerror();
        append(why, " (%s)", error ? error : "cannot be made global");
        dlclose(lib);
        return 0;
    }
    return 1;
}

static pthread_mutex_t python_lock = PTHREAD_MUTEX_INITIALIZER;

/* 1 if the Python C API is (now) global in the process; else 0 with the message in `message`. */
static int have_python(const char *resource_location, Text *message) {
    static int loaded = 0;
    char resources[4096] = "", file[4096], soname[256] = "", version[64] = "?";
    Text looked = {{0}, 0};
    int ok = 0;
    pthread_mutex_lock(&python_lock);
    if (loaded || dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        ok = loaded = 1;
        goto done;
    }
    int have_resources = uri_to_path(resource_location, resources, sizeof resources);
    const char *named = getenv(LIBPYTHON_VARIABLE);
    if (named && *named) {
        append(&looked, "%s=%s", LIBPYTHON_VARIABLE, named);
        if ((ok = load_libpython(named, &looked))) goto done;
    } else {
        append(&looked, "%s (not set)", LIBPYTHON_VARIABLE);
    }
    if (have_resources) recorded(resources, "version", version, sizeof version);
    if (have_resources && recorded(resources, "libpython", file, sizeof file)) {
        append(&looked, "; %s, the libpython that built the FMU", file);
        if ((ok = load_libpython(file, &looked))) goto done;
    } else {
        append(&looked, "; no libpython recorded in %s/%s", have_resources ? resources : "(no resources)", BUILD_RECORD);
    }
    if (have_resources && recorded(resources, "soname", soname, sizeof soname)) {
        append(&looked, "; %s on the loader's path", soname);
        if ((ok = load_libpython(soname, &looked))) goto done;
    }
    append(message,
           "cannot start Python for this FMU: the process has no Python and no shared libpython could be "
           "loaded. Looked for: %s. Install the shared library of Python %s (Debian/Ubuntu: apt-get install "
           "libpython%s; pyenv: build with PYTHON_CONFIGURE_OPTS=--enable-shared) and numpy for it, or set %s "
           "to the libpython file (libpython3.X.so.1.0) of a Python that has numpy",
           looked.text, version, version, LIBPYTHON_VARIABLE);
done:
    if (ok) loaded = 1;
    pthread_mutex_unlock(&python_lock);
    return ok;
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
    Text no_python = {{0}, 0};
    if (!have_python(fmuResourceLocation, &no_python)) {
        if (s->host.logger) log_text(&s->host, instanceName, fmi2Error, "logStatusError", no_python.text);
        free(s);
        return NULL;
    }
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
