/*
 * A minimal FMI 2.0 co-simulation host in C, for one FMU, without Python in
 * the host itself: what a tool written in C does with our FMUs.
 *
 *     host [--libpython /path/to/libpython3.X.so.1.0] PLAN
 *
 * (or FMU_HOST_LIBPYTHON in the environment instead of --libpython).  The
 * PLAN file is whitespace-separated "keyword values" (the test writes it from
 * the FMU's modelDescription, so that this program needs no XML parser):
 *
 *     binary     /unzipped/binaries/linux64/<id>.so
 *     guid       <guid>
 *     resources  file:///unzipped/resources
 *     instance   <name>
 *     runs       2               instantiate .. free, this many times
 *     steps      1000
 *     step_size  0.01
 *     real       <n> vr value ...   Real parameters, set in initialization mode
 *     integer    <n> vr value ...   Integer parameters
 *     inputs     <n> vr ...         Real inputs
 *     outputs    <m> vr ...         Real outputs, printed
 *     sequence   <k> then k rows of n input values: row 0 is set before
 *                fmi2ExitInitializationMode, row j before the j-th
 *                fmi2DoStep; the last row holds for the steps after it
 *     probe      /path/file      after each run, the embedded interpreter
 *                appends one JSON line to the file: [sys.path, number of
 *                gc-tracked objects, bytes traced by tracemalloc]
 *
 * Each run: fmi2Instantiate, fmi2SetupExperiment, fmi2EnterInitializationMode,
 * fmi2SetReal/SetInteger of the parameters and first inputs,
 * fmi2ExitInitializationMode, then per step fmi2SetReal(inputs), fmi2DoStep,
 * fmi2GetReal(outputs); fmi2Terminate, fmi2FreeInstance.  Prints
 * "run r k t y1 ... ym" (%.17g) after initialization (k = 0) and after each
 * step, and exits 0 after the last run; any status but fmi2OK exits 4.
 */
#include "fmi_host.h"

typedef struct {
    char *binary, *guid, *resources, *instance, *probe;
    int runs, steps;
    double step_size, start_time;
    size_t n_real, n_int, n_in, n_out, n_rows;
    fmi2ValueReference *real_vr, *int_vr, *in_vr, *out_vr;
    fmi2Real *real_val, *rows;
    fmi2Integer *int_val;
} Plan;

static void read_plan(const char *path, Plan *p) {
    FILE *in = fopen(path, "r");
    if (!in) die("cannot open the plan %s", path);
    memset(p, 0, sizeof *p);
    p->runs = 1;
    p->step_size = 0.01;
    char *key;
    while ((key = next_token(in))) {
        if (!strcmp(key, "binary")) p->binary = copy(token(in, key));
        else if (!strcmp(key, "guid")) p->guid = copy(token(in, key));
        else if (!strcmp(key, "resources")) p->resources = copy(token(in, key));
        else if (!strcmp(key, "instance")) p->instance = copy(token(in, key));
        else if (!strcmp(key, "probe")) p->probe = copy(token(in, key));
        else if (!strcmp(key, "runs")) p->runs = (int)int_token(in, key);
        else if (!strcmp(key, "steps")) p->steps = (int)int_token(in, key);
        else if (!strcmp(key, "step_size")) p->step_size = real_token(in, key);
        else if (!strcmp(key, "start_time")) p->start_time = real_token(in, key);
        else if (!strcmp(key, "real")) read_reals(in, &p->n_real, &p->real_vr, &p->real_val, key);
        else if (!strcmp(key, "integer")) read_integers(in, &p->n_int, &p->int_vr, &p->int_val, key);
        else if (!strcmp(key, "inputs")) read_vrs(in, &p->n_in, &p->in_vr, key);
        else if (!strcmp(key, "outputs")) read_vrs(in, &p->n_out, &p->out_vr, key);
        else if (!strcmp(key, "sequence")) {
            p->n_rows = (size_t)int_token(in, key);
            p->rows = allocate(p->n_rows * p->n_in, sizeof *p->rows);
            for (size_t i = 0; i < p->n_rows * p->n_in; i++) p->rows[i] = real_token(in, key);
        } else die("plan: unknown keyword %s", key);
    }
    fclose(in);
    if (!p->binary || !p->guid || !p->resources || !p->instance) die("plan: binary, guid, resources and instance are required");
    if (p->n_in && !p->n_rows) die("plan: inputs without a sequence");
}

