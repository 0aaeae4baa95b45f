/*
 * A C host that calls an FMU's functions as a script says, one line per call,
 * and prints each returned status: the FMI contract tests
 * (tests/test_fmi_contract.py, tests/test_fmu_state.py) in a process without
 * Python, as a tool that does not run Python calls our FMUs.
 *
 *     script_host BINARY.so SCRIPT
 *
 * SCRIPT starts with "fmu RESOURCE_URI GUID", then one command per line (I:
 * an instance slot 0-7, S: an FMU state slot 0-7):
 *
 *   new I LOGGING                  fmi2Instantiate (prints "new I ok|null")
 *   free I                         fmi2FreeInstance
 *   call I FUNCTION [ARGS]         one FMI function, with the arguments
 *                                  below, printing "status NAME"
 *     fmi2SetupExperiment | fmi2EnterInitializationMode | fmi2ExitInitializationMode |
 *     fmi2Terminate | fmi2Reset | fmi2CancelStep
 *     fmi2SetDebugLogging ON
 *     fmi2DoStep T H
 *     fmi2GetReal N VR...  (prints the values as %a) | fmi2SetReal N VR... VALUE...
 *     fmi2GetInteger / fmi2GetBoolean N VR... | fmi2SetInteger / fmi2SetBoolean N VR... VALUE...
 *     fmi2GetString N VR... | fmi2SetString N VR... VALUE...
 *     fmi2GetFMUstate S | fmi2SetFMUstate S | fmi2FreeFMUstate S
 *     fmi2SerializedFMUstateSize S | fmi2SerializeFMUstate S (into the buffer)
 *     fmi2DeSerializeFMUstate S (from the buffer)
 *     fmi2GetDirectionalDerivative | fmi2SetRealInputDerivatives | fmi2GetRealOutputDerivatives
 *     fmi2GetStatus | fmi2GetRealStatus | fmi2GetIntegerStatus | fmi2GetBooleanStatus |
 *     fmi2GetStringStatus KIND
 *
 * Messages go to stderr; the host exits 0 at the end of the script.
 */
#include "fmi_host.h"

/* What fmi_host.h offers the plan-file hosts and this one does not use. */
static void (*const unused[])(void) __attribute__((unused)) = {
    (void (*)(void))load_fmu, (void (*)(void))check, (void (*)(void))read_vrs, (void (*)(void))read_reals,
    (void (*)(void))read_integers, (void (*)(void))preload_libpython};

typedef fmi2Component ScriptInstance;
typedef fmi2FMUstate ScriptState;
typedef fmi2Status ScriptStatus;
typedef fmi2ValueReference ScriptValueReference;
typedef fmi2Byte ScriptByte;
#define HOST_NAME "script_host"
#define SCRIPT_HEAD "fmu URI GUID"
#define RESOURCES_WHAT "resource URI"
#define ID_WHAT "GUID"
#include "script_common.h"

static fmi2InstantiateTYPE *instantiate;
static fmi2FreeInstanceTYPE *free_instance_function;

static void loaded(void) {
    instantiate = (fmi2InstantiateTYPE *)fn("fmi2Instantiate");
    free_instance_function = (fmi2FreeInstanceTYPE *)fn("fmi2FreeInstance");
}

static fmi2Component instantiate_instance(const char *resources, const char *id, long logging) {
    return instantiate("script", fmi2CoSimulation, id, resources, &CALLBACKS, fmi2False, (fmi2Boolean)logging);
}

static void free_instance(fmi2Component instance) { free_instance_function(instance); }

