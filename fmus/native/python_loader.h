/* See python_loader.c. */
#ifndef QUADPAYLOAD_PYTHON_LOADER_H
#define QUADPAYLOAD_PYTHON_LOADER_H

#include <stddef.h>

/* Not exported: only the fmi2 functions are the library's interface. */
#define HIDDEN __attribute__((visibility("hidden")))

typedef struct {
    char text[8192];
    size_t used;
} Text;

HIDDEN void append(Text *t, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* 1 if the Python C API is (now) global in the process; else 0 with why in `message`. */
HIDDEN int have_python(const char *resource_location, Text *message);

/* The path of the library this one stands in front of: this file's stem plus `suffix`. */
HIDDEN int inner_library_path(char *out, size_t size, const char *suffix);

/* Start Python with PyConfig if the process has not (python_init.c): 1 if it runs, 0 if it cannot start (why
   in `message`), -1 if that is left to pythonfmu (a libpython of another version than the compiled headers). */
HIDDEN int start_python(const char *home, Text *message);

/* 1 if `location` names this FMU's resources folder (with its entry script if `entry`); else 0, why in `message`. */
HIDDEN int resources_ok(const char *function, const char *what, const char *location, int is_uri, int entry,
                        Text *message);

/* 1 if `state`, made by the slave's deserialization, is its refusal (a str), the reason in `why`. */
HIDDEN int python_refusal(void *state, char *why, size_t size);

/* Make pythonfmu's finalizer run before its static destructors at exit. */
HIDDEN void arrange_orderly_exit(void *lib);

#endif
