/*
 * What the two script hosts (script_host.c, FMI 2.0; script_host3.c, FMI 3.0)
 * share: the instance and FMU state slots, the script's counts and value
 * references, the serialization buffer, and the loop over the script's
 * commands (new, free, call).
 *
 * A host defines before including it: the types ScriptInstance, ScriptState,
 * ScriptStatus, ScriptValueReference and ScriptByte; HOST_NAME (its program
 * name), SCRIPT_HEAD (what the first line holds, for the message) and
 * ID_WHAT, RESOURCES_WHAT (what its two tokens are); and after it, the
 * functions declared under "the host's" below.
 */
#ifndef SCRIPT_COMMON_H
#define SCRIPT_COMMON_H

#include "host_common.h"

#define SLOTS 8

static void *lib;
static ScriptInstance instances[SLOTS];
static ScriptState states[SLOTS][SLOTS];
static ScriptByte *buffer;
static size_t buffer_size;

/* -- the host's ----------------------------------------------------------------------------- */

/* Once the library is loaded: look its instantiation functions up. */
static void loaded(void);
/* Instantiate with the script's resources and GUID or token; NULL if the FMU refuses. */
static ScriptInstance instantiate_instance(const char *resources, const char *id, long logging);
static void free_instance(ScriptInstance instance);
/* Call FUNCTION `name` on slot i with its arguments from the script. */
static ScriptStatus call(FILE *in, long i, const char *name);
static const char *status_name(ScriptStatus s);

/* -- shared --------------------------------------------------------------------------------- */

static void *fn(const char *name) { return symbol(lib, name); }

static long slot(FILE *in, const char *what) {
    long i = int_token(in, what);
    if (i < 0 || i >= SLOTS) die("script: %s %ld out of range", what, i);
    return i;
}

static size_t count(FILE *in) {
    long n = int_token(in, "count");
    if (n < 0 || n > 4096) die("script: count %ld out of range", n);
    return (size_t)n;
}

static ScriptValueReference *references(FILE *in, size_t n) {
    ScriptValueReference *vr = (ScriptValueReference *)allocate(n, sizeof *vr);
    for (size_t i = 0; i < n; i++) vr[i] = (ScriptValueReference)strtoul(token(in, "value reference"), NULL, 10);
    return vr;
}

/* Print the values a getter returned, each with `format` ("%a", "%d"). */
#define PRINT_VALUES(format, v, n, as)                                       \
    do {                                                                     \
        printf("values");                                                    \
        for (size_t k_ = 0; k_ < (n); k_++) printf(" " format, as((v)[k_])); \
        printf("\n");                                                        \
    } while (0)

/* A getter's command "N VR...": `call` (an expression of vr, n and v) fills
   the n values of type T, printed with `format` (after `as`); the status is returned. */
#define SCRIPT_GET(T, call, format, as)                                     \
    do {                                                                    \
        size_t n = count(in);                                               \
        ScriptValueReference *vr = references(in, n);                       \
        T *v = (T *)allocate(n, sizeof *v);                                 \
        ScriptStatus s = call;                                              \
        PRINT_VALUES(format, v, n, as);                                     \
        free(vr);                                                           \
        free(v);                                                            \
        return s;                                                           \
    } while (0)

/* A setter's command "N VR... VALUE...": each value is `read` (an expression of in), then `call`. */
#define SCRIPT_SET(T, read, call)                                           \
    do {                                                                    \
        size_t n = count(in);                                               \
        ScriptValueReference *vr = references(in, n);                       \
        T *v = (T *)allocate(n, sizeof *v);                                 \
        for (size_t k = 0; k < n; k++) v[k] = read;                         \
        ScriptStatus s = call;                                              \
        free(vr);                                                           \
        free(v);                                                            \
        return s;                                                           \
    } while (0)

/* The buffer for a serialized state of `size` bytes. */
static ScriptByte *fresh_buffer(size_t size) {
    free(buffer);
    buffer = (ScriptByte *)allocate(size, 1);
    buffer_size = size;
    return buffer;
}

static int run_script(int argc, char **argv) {
    if (argc != 3) die("usage: " HOST_NAME " BINARY.so SCRIPT");
    FILE *in = fopen(argv[2], "r");
    if (!in) die("cannot open %s", argv[2]);
    if (strcmp(token(in, "fmu"), "fmu")) die("script: must start with '" SCRIPT_HEAD "'");
    char *resources = copy(token(in, RESOURCES_WHAT)), *id = copy(token(in, ID_WHAT));
    /* the words NULL and EMPTY stand for a NULL pointer and an empty string (the instantiation tests) */
    if (!strcmp(resources, "NULL")) resources = NULL;
    else if (!strcmp(resources, "EMPTY")) resources[0] = '\0';
    if (!strcmp(id, "EMPTY")) id[0] = '\0';
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) die("cannot load %s: %s", argv[1], dlerror());
    loaded();
    for (char *command; (command = next_token(in));) {
        if (!strcmp(command, "new")) {
            long i = slot(in, "instance");
            long logging = int_token(in, "logging");
            instances[i] = instantiate_instance(resources, id, logging);
            printf("new %ld %s\n", i, instances[i] ? "ok" : "null");
        } else if (!strcmp(command, "free")) {
            long i = slot(in, "instance");
            free_instance(instances[i]);
            instances[i] = NULL;
            memset(states[i], 0, sizeof states[i]);
            printf("freed %ld\n", i);
        } else if (!strcmp(command, "call")) {
            long i = slot(in, "instance");
            char *name = copy(token(in, "function"));
            ScriptStatus s = call(in, i, name);
            printf("status %s %s\n", name, status_name(s));
            free(name);
        } else {
            die("script: unknown command %s", command);
        }
        fflush(stdout);
    }
    free(buffer);
    free(resources);
    free(id);
    return 0;
}

#endif
