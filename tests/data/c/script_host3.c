/*
 * The FMI 3.0 twin of script_host.c: a C host that calls an FMI 3.0 FMU's
 * functions as a script says, one line per call, and prints each returned
 * status (tests/test_fmi3_contract.py), in a process without Python.
 *
 *     script_host3 BINARY.so SCRIPT
 *
 * SCRIPT starts with "fmu RESOURCE_PATH TOKEN", then one command per line
 * (I: an instance slot 0-7, S: an FMU state slot 0-7):
 *
 *   new I LOGGING                  fmi3InstantiateCoSimulation (prints "new I ok|null")
 *   free I                         fmi3FreeInstance
 *   call I FUNCTION [ARGS]         one FMI function, printing "status NAME"
 *     fmi3EnterInitializationMode T0 | fmi3ExitInitializationMode | fmi3Terminate | fmi3Reset |
 *     fmi3EnterStepMode | fmi3EnterEventMode | fmi3EnterConfigurationMode | fmi3ExitConfigurationMode
 *     fmi3SetDebugLogging ON
 *     fmi3DoStep T H
 *     fmi3GetFloat64 N VR... (prints the values as %a) | fmi3SetFloat64 N VR... VALUE...
 *     fmi3GetInt32 / fmi3GetBoolean N VR... | fmi3SetInt32 / fmi3SetBoolean N VR... VALUE...
 *     fmi3GetFloat32 N VR... (a type these FMUs have no variable of)
 *     fmi3GetFMUState S | fmi3SetFMUState S | fmi3FreeFMUState S
 *     fmi3SerializedFMUStateSize S | fmi3SerializeFMUState S (into the buffer)
 *     fmi3DeserializeFMUState S (from the buffer)
 *     fmi3GetDirectionalDerivative | fmi3GetOutputDerivatives | fmi3UpdateDiscreteStates
 *
 * Messages go to stderr; the host exits 0 at the end of the script.
 * Compiled with pythonfmu3's FMI 3.0 headers (fmpy's are of an FMI 3.0 alpha).
 */
#include "fmi3FunctionTypes.h"

typedef fmi3Instance ScriptInstance;
typedef fmi3FMUState ScriptState;
typedef fmi3Status ScriptStatus;
typedef fmi3ValueReference ScriptValueReference;
typedef fmi3Byte ScriptByte;
#define HOST_INPUT "script"
#define HOST_NAME "script_host3"
#define SCRIPT_HEAD "fmu RESOURCE_PATH TOKEN"
#define RESOURCES_WHAT "resource path"
#define ID_WHAT "token"
#include "script_common.h"

static const char *status_name(fmi3Status s) {
    static const char *names[] = {"OK", "Warning", "Discard", "Error", "Fatal"};
    return (unsigned)s < 5 ? names[s] : "?";
}

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    fprintf(stderr, "log [%s] %s %s: %s\n", env ? (const char *)env : "?", status_name(status),
            category ? category : "", message ? message : "");
}

static fmi3InstantiateCoSimulationTYPE *instantiate;
static fmi3FreeInstanceTYPE *free_instance_function;

static void loaded(void) {
    instantiate = (fmi3InstantiateCoSimulationTYPE *)fn("fmi3InstantiateCoSimulation");
    free_instance_function = (fmi3FreeInstanceTYPE *)fn("fmi3FreeInstance");
}

static fmi3Instance instantiate_instance(const char *resources, const char *id, long logging) {
    return instantiate("script", id, resources, fmi3False, logging != 0, fmi3False, fmi3False, NULL, 0,
                       (fmi3InstanceEnvironment) "script", logger, NULL);
}

static void free_instance(fmi3Instance instance) { free_instance_function(instance); }

