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

/* Make pythonfmu's finalizer run before its static destructors at exit. */
HIDDEN void arrange_orderly_exit(void *lib);

#endif
