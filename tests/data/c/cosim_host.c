/*
 * The co-simulation master's Gauss-Seidel loop in C, over several FMUs in one
 * process (the test runs plant, estimator and controller for case 1):
 *
 *     cosim_host [--libpython /path/to/libpython3.X.so.1.0] PLAN
 *
 * PLAN (whitespace-separated, written by the test from the modelDescriptions
 * and cosim/system.py's connections):
 *
 *     runs 2   steps 1000   step_size 0.01   start_time 0   stop_time 10
 *     components <n>
 *     component <instance> binary <path> guid <guid> resources <uri>
 *         real <k> vr value ...   integer <k> vr value ...   outputs <m> vr ...
 *     ... (n times, in the order of the steps)
 *     connections <c> then c times: <source component> <source output index>
 *                                   <target component> <target input vr>
 *                 (components by their position in the list, the source's
 *                 output by its position in its "outputs")
 *
 * As cosim/master.py does: every FMU is instantiated, then each in turn is
 * initialized (fmi2SetupExperiment, fmi2EnterInitializationMode, its
 * parameters, the inputs whose sources are already initialized,
 * fmi2ExitInitializationMode, its outputs read); then in each step each FMU in
 * turn gets all its inputs from the latest values, steps and is read.  Prints
 * "run r k t <every output of every FMU, in order>" (%.17g) after
 * initialization and after each step; then fmi2Terminate and fmi2FreeInstance
 * for all, and the same again, runs times; exit 0.  Any status but fmi2OK
 * exits 4.
 */
#include "fmi_host.h"

typedef struct {
    char *instance, *binary, *guid, *resources;
    FmuLib lib;
    fmi2Component c;
    size_t n_real, n_int, n_out, first;  /* first: index of its outputs in the values */
    fmi2ValueReference *real_vr, *int_vr, *out_vr;
    fmi2Real *real_val;
    fmi2Integer *int_val;
} Component;

typedef struct {
    size_t source_component, source_output, target;
    fmi2ValueReference target_vr;
    size_t value;  /* the source output's position among all the values */
} Connection;

typedef struct {
    int runs, steps;
    double step_size, start_time, stop_time;
    size_t n_comp, n_conn, n_values;
    Component *comp;
    Connection *conn;
} Plan;

static void read_component(FILE *in, Component *c) {
    c->instance = copy(token(in, "component name"));
    char *key;
    for (;;) {
        long pos = ftell(in);
        key = next_token(in);
        if (!key || !strcmp(key, "component") || !strcmp(key, "connections")) {
            fseek(in, pos, SEEK_SET);
            return;
        }
        if (!strcmp(key, "binary")) c->binary = copy(token(in, key));
        else if (!strcmp(key, "guid")) c->guid = copy(token(in, key));
        else if (!strcmp(key, "resources")) c->resources = copy(token(in, key));
        else if (!strcmp(key, "real")) read_reals(in, &c->n_real, &c->real_vr, &c->real_val, key);
        else if (!strcmp(key, "integer")) read_integers(in, &c->n_int, &c->int_vr, &c->int_val, key);
        else if (!strcmp(key, "outputs")) read_vrs(in, &c->n_out, &c->out_vr, key);
        else die("plan: unknown keyword %s in component %s", key, c->instance);
    }
}

static void read_plan(const char *path, Plan *p) {
    FILE *in = fopen(path, "r");
    if (!in) die("cannot open the plan %s", path);
    memset(p, 0, sizeof *p);
    p->runs = 1;
    p->step_size = 0.01;
    size_t seen = 0;
    char *key;
    while ((key = next_token(in))) {
        if (!strcmp(key, "runs")) p->runs = (int)int_token(in, key);
        else if (!strcmp(key, "steps")) p->steps = (int)int_token(in, key);
        else if (!strcmp(key, "step_size")) p->step_size = real_token(in, key);
        else if (!strcmp(key, "start_time")) p->start_time = real_token(in, key);
        else if (!strcmp(key, "stop_time")) p->stop_time = real_token(in, key);
        else if (!strcmp(key, "components")) {
            p->n_comp = (size_t)int_token(in, key);
            p->comp = allocate(p->n_comp, sizeof *p->comp);
        } else if (!strcmp(key, "component")) {
            if (seen >= p->n_comp) die("plan: more components than announced");
            read_component(in, &p->comp[seen++]);
        } else if (!strcmp(key, "connections")) {
            p->n_conn = (size_t)int_token(in, key);
            p->conn = allocate(p->n_conn, sizeof *p->conn);
            for (size_t i = 0; i < p->n_conn; i++) {
                size_t source = (size_t)int_token(in, key), output = (size_t)int_token(in, key);
                size_t target = (size_t)int_token(in, key);
                fmi2ValueReference vr = (fmi2ValueReference)int_token(in, key);
                if (source >= p->n_comp || target >= p->n_comp) die("plan: connection %zu: no such component", i);
                p->conn[i] = (Connection){source, output, target, vr, 0};
            }
        } else die("plan: unknown keyword %s", key);
    }
    fclose(in);
    if (seen != p->n_comp) die("plan: %zu components announced, %zu given", p->n_comp, seen);
    for (size_t i = 0; i < p->n_comp; i++) {
        Component *c = &p->comp[i];
        if (!c->binary || !c->guid || !c->resources) die("plan: %s needs binary, guid and resources", c->instance);
        c->first = p->n_values;
        p->n_values += c->n_out;
    }
    for (size_t i = 0; i < p->n_conn; i++) {
        Connection *k = &p->conn[i];
        if (k->source_output >= p->comp[k->source_component].n_out)
            die("plan: connection %zu: %s has no output %zu", i, p->comp[k->source_component].instance, k->source_output);
        k->value = p->comp[k->source_component].first + k->source_output;
    }
}