static fmi3Status call(FILE *in, long i, const char *name) {
    fmi3Instance c = instances[i];
    if (!strcmp(name, "fmi3EnterInitializationMode"))
        return ((fmi3EnterInitializationModeTYPE *)fn(name))(c, fmi3False, 0.0, real_token(in, "t0"), fmi3False, 0.0);
    if (!strcmp(name, "fmi3ExitInitializationMode") || !strcmp(name, "fmi3Terminate") || !strcmp(name, "fmi3Reset") ||
        !strcmp(name, "fmi3EnterStepMode") || !strcmp(name, "fmi3EnterEventMode") ||
        !strcmp(name, "fmi3EnterConfigurationMode") || !strcmp(name, "fmi3ExitConfigurationMode"))
        return ((fmi3TerminateTYPE *)fn(name))(c);
    if (!strcmp(name, "fmi3SetDebugLogging"))
        return ((fmi3SetDebugLoggingTYPE *)fn(name))(c, int_token(in, "on") != 0, 0, NULL);
    if (!strcmp(name, "fmi3DoStep")) {
        double t = real_token(in, "t"), h = real_token(in, "h"), last = 0.0;
        fmi3Boolean event, stop, early;
        return ((fmi3DoStepTYPE *)fn(name))(c, t, h, fmi3True, &event, &stop, &early, &last);
    }
    if (!strcmp(name, "fmi3GetFloat64") || !strcmp(name, "fmi3GetFloat32"))
        SCRIPT_GET(fmi3Float64, !strcmp(name, "fmi3GetFloat64")
                                    ? ((fmi3GetFloat64TYPE *)fn(name))(c, vr, n, v, n)
                                    : ((fmi3GetFloat32TYPE *)fn(name))(c, vr, n, (fmi3Float32 *)v, n),
                   "%a", );
    if (!strcmp(name, "fmi3SetFloat64"))
        SCRIPT_SET(fmi3Float64, real_token(in, "value"), ((fmi3SetFloat64TYPE *)fn(name))(c, vr, n, v, n));
    if (!strcmp(name, "fmi3GetInt32")) SCRIPT_GET(fmi3Int32, ((fmi3GetInt32TYPE *)fn(name))(c, vr, n, v, n), "%d", );
    if (!strcmp(name, "fmi3SetInt32"))
        SCRIPT_SET(fmi3Int32, (fmi3Int32)int_token(in, "value"), ((fmi3SetInt32TYPE *)fn(name))(c, vr, n, v, n));
    if (!strcmp(name, "fmi3GetBoolean"))
        SCRIPT_GET(fmi3Boolean, ((fmi3GetBooleanTYPE *)fn(name))(c, vr, n, v, n), "%d", !!);
    if (!strcmp(name, "fmi3SetBoolean"))
        SCRIPT_SET(fmi3Boolean, int_token(in, "value") != 0, ((fmi3SetBooleanTYPE *)fn(name))(c, vr, n, v, n));
    if (!strcmp(name, "fmi3GetFMUState") || !strcmp(name, "fmi3FreeFMUState")) {
        long k = slot(in, "state");
        return ((fmi3GetFMUStateTYPE *)fn(name))(c, &states[i][k]);
    }
    if (!strcmp(name, "fmi3SetFMUState")) {
        long k = slot(in, "state");
        return ((fmi3SetFMUStateTYPE *)fn(name))(c, states[i][k]);
    }
    if (!strcmp(name, "fmi3SerializedFMUStateSize")) {
        long k = slot(in, "state");
        size_t size = 0;
        fmi3Status s = ((fmi3SerializedFMUStateSizeTYPE *)fn(name))(c, states[i][k], &size);
        printf("size %zu\n", size);
        return s;
    }
    if (!strcmp(name, "fmi3SerializeFMUState")) {
        long k = slot(in, "state");
        size_t size = 0;
        fmi3Status s = ((fmi3SerializedFMUStateSizeTYPE *)fn("fmi3SerializedFMUStateSize"))(c, states[i][k], &size);
        if (s > fmi3Warning) return s;
        return ((fmi3SerializeFMUStateTYPE *)fn(name))(c, states[i][k], fresh_buffer(size), size);
    }
    if (!strcmp(name, "fmi3DeserializeFMUState")) {
        long k = slot(in, "state");
        return ((fmi3DeserializeFMUStateTYPE *)fn(name))(c, buffer, buffer_size, &states[i][k]);
    }
    if (!strcmp(name, "fmi3GetDirectionalDerivative"))
        return ((fmi3GetDirectionalDerivativeTYPE *)fn(name))(c, NULL, 0, NULL, 0, NULL, 0, NULL, 0);
    if (!strcmp(name, "fmi3GetOutputDerivatives"))
        return ((fmi3GetOutputDerivativesTYPE *)fn(name))(c, NULL, 0, NULL, NULL, 0);
    if (!strcmp(name, "fmi3UpdateDiscreteStates")) {
        fmi3Boolean a, b, d, e, f;
        fmi3Float64 t;
        return ((fmi3UpdateDiscreteStatesTYPE *)fn(name))(c, &a, &b, &d, &e, &f, &t);
    }
    die("script: unknown function %s", name);
    return fmi3Fatal;
}

int main(int argc, char **argv) { return run_script(argc, argv); }
