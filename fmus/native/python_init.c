/*
 * Starting Python in a host that has none (python_loader.c loaded a
 * libpython): with PyConfig, whose PyStatus says what went wrong, rather
 * than pythonfmu's Py_Initialize, which ends the host process on a bad
 * path configuration (PYTHONHOME=/nonexistent: "Fatal Python error: init_fs_encoding").
 *
 * As pythonfmu's own PyState does, Python is initialized on a thread of its
 * own, which finalizes it at exit (CPython wants both on one thread; a host
 * may instantiate from any thread and exit from another).  Once the
 * interpreter is up, that thread imports what every FMU imports first
 * (struct, as numpy does): a PYTHONHOME that names another Python's home
 * (PYTHONHOME=/usr with a libpython of /opt or pyenv) starts an interpreter
 * whose extension modules are not this libpython's, and the message then
 * leads with PYTHONHOME and what to do, "No module named '_struct'" being
 * only its closing detail.
 *
 * Python.h gives the layout of PyConfig and PyStatus only: every function is
 * looked up in the process (python_loader.c made libpython global), and the
 * layout is used only if the libpython is the version compiled against.
 * Compiled into the contract layer's shared object; without Python.h
 * (QUADPAYLOAD_NO_PYTHON_H) pythonfmu initializes Python as before.
 */
#ifndef QUADPAYLOAD_NO_PYTHON_H
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#endif

#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "python_loader.h"

#ifdef QUADPAYLOAD_NO_PYTHON_H

int start_python(const char *home, Text *message) {
    (void)home;
    (void)message;
    return -1;
}

#else

#define LOOK_UP(name) __typeof__(&name) p_##name = (__typeof__(&name))dlsym(RTLD_DEFAULT, #name)

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static pthread_cond_t changed = PTHREAD_COND_INITIALIZER;
static pthread_t thread;
static enum { NOT_STARTED, STARTING, RUNNING, FAILED, FINISH, FINISHED } phase = NOT_STARTED;
static Text failure = {{0}, 0};
static char home_given[4096];

static void set_phase(int next) {
    pthread_mutex_lock(&lock);
    phase = next;
    pthread_cond_broadcast(&changed);
    pthread_mutex_unlock(&lock);
}

static const char *pythonhome(void) {
    const char *value = getenv("PYTHONHOME");
    return value && *value ? value : NULL;
}

/* The text of the current exception (cleared), or "?" */
static void exception_text(char *out, size_t size) {
    LOOK_UP(PyErr_Fetch);
    LOOK_UP(PyObject_Str);
    LOOK_UP(PyUnicode_AsUTF8);
    LOOK_UP(Py_DecRef);
    LOOK_UP(PyErr_Clear);
    PyObject *type = NULL, *value = NULL, *traceback = NULL;
    snprintf(out, size, "?");
    if (!p_PyErr_Fetch || !p_PyObject_Str || !p_PyUnicode_AsUTF8 || !p_Py_DecRef || !p_PyErr_Clear) return;
    p_PyErr_Fetch(&type, &value, &traceback);
    PyObject *text = value ? p_PyObject_Str(value) : NULL;
    const char *utf8 = text ? p_PyUnicode_AsUTF8(text) : NULL;
    if (utf8) snprintf(out, size, "%s", utf8);
    p_PyErr_Clear();
    if (text) p_Py_DecRef(text);
    if (type) p_Py_DecRef(type);
    if (value) p_Py_DecRef(value);
    if (traceback) p_Py_DecRef(traceback);
}

/*
 * The message: PYTHONHOME and what to do first, because that is what the
 * user can change; what Python itself reported ("No module named '_struct'",
 * "init_fs_encoding: ...") follows as a detail, since it names a symptom of
 * the wrong home, not its cause.
 */
static void fail_with_home(const char *given, const char *detail) {
    append(&failure, "cannot start Python for this FMU: ");
    if (given && *home_given)
        append(&failure, "PYTHONHOME is set to %s, which is not the home (the prefix) of the Python whose libpython "
               "the FMU loaded (%s, recorded at build time): unset PYTHONHOME, or set it to %s", given, home_given,
               home_given);
    else if (given)
        append(&failure, "PYTHONHOME is set to %s, which is not the home (the prefix) of the Python whose libpython "
               "the FMU loaded: unset PYTHONHOME, or set it to that Python's home", given);
    else
        append(&failure, "PYTHONHOME is not set and the home %s did not work: set PYTHONHOME to the home (the "
               "prefix) of the Python whose libpython the FMU loaded", *home_given ? home_given : "Python found itself");
    append(&failure, ". Detail: %s", detail);
}