static fmi2Status call(FILE *in, long i, const char *name) {
    fmi2Component c = instances[i];
    if (!strcmp(name, "fmi2SetupExperiment"))
        return ((fmi2SetupExperimentTYPE *)fn(name))(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    if (!strcmp(name, "fmi2EnterInitializationMode") || !strcmp(name, "fmi2ExitInitializationMode") ||
        !strcmp(name, "fmi2Terminate") || !strcmp(name, "fmi2Reset") || !strcmp(name, "fmi2CancelStep"))
        return ((fmi2TerminateTYPE *)fn(name))(c);
    if (!strcmp(name, "fmi2SetDebugLogging"))
        return ((fmi2SetDebugLoggingTYPE *)fn(name))(c, (fmi2Boolean)int_token(in, "on"), 0, NULL);
    if (!strcmp(name, "fmi2DoStep")) {
        double t = real_token(in, "t"), h = real_token(in, "h");
        return ((fmi2DoStepTYPE *)fn(name))(c, t, h, fmi2True);
    }
    if (!strcmp(name, "fmi2GetReal")) SCRIPT_GET(fmi2Real, ((fmi2GetRealTYPE *)fn(name))(c, vr, n, v), "%a", );
    if (!strcmp(name, "fmi2SetReal"))
        SCRIPT_SET(fmi2Real, real_token(in, "value"), ((fmi2SetRealTYPE *)fn(name))(c, vr, n, v));
    if (!strcmp(name, "fmi2GetInteger") || !strcmp(name, "fmi2GetBoolean"))
        SCRIPT_GET(fmi2Integer, ((fmi2GetIntegerTYPE *)fn(name))(c, vr, n, v), "%d", );
    if (!strcmp(name, "fmi2SetInteger") || !strcmp(name, "fmi2SetBoolean"))
        SCRIPT_SET(fmi2Integer, (fmi2Integer)int_token(in, "value"), ((fmi2SetIntegerTYPE *)fn(name))(c, vr, n, v));
    if (!strcmp(name, "fmi2GetString")) {
        size_t n = count(in);
        fmi2ValueReference *vr = references(in, n);
        fmi2String *v = (fmi2String *)allocate(n, sizeof *v);
        fmi2Status s = ((fmi2GetStringTYPE *)fn(name))(c, vr, n, v);
        free(vr);
        free((void *)v);
        return s;
    }
    if (!strcmp(name, "fmi2SetString")) {
        size_t n = count(in);
        fmi2ValueReference *vr = references(in, n);
        fmi2String *v = (fmi2String *)allocate(n, sizeof *v);
        for (size_t k = 0; k < n; k++) v[k] = copy(token(in, "value"));
        fmi2Status s = ((fmi2SetStringTYPE *)fn(name))(c, vr, n, v);
        for (size_t k = 0; k < n; k++) free((void *)v[k]);
        free(vr);
        free((void *)v);
        return s;
    }
    if (!strcmp(name, "fmi2GetFMUstate") || !strcmp(name, "fmi2FreeFMUstate")) {
        long k = slot(in, "state");
        return ((fmi2GetFMUstateTYPE *)fn(name))(c, &states[i][k]);
    }
    if (!strcmp(name, "fmi2SetFMUstate")) {
        long k = slot(in, "state");
        return ((fmi2SetFMUstateTYPE *)fn(name))(c, states[i][k]);
    }
    if (!strcmp(name, "fmi2SerializedFMUstateSize")) {
        long k = slot(in, "state");
        size_t size = 0;
        fmi2Status s = ((fmi2SerializedFMUstateSizeTYPE *)fn(name))(c, states[i][k], &size);
        printf("size %zu\n", size);
        return s;
    }
    if (!strcmp(name, "fmi2SerializeFMUstate")) {
        long k = slot(in, "state");
        size_t size = 0;
        fmi2Status s = ((fmi2SerializedFMUstateSizeTYPE *)fn("fmi2SerializedFMUstateSize"))(c, states[i][k], &size);
        if (s > fmi2Warning) return s;
        return ((fmi2SerializeFMUstateTYPE *)fn(name))(c, states[i][k], fresh_buffer(size), size);
    }
    if (!strcmp(name, "fmi2DeSerializeFMUstate")) {
        long k = slot(in, "state");
        return ((fmi2DeSerializeFMUstateTYPE *)fn(name))(c, buffer, buffer_size, &states[i][k]);
    }
    if (!strcmp(name, "fmi2GetDirectionalDerivative"))
        return ((fmi2GetDirectionalDerivativeTYPE *)fn(name))(c, NULL, 0, NULL, 0, NULL, NULL);
    if (!strcmp(name, "fmi2SetRealInputDerivatives"))
        return ((fmi2SetRealInputDerivativesTYPE *)fn(name))(c, NULL, 0, NULL, NULL);
    if (!strcmp(name, "fmi2GetRealOutputDerivatives"))
        return ((fmi2GetRealOutputDerivativesTYPE *)fn(name))(c, NULL, 0, NULL, NULL);
    if (!strcmp(name, "fmi2GetStatus") || !strcmp(name, "fmi2GetIntegerStatus") ||
        !strcmp(name, "fmi2GetBooleanStatus")) {
        fmi2Integer value = 0;
        return ((fmi2GetIntegerStatusTYPE *)fn(name))(c, (fmi2StatusKind)int_token(in, "kind"), &value);
    }
    if (!strcmp(name, "fmi2GetRealStatus")) {
        fmi2Real value = 0;
        return ((fmi2GetRealStatusTYPE *)fn(name))(c, (fmi2StatusKind)int_token(in, "kind"), &value);
    }
    if (!strcmp(name, "fmi2GetStringStatus")) {
        fmi2String value = NULL;
        return ((fmi2GetStringStatusTYPE *)fn(name))(c, (fmi2StatusKind)int_token(in, "kind"), &value);
    }
    die("script: unknown function %s", name);
    return fmi2Fatal;
}

int main(int argc, char **argv) { return run_script(argc, argv); }
