/*
 * What the contract layer (contract.c) needs to run pythonfmu's library in
 * any host: a Python C API in the process (have_python), the inner library's
 * path, and an orderly shutdown of pythonfmu at exit (arrange_orderly_exit).
 * Compiled into the same shared object as contract.c.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <wchar.h>

#include "python_loader.h"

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

void arrange_orderly_exit(void *lib) {
    static int arranged = 0;
    Dl_info info;
    if (arranged) return;
    arranged = 1;
    inner_finalize = (finalize_fn *)dlsym(lib, "finalizePythonInterpreter");
    if (dladdr((void *)&arrange_orderly_exit, &info) && info.dli_fname)
        dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
    atexit(finalize_inner_first);
}

int inner_library_path(char *out, size_t size, const char *suffix) {
    Dl_info info;
    if (!dladdr((void *)&inner_library_path, &info) || !info.dli_fname) return 0;
    const char *dot = strrchr(info.dli_fname, '.');
    size_t stem = dot ? (size_t)(dot - info.dli_fname) : strlen(info.dli_fname);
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
 * Python itself is then started by python_init.c.
 */
#define LIBPYTHON_VARIABLE "QUADPAYLOAD_LIBPYTHON"
#define BUILD_RECORD "build_python.txt"

void append(Text *t, const char *fmt, ...) {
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

/* The first line of resources/<name> (slavemodule.txt), or 0 if there is none. */
static int recorded_line(const char *resources, const char *name, char *out, size_t size) {
    char path[4200], line[1024];
    int found = 0;
    if ((size_t)snprintf(path, sizeof path, "%s/%s", resources, name) >= sizeof path) return 0;
    FILE *in = fopen(path, "r");
    if (!in) return 0;
    if (fgets(line, sizeof line, in)) {
        line[strcspn(line, "\r\n")] = '\0';
        if (*line && strlen(line) < size && !strchr(line, '/')) {
            strcpy(out, line);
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

/*
 * The libpython that built the FMU, loaded into a host without Python, finds
 * its standard library from its home; unless told, Python derives the home
 * from "python3" on PATH, which in a host's plain environment
 * (PATH=/usr/bin:/bin) is the system's Python: another standard library,
 * whose extension modules are not this libpython's ("No module named
 * '_struct'").  So, unless the user set PYTHONHOME, the home recorded at
 * build time (resources/build_python.txt, line "home PREFIX") is given to
 * Python before pythonfmu initializes it.  Py_SetPythonHome is deprecated
 * since 3.11 but present through 3.13, the versions the FMUs run on; without
 * it Python's own search stands.
 */
typedef wchar_t *decode_fn(const char *, size_t *);
typedef void set_home_fn(const wchar_t *);

static char build_home[4096]; /* the recorded home, once the recorded libpython is loaded */

static void use_build_home(void) {
    const char *given = getenv("PYTHONHOME");
    const char *home = build_home;
    if ((given && *given) || !*home) return;
    int (*initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    decode_fn *decode = (decode_fn *)dlsym(RTLD_DEFAULT, "Py_DecodeLocale");
    set_home_fn *set_home = (set_home_fn *)dlsym(RTLD_DEFAULT, "Py_SetPythonHome");
    if (!initialized || initialized() || !decode || !set_home) return;
    wchar_t *wide = decode(home, NULL); /* kept for the process's life, as Python requires */
    if (wide) set_home(wide);
}

static pthread_mutex_t python_lock = PTHREAD_MUTEX_INITIALIZER;

/* 1 if the Python C API is (now) global in the process; else 0 with the message in `message`. */
int have_python(const char *resource_location, Text *message) {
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
        if ((ok = load_libpython(file, &looked))) {
            if (!recorded(resources, "home", build_home, sizeof build_home)) build_home[0] = '\0';
            goto done;
        }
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
    if (ok) {
        /* Python started with PyConfig (python_init.c), or, for a libpython of another version than the
           headers the layer was compiled with, left to pythonfmu with the build's home. */
        int started = start_python(build_home, message);
        if (started < 0) use_build_home();
        ok = started != 0;
    }
    return ok;
}


/*
 * The slave's fmiXDeSerializeFMUstate answers bytes that are no state of the
 * FMU with the reason, a Python str, where a state is bytes (fmus/slave_common.py):
 * 1 if `state` is such a str, its text in `why`.  Read with the GIL held
 * (PyGILState_Ensure: any host thread), through the symbols python_loader.c
 * made global; a PyObject's second word is its type in every CPython the FMUs
 * run on (3.8 to 3.13, the default build).
 */
typedef int gil_ensure_fn(void);
typedef void gil_release_fn(int);
typedef const char *utf8_fn(void *, long *);
typedef void clear_fn(void);

int python_refusal(void *state, char *why, size_t size) {
    void *str_type = dlsym(RTLD_DEFAULT, "PyUnicode_Type");
    gil_ensure_fn *ensure = (gil_ensure_fn *)dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    gil_release_fn *release = (gil_release_fn *)dlsym(RTLD_DEFAULT, "PyGILState_Release");
    utf8_fn *utf8 = (utf8_fn *)dlsym(RTLD_DEFAULT, "PyUnicode_AsUTF8AndSize");
    clear_fn *clear = (clear_fn *)dlsym(RTLD_DEFAULT, "PyErr_Clear");
    if (!state || !str_type || !ensure || !release || !utf8 || !clear) return 0;
    int gil = ensure();
    int refused = ((void **)state)[1] == str_type;
    if (refused) {
        long n = 0;
        const char *text = utf8(state, &n);
        if (text) {
            snprintf(why, size, "%.*s", (int)(n < (long)size ? n : (long)size - 1), text);
        } else {
            clear();
            snprintf(why, size, "(no reason given)");
        }
    }
    release(gil);
    return refused;
}

/*
 * pythonfmu builds a std::string from the resource location (NULL: abort)
 * and imports the entry script named in slavemodule.txt from it (missing:
 * a crash later, or no return at all in pythonfmu3): so the layer looks
 * first.  `location` is the FMI 2.0 file: URI (`is_uri`) or the FMI 3.0 path
 * of the resources folder; `entry` asks for slavemodule.txt and its script
 * too (the Python FMUs).  1 if all is there; else 0 with the problem in
 * `message`, which names `function` and `what` (the argument).
 */
int resources_ok(const char *function, const char *what, const char *location, int is_uri, int entry, Text *message) {
    char path[4096], module[512] = "", script[4700];
    struct stat st;
    if (!location || !*location) {
        append(message, "%s: %s is %s: it must be the %s of this FMU's resources folder", function, what,
               location ? "empty" : "NULL", is_uri ? "file: URI" : "path");
        return 0;
    }
    if (is_uri && strncmp(location, "file:", 5)) {
        append(message, "%s: %s %.1000s is not a file: URI (file:///path/to/resources): this FMU reads its resources "
               "from a local folder", function, what, location);
        return 0;
    }
    if (!uri_to_path(location, path, sizeof path)) {
        append(message, "%s: %s is longer than %zu bytes", function, what, sizeof path);
        return 0;
    }
    if (stat(path, &st) || !S_ISDIR(st.st_mode)) {
        append(message, "%s: %s %.1000s: the folder %.1000s does not exist (or is no folder): give the resources "
               "folder of the unpacked FMU", function, what, location, path);
        return 0;
    }
    if (entry && !recorded_line(path, "slavemodule.txt", module, sizeof module)) {
        append(message, "%s: %s %.1000s holds no slavemodule.txt: not the resources folder of this FMU", function,
               what, path);
        return 0;
    }
    if (entry && (snprintf(script, sizeof script, "%s/%s.py", path, module) >= (int)sizeof script ||
                  access(script, R_OK))) {
        append(message, "%s: the entry script %s.py is missing from the resources folder %.1000s: unpack the whole "
               "FMU again", function, module, path);
        return 0;
    }
    return 1;
}