static const fmi2Real *row(const Plan *p, int j) {
    size_t r = (size_t)j < p->n_rows ? (size_t)j : p->n_rows - 1;
    return p->rows + r * p->n_in;
}

static void print_outputs(const FmuLib *f, fmi2Component c, const Plan *p, int run, int k, double t, fmi2Real *y) {
    if (p->n_out) check(f->GetReal(c, p->out_vr, p->n_out, y), p->instance, "fmi2GetReal");
    printf("run %d %d %.17g", run, k, t);
    for (size_t i = 0; i < p->n_out; i++) printf(" %.17g", y[i]);
    printf("\n");
}

static void run_once(const FmuLib *f, const Plan *p, int run) {
    const char *who = p->instance;
    fmi2Real *y = allocate(p->n_out, sizeof *y);
    fmi2Component c = f->Instantiate(p->instance, fmi2CoSimulation, p->guid, p->resources, &CALLBACKS, fmi2False, fmi2True);
    if (!c) {
        fprintf(stderr, "host: %s: fmi2Instantiate returned NULL\n", who);
        exit(4);
    }
    check(f->SetupExperiment(c, fmi2False, 0.0, p->start_time, fmi2False, 0.0), who, "fmi2SetupExperiment");
    check(f->EnterInitializationMode(c), who, "fmi2EnterInitializationMode");
    if (p->n_real) check(f->SetReal(c, p->real_vr, p->n_real, p->real_val), who, "fmi2SetReal (parameters)");
    if (p->n_int) check(f->SetInteger(c, p->int_vr, p->n_int, p->int_val), who, "fmi2SetInteger (parameters)");
    if (p->n_in) check(f->SetReal(c, p->in_vr, p->n_in, row(p, 0)), who, "fmi2SetReal (inputs)");
    check(f->ExitInitializationMode(c), who, "fmi2ExitInitializationMode");
    print_outputs(f, c, p, run, 0, p->start_time, y);
    for (int k = 0; k < p->steps; k++) {
        double t = p->start_time + k * p->step_size;
        if (p->n_in) check(f->SetReal(c, p->in_vr, p->n_in, row(p, k + 1)), who, "fmi2SetReal (inputs)");
        check(f->DoStep(c, t, p->step_size, fmi2True), who, "fmi2DoStep");
        print_outputs(f, c, p, run, k + 1, p->start_time + (k + 1) * p->step_size, y);
    }
    check(f->Terminate(c), who, "fmi2Terminate");
    f->FreeInstance(c);
    free(y);
}

/* What a run left behind in the interpreter the FMU started (or joined):
 * the host calls the Python C API itself, from libpython's global symbols. */
static void probe_python(const char *file) {
    typedef int ensure_fn(void);
    typedef void release_fn(int);
    typedef int run_fn(const char *);
    ensure_fn *ensure = (ensure_fn *)symbol(RTLD_DEFAULT, "PyGILState_Ensure");
    release_fn *release = (release_fn *)symbol(RTLD_DEFAULT, "PyGILState_Release");
    run_fn *run = (run_fn *)symbol(RTLD_DEFAULT, "PyRun_SimpleString");
    char code[8192];
    int n = snprintf(code, sizeof code,
                     "import gc, json, sys, tracemalloc\n"
                     "gc.collect()\n"
                     "if not tracemalloc.is_tracing(): tracemalloc.start()\n"
                     "with open(r'%s', 'a') as f: f.write(json.dumps([sys.path, len(gc.get_objects()), "
                     "tracemalloc.get_traced_memory()[0]]) + '\\n')\n",
                     file);
    if (n < 0 || (size_t)n >= sizeof code) die("probe: file name too long");
    int gil = ensure();
    int failed = run(code);
    release(gil);
    if (failed) die("probe: the Python code failed");
}

int main(int argc, char **argv) {
    const char *libpython = NULL, *plan_path = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--libpython") && i + 1 < argc) libpython = argv[++i];
        else plan_path = argv[i];
    }
    if (!plan_path) die("usage: host [--libpython PATH] PLAN");
    Plan plan;
    read_plan(plan_path, &plan);
    preload_libpython(libpython);
    FmuLib fmu;
    load_fmu(&fmu, plan.binary);
    for (int run = 1; run <= plan.runs; run++) {
        run_once(&fmu, &plan, run);
        if (plan.probe) probe_python(plan.probe);
    }
    fflush(stdout);
    exit(0);
}