static void read_outputs(Component *c, fmi2Real *values) {
    if (c->n_out) check(c->lib.GetReal(c->c, c->out_vr, c->n_out, values + c->first), c->instance, "fmi2GetReal");
}

/* Set the inputs of component `target` whose sources are in `ready` (NULL: all). */
static void write_inputs(const Plan *p, size_t target, const fmi2Real *values, const int *ready) {
    Component *c = &p->comp[target];
    for (size_t i = 0; i < p->n_conn; i++) {
        const Connection *k = &p->conn[i];
        if (k->target != target) continue;
        if (ready && !ready[k->source_component]) continue;
        check(c->lib.SetReal(c->c, &k->target_vr, 1, &values[k->value]), c->instance, "fmi2SetReal (inputs)");
    }
}

static void print_row(const Plan *p, int run, int k, double t, const fmi2Real *values) {
    printf("run %d %d %.17g", run, k, t);
    for (size_t i = 0; i < p->n_values; i++) printf(" %.17g", values[i]);
    printf("\n");
}

static void run_once(Plan *p, int run) {
    fmi2Real *values = allocate(p->n_values, sizeof *values);
    int *ready = allocate(p->n_comp, sizeof *ready);
    for (size_t i = 0; i < p->n_comp; i++) {
        Component *c = &p->comp[i];
        c->c = c->lib.Instantiate(c->instance, fmi2CoSimulation, c->guid, c->resources, &CALLBACKS, fmi2False, fmi2True);
        if (!c->c) {
            fprintf(stderr, "host: %s: fmi2Instantiate returned NULL\n", c->instance);
            exit(4);
        }
    }
    for (size_t i = 0; i < p->n_comp; i++) {
        Component *c = &p->comp[i];
        check(c->lib.SetupExperiment(c->c, fmi2False, 0.0, p->start_time, fmi2True, p->stop_time), c->instance, "fmi2SetupExperiment");
        check(c->lib.EnterInitializationMode(c->c), c->instance, "fmi2EnterInitializationMode");
        if (c->n_real) check(c->lib.SetReal(c->c, c->real_vr, c->n_real, c->real_val), c->instance, "fmi2SetReal (parameters)");
        if (c->n_int) check(c->lib.SetInteger(c->c, c->int_vr, c->n_int, c->int_val), c->instance, "fmi2SetInteger (parameters)");
        write_inputs(p, i, values, ready);
        check(c->lib.ExitInitializationMode(c->c), c->instance, "fmi2ExitInitializationMode");
        read_outputs(c, values);
        ready[i] = 1;
    }
    print_row(p, run, 0, p->start_time, values);
    for (int k = 0; k < p->steps; k++) {
        double t = p->start_time + k * p->step_size;
        for (size_t i = 0; i < p->n_comp; i++) {
            Component *c = &p->comp[i];
            write_inputs(p, i, values, NULL);
            check(c->lib.DoStep(c->c, t, p->step_size, fmi2True), c->instance, "fmi2DoStep");
            read_outputs(c, values);
        }
        print_row(p, run, k + 1, p->start_time + (k + 1) * p->step_size, values);
    }
    for (size_t i = 0; i < p->n_comp; i++) check(p->comp[i].lib.Terminate(p->comp[i].c), p->comp[i].instance, "fmi2Terminate");
    for (size_t i = 0; i < p->n_comp; i++) p->comp[i].lib.FreeInstance(p->comp[i].c);
    free(values);
    free(ready);
}

int main(int argc, char **argv) {
    const char *libpython = NULL, *plan_path = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--libpython") && i + 1 < argc) libpython = argv[++i];
        else plan_path = argv[i];
    }
    if (!plan_path) die("usage: cosim_host [--libpython PATH] PLAN");
    Plan plan;
    read_plan(plan_path, &plan);
    preload_libpython(libpython);
    for (size_t i = 0; i < plan.n_comp; i++) load_fmu(&plan.comp[i].lib, plan.comp[i].binary);
    for (int run = 1; run <= plan.runs; run++) run_once(&plan, run);
    fflush(stdout);
    exit(0);
}