static void *python_thread(void *unused) {
    (void)unused;
    LOOK_UP(PyConfig_InitPythonConfig);
    LOOK_UP(PyConfig_SetBytesString);
    LOOK_UP(PyConfig_Clear);
    LOOK_UP(Py_InitializeFromConfig);
    LOOK_UP(PyStatus_Exception);
    LOOK_UP(PyImport_ImportModule);
    LOOK_UP(Py_DecRef);
    LOOK_UP(PyEval_SaveThread);
    LOOK_UP(PyEval_RestoreThread);
    LOOK_UP(Py_FinalizeEx);
    LOOK_UP(PyPreConfig_InitPythonConfig);
    LOOK_UP(Py_PreInitialize);
    const char *given = pythonhome();
    /* As Py_Initialize: the host's C locale is not coerced (that would set LC_CTYPE in its environment). */
    PyPreConfig pre;
    p_PyPreConfig_InitPythonConfig(&pre);
    pre.coerce_c_locale = 0;
    pre.coerce_c_locale_warn = 0;
    PyStatus status = p_Py_PreInitialize(&pre);
    PyConfig config;
    p_PyConfig_InitPythonConfig(&config);
    if (!p_PyStatus_Exception(status))
        status = p_PyConfig_SetBytesString(&config, &config.program_name, "./PythonFMU");
    if (!p_PyStatus_Exception(status) && !given && *home_given)
        status = p_PyConfig_SetBytesString(&config, &config.home, home_given);
    if (!p_PyStatus_Exception(status)) status = p_Py_InitializeFromConfig(&config);
    p_PyConfig_Clear(&config);
    if (p_PyStatus_Exception(status)) {
        char why[1024];
        snprintf(why, sizeof why, "Python's start failed in %s%s%s", status.func ? status.func : "",
                 status.func ? ": " : "", status.err_msg ? status.err_msg : "error");
        fail_with_home(given, why);
        set_phase(FAILED);
        return NULL;
    }
    PyObject *module = p_PyImport_ImportModule("struct");
    if (!module) {
        char error[1024], why[1100];
        exception_text(error, sizeof error);
        snprintf(why, sizeof why, "the interpreter started but its standard library does not import (%s)", error);
        fail_with_home(given, why);
        PyThreadState *state = p_PyEval_SaveThread();
        set_phase(FAILED);
        pthread_mutex_lock(&lock);
        while (phase != FINISH) pthread_cond_wait(&changed, &lock);
        pthread_mutex_unlock(&lock);
        p_PyEval_RestoreThread(state);
        return NULL;  /* not finalized: an interpreter that cannot import struct may not finalize cleanly either */
    }
    p_Py_DecRef(module);
    PyThreadState *state = p_PyEval_SaveThread(); /* the GIL free for the host's threads (PyGILState_Ensure) */
    set_phase(RUNNING);
    pthread_mutex_lock(&lock);
    while (phase != FINISH) pthread_cond_wait(&changed, &lock);
    pthread_mutex_unlock(&lock);
    p_PyEval_RestoreThread(state);
    p_Py_FinalizeEx();
    return NULL;
}

/* At exit, after pythonfmu's own finalizer (registered later, run earlier). */
static void finish_python(void) {
    pthread_mutex_lock(&lock);
    int started = phase == RUNNING || phase == FAILED;
    if (started) phase = FINISH;
    pthread_cond_broadcast(&changed);
    pthread_mutex_unlock(&lock);
    if (started) pthread_join(thread, NULL);
}

int start_python(const char *home, Text *message) {
    LOOK_UP(Py_IsInitialized);
    LOOK_UP(Py_GetVersion);
    LOOK_UP(PyConfig_InitPythonConfig);
    LOOK_UP(Py_InitializeFromConfig);
    char compiled[16];
    snprintf(compiled, sizeof compiled, "%d.%d.", PY_MAJOR_VERSION, PY_MINOR_VERSION);
    LOOK_UP(Py_PreInitialize);
    if (!p_Py_IsInitialized || !p_Py_GetVersion || !p_PyConfig_InitPythonConfig || !p_Py_InitializeFromConfig ||
        !p_Py_PreInitialize ||
        strncmp(p_Py_GetVersion(), compiled, strlen(compiled)))
        return -1; /* not the Python compiled against: pythonfmu starts it */
    pthread_mutex_lock(&lock);
    int first = phase == NOT_STARTED;
    if (first) phase = STARTING;
    pthread_mutex_unlock(&lock);
    if (first) {
        if (p_Py_IsInitialized()) {
            set_phase(RUNNING); /* the host started it: it finalizes it */
            return 1;
        }
        snprintf(home_given, sizeof home_given, "%s", home ? home : "");
        if (pthread_create(&thread, NULL, python_thread, NULL)) {
            append(&failure, "cannot start Python for this FMU: no thread for its interpreter");
            set_phase(FINISHED);
        } else {
            atexit(finish_python);
        }
    }
    pthread_mutex_lock(&lock);
    while (phase == STARTING) pthread_cond_wait(&changed, &lock);
    int ok = phase == RUNNING;
    pthread_mutex_unlock(&lock);
    if (!ok) append(message, "%s", failure.text);
    return ok;
}

#endif
