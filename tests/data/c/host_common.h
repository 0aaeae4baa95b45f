/*
 * What every C test host shares, whatever its FMI version (fmi_host.h, FMI
 * 2.0: host.c, cosim_host.c, script_host.c; script_host3.c, FMI 3.0): dying
 * with a message, looking a symbol up, and reading whitespace-separated
 * tokens of a plan or script file.
 *
 * Header-only on purpose: each host is one gcc command.  HOST_INPUT names
 * what the host reads in its messages ("plan" unless the host says otherwise).
 */
#ifndef HOST_COMMON_H
#define HOST_COMMON_H

#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef HOST_INPUT
#define HOST_INPUT "plan"
#endif

static void die(const char *fmt, ...) __attribute__((format(printf, 1, 2), noreturn));
static void die(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "host: ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    exit(3);
}

static void *symbol(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) die("%s: %s", name, dlerror());
    return f;
}

/* Whitespace-separated tokens of a plan or script file. */
static char *next_token(FILE *in) {
    static char buf[8192];
    if (fscanf(in, "%8191s", buf) != 1) return NULL;
    return buf;
}

static char *token(FILE *in, const char *what) {
    char *t = next_token(in);
    if (!t) die(HOST_INPUT ": expected %s, got end of file", what);
    return t;
}

static double real_token(FILE *in, const char *what) {
    char *t = token(in, what), *end;
    double v = strtod(t, &end);  /* strtod reads %.17g text back exactly */
    if (*end) die(HOST_INPUT ": %s: %s is not a number", what, t);
    return v;
}

static long int_token(FILE *in, const char *what) {
    char *t = token(in, what), *end;
    long v = strtol(t, &end, 10);
    if (*end) die(HOST_INPUT ": %s: %s is not an integer", what, t);
    return v;
}

static char *copy(const char *s) {
    char *c = strdup(s);
    if (!c) die("out of memory");
    return c;
}

static void *allocate(size_t n, size_t size) {
    void *p = calloc(n ? n : 1, size);
    if (!p) die("out of memory");
    return p;
}

#endif
