/*
 * What the FMI 2.0 test hosts (host.c, cosim_host.c, script_host.c) share:
 * preloading libpython, loading an FMU's binary, a printing logger, a status
 * check and the plan files' value lists; with what every host shares,
 * whatever its FMI version (host_common.h).
 *
 * Header-only on purpose: each host is one gcc command,
 *     gcc -O2 -Wall -I <fmpy>/c-code host.c -o host -ldl
 */
#ifndef FMI_HOST_H
#define FMI_HOST_H

#include "host_common.h"
#include "fmi2Functions.h"

/* The FMI functions a co-simulation host needs. */
typedef struct {
    void *lib;
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2GetRealTYPE *GetReal;
    fmi2SetRealTYPE *SetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2DoStepTYPE *DoStep;
} FmuLib;

/* A plain pythonfmu FMU's native library calls the Python C API but does not
 * link libpython: its symbols must be global in the process before the FMU
 * is loaded.  (Our FMUs load a libpython themselves, so the tests run without
 * this.)  The path comes from --libpython or the environment variable
 * FMU_HOST_LIBPYTHON; with neither, nothing is preloaded. */
static void preload_libpython(const char *path) {
    if (!path || !*path) path = getenv("FMU_HOST_LIBPYTHON");
    if (!path || !*path) return;
    if (!dlopen(path, RTLD_NOW | RTLD_GLOBAL)) die("cannot load libpython %s: %s", path, dlerror());
}

/* Load binaries/linux64/<id>.so.  It is never dlclose'd: pythonfmu's library
 * must not be unloaded while the interpreter lives. */
static void load_fmu(FmuLib *f, const char *binary) {
    memset(f, 0, sizeof *f);
    f->lib = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) die("cannot load %s: %s", binary, dlerror());
#define S(name) f->name = (fmi2##name##TYPE *)symbol(f->lib, "fmi2" #name);
    S(Instantiate) S(FreeInstance) S(SetupExperiment) S(EnterInitializationMode)
    S(ExitInitializationMode) S(Terminate) S(GetReal) S(SetReal) S(GetInteger) S(SetInteger) S(DoStep)
#undef S
}

static const char *status_name(fmi2Status s) {
    static const char *names[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};
    return (unsigned)s < 6 ? names[s] : "?";
}

/* Prints every message; a warning or worse is also what makes the call fail
 * the check below, so the message is there to explain it. */
static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "log [%s] %s %s: ", instance ? instance : "?", status_name(status), category ? category : "");
    vfprintf(stderr, message ? message : "", ap);
    fprintf(stderr, "\n");
    va_end(ap);
}

static const fmi2CallbackFunctions CALLBACKS = {logger, calloc, free, NULL, NULL};

/* Anything but fmi2OK ends the process with status 4. */
static void check(fmi2Status status, const char *who, const char *call) {
    if (status != fmi2OK) {
        fprintf(stderr, "host: %s: %s returned fmi2%s\n", who, call, status_name(status));
        exit(4);
    }
}

/* The plan files' value lists: "outputs N vr...", "real N (vr value)...",
   "integer N (vr value)...". */
static void read_vrs(FILE *in, size_t *n, fmi2ValueReference **vr, const char *what) {
    *n = (size_t)int_token(in, what);
    *vr = allocate(*n, sizeof **vr);
    for (size_t i = 0; i < *n; i++) (*vr)[i] = (fmi2ValueReference)int_token(in, what);
}

static void read_reals(FILE *in, size_t *n, fmi2ValueReference **vr, fmi2Real **val, const char *what) {
    *n = (size_t)int_token(in, what);
    *vr = allocate(*n, sizeof **vr);
    *val = allocate(*n, sizeof **val);
    for (size_t i = 0; i < *n; i++) {
        (*vr)[i] = (fmi2ValueReference)int_token(in, what);
        (*val)[i] = real_token(in, what);
    }
}

static void read_integers(FILE *in, size_t *n, fmi2ValueReference **vr, fmi2Integer **val, const char *what) {
    *n = (size_t)int_token(in, what);
    *vr = allocate(*n, sizeof **vr);
    *val = allocate(*n, sizeof **val);
    for (size_t i = 0; i < *n; i++) {
        (*vr)[i] = (fmi2ValueReference)int_token(in, what);
        (*val)[i] = (fmi2Integer)int_token(in, what);
    }
}

#endif
