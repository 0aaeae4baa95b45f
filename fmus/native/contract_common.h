/*
 * What the FMI 2.0 and the FMI 3.0 contract layers (contract.c, contract3.c)
 * share: the instance's common part, logging through the host's filter, the
 * state machine's refusals, the checks of a set, of the experiment and of a
 * step, the list of the FMU states an instance handed out, and the framing of
 * serialized states (header with magic, GUID or instantiation token, finite
 * times, length, FNV-1a checksum: it detects corruption and is no signature;
 * the slave's parser is what refuses bytes from elsewhere).  Each layer includes it once, after its own types and
 * table, and provides first:
 *
 *   types    Status, InnerInstance, InnerState (the inner library's
 *            fmiXStatus, fmiXComponent/Instance, fmiXFMUstate);
 *   values   STATUS_OK, STATUS_WARNING, STATUS_ERROR, STATUS_FATAL; the
 *            State bits INSTANTIATED, INITIALIZATION_MODE, ERROR_STATE,
 *            FATAL_STATE and ANY_BUT_FATAL; state_name();
 *   strings  EXIT_INITIALIZATION ("fmi2ExitInitializationMode"), STATE_WORD
 *            ("FMUstate" or "FMUState", as the layer's function names spell
 *            it), CONTRACT_ID and CONTRACT_ID_WORD (the GUID or the token, and
 *            what it is called), STATE_MAGIC, SERIAL_MAGIC;
 *   members  INSTANCE_FIELDS: the layer's own members of Instance (the host's
 *            callbacks, the inner library's functions, ...);
 *   macros   INSTANCE_ARG: the name of the instance parameter of its FMI
 *            functions (BEGIN reads it); FREE_INNER_STATE(s, p): free the
 *            inner library's state *p;
 *
 * and defines after it the functions declared below under "the layer's".
 * Everything here is static: each layer's library has its own copy.
 */
#ifndef QUADPAYLOAD_CONTRACT_COMMON_H
#define QUADPAYLOAD_CONTRACT_COMMON_H

#define N_VARIABLES (sizeof CONTRACT_VARIABLES / sizeof CONTRACT_VARIABLES[0])
#define N_CATEGORIES (sizeof CONTRACT_CATEGORIES / sizeof CONTRACT_CATEGORIES[0])

/* A communication point is where the previous step ended if it is within
   this much (relative, with 1 s as the smallest scale) of it: hosts that
   count time as k h and hosts that add h up differ by rounding only. */
#define TIME_TOLERANCE 1e-9

#ifndef CONTRACT_STEP_QUANTUM
#define CONTRACT_STEP_QUANTUM 0.0 /* no quantum: any step up to CONTRACT_MAX_STEP */
#endif

/* An FMU state this layer handed out: the state machine's state and clock
   around the inner library's state. */
typedef struct Saved {
    unsigned magic;
    struct Saved *next;
    int state;
    double start_time, next_time;
    InnerState inner;
} Saved;

typedef struct Instance {
    void *lib;
    InnerInstance inner;
    int error_logged;             /* an error was logged during the current call */
    int state;
    int came_from;                /* the state the last error left */
    double start_time, next_time; /* the experiment's start; where the next step must begin */
    int logging_on, errors_on;    /* what reaches the host's logger */
    int filtered;                 /* categories chosen by fmiXSetDebugLogging */
    int category_on[N_CATEGORIES > 0 ? N_CATEGORIES : 1];
    Saved *saved;                 /* the FMU states this instance handed out */
    INSTANCE_FIELDS
} Instance;

/* -- the layer's ---------------------------------------------------------------------------- */

/* Pass finished text to the host's logger. */
static void host_log(Instance *s, Status status, const char *category, const char *text);
/* After each forwarded call, with its outcome (contract.c: the messages it held). */
static void pass_on_held(Instance *s, Status outcome);
/* The variable of `type` with value reference `vr` (the layer has checked that it exists). */
static const ContractVariable *variable_of(VariableType type, unsigned vr);

/* -- logging -------------------------------------------------------------------------------- */

static int category_index(const char *category) {
    for (size_t i = 0; category && i < N_CATEGORIES; i++)
        if (!strcmp(CONTRACT_CATEGORIES[i], category)) return (int)i;
    return -1;
}

static int reaches_host(const Instance *s, Status status, const char *category) {
    if (status >= STATUS_ERROR) return s->errors_on;
    if (!s->logging_on) return 0;
    if (!s->filtered) return 1;
    int i = category_index(category);
    return i >= 0 && s->category_on[i];
}

/* The layer's own error message, to the host if its logging lets errors through. */
static void vsay(Instance *s, const char *fmt, va_list ap) {
    char text[1024];
    vsnprintf(text, sizeof text, fmt, ap);
    if (reaches_host(s, STATUS_ERROR, "logStatusError")) host_log(s, STATUS_ERROR, "logStatusError", text);
}

/* -- the state machine ---------------------------------------------------------------------- */

static void enter_error(Instance *s) {
    if (s->state == FATAL_STATE || s->state == ERROR_STATE) return;
    s->came_from = s->state;
    s->state = ERROR_STATE;
}

static Status refuse(Instance *s, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static Status refuse(Instance *s, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsay(s, fmt, ap);
    va_end(ap);
    enter_error(s);
    return STATUS_ERROR;
}

static int allowed(Instance *s, int mask, const char *function) {
    if (s->state & mask) return 1;
    refuse(s, "%s: not allowed in state %s", function, state_name(s->state));
    return 0;
}

/* The status of a forwarded call: the error status if an error was logged
   during it (see the top of contract.c and contract3.c); the error and fatal
   states follow it. */
static Status judged(Instance *s, Status status) {
    if (s->error_logged && status < STATUS_ERROR) status = STATUS_ERROR;
    s->error_logged = 0;
    pass_on_held(s, status);
    if (status == STATUS_FATAL) s->state = FATAL_STATE;
    else if (status == STATUS_ERROR) enter_error(s);
    return status;
}

#define BEGIN(mask, function)                               \
    Instance *s = (Instance *)INSTANCE_ARG;                 \
    if (!s) return STATUS_ERROR;                            \
    if (!allowed(s, mask, function)) return STATUS_ERROR;   \
    s->error_logged = 0;

/* fmiXSetDebugLogging, once the state allows it. */
static Status set_debug_logging(Instance *s, const char *function, int loggingOn, size_t nCategories,
                                const char *const categories[]) {
    if (nCategories > 0 && !categories) return refuse(s, "%s: categories is NULL for %zu names", function, nCategories);
    for (size_t i = 0; i < nCategories; i++)
        if (category_index(categories[i]) < 0)
            return refuse(s, "%s: unknown log category '%s'", function, categories[i] ? categories[i] : "(NULL)");
    if (nCategories == 0) {
        s->logging_on = s->errors_on = loggingOn ? 1 : 0;
        s->filtered = 0;
        return STATUS_OK;
    }
    if (!s->filtered) memset(s->category_on, 0, sizeof s->category_on);
    s->filtered = 1;
    s->logging_on = 1;
    for (size_t i = 0; i < nCategories; i++) {
        s->category_on[category_index(categories[i])] = loggingOn ? 1 : 0;
        if (!strcmp(categories[i], "logStatusError") || !strcmp(categories[i], "logAll")) s->errors_on = loggingOn ? 1 : 0;
    }
    return STATUS_OK;
}

/* 1 if the experiment's start and stop are acceptable; else refuse. */
static int experiment_ok(Instance *s, const char *function, double startTime, int stopTimeDefined, double stopTime) {
    if (!isfinite(startTime)) return refuse(s, "%s: startTime must be finite, got %g", function, startTime), 0;
    if (stopTimeDefined && !(stopTime >= startTime))
        return refuse(s, "%s: stopTime %.17g is before startTime %.17g", function, stopTime, startTime), 0;
    return 1;
}

/* 1 if a step from t of h is acceptable: finite, > 0, at most the largest
   step, a whole multiple of the quantum if there is one, starting where the
   previous one ended; else refuse. */
static int step_ok(Instance *s, const char *function, double t, double h) {
    if (!isfinite(h) || !(h > 0.0))
        return refuse(s, "%s: communicationStepSize must be finite and > 0, got %g s", function, h), 0;
    if (h > CONTRACT_MAX_STEP * (1.0 + TIME_TOLERANCE))
        return refuse(s, "%s: communicationStepSize %g s is longer than the largest step this FMU takes, "
                      "%g s (the model is discretized for it: take several steps)", function, h,
                      (double)CONTRACT_MAX_STEP), 0;
    if (CONTRACT_STEP_QUANTUM > 0.0) {
        double k = h / CONTRACT_STEP_QUANTUM;
        if (fabs(k - nearbyint(k)) > TIME_TOLERANCE * fmax(1.0, k) || nearbyint(k) < 1.0)
            return refuse(s, "%s: communicationStepSize %g s is not a whole multiple of this FMU's step, %g s",
                          function, h, (double)CONTRACT_STEP_QUANTUM), 0;
    }
    if (!isfinite(t) || fabs(t - s->next_time) > TIME_TOLERANCE * fmax(1.0, fabs(s->next_time)))
        return refuse(s, "%s: currentCommunicationPoint %.17g s is not where the previous step ended, "
                      "%.17g s", function, t, s->next_time), 0;
    return 1;
}

/* The outcome of a forwarded call that, if it succeeds, moves the state machine to `to`. */
static Status moved(Instance *s, Status status, int to) {
    if (status <= STATUS_WARNING) s->state = to;
    return status;
}

/* fmiXExitInitializationMode's outcome: on success, stepping from the start time. */
static Status started(Instance *s, Status status, int stepping) {
    if (status <= STATUS_WARNING) {
        s->state = stepping;
        s->next_time = s->start_time;
    }
    return status;
}

/* fmiXReset's outcome: on success, instantiated again, the clock at 0. */
static Status was_reset(Instance *s, Status status) {
    if (status <= STATUS_WARNING) {
        s->state = INSTANTIATED;
        s->start_time = s->next_time = 0.0;
    }
    return status;
}

/* -- variables ------------------------------------------------------------------------------ */

/* In the error state values are for diagnosis; an instance that failed
   before its initialization has none (the standard does not allow getters
   in the instantiated state, where nothing has been computed). */
static int has_values(Instance *s, const char *function) {
    if (s->state != ERROR_STATE || s->came_from != INSTANTIATED) return 1;
    refuse(s, "%s: no values: the instance failed before its initialization", function);
    return 0;
}

/* 1 if the host may set every one of the (known) variables in the current
   state; else refuse, naming the first it may not.  FMI 2.0 (section 4.2.4,
   fmi2SetXXX, footnotes 1-3) and FMI 3.0 (section 2.4.7.4, and the state
   machine's table) say the same for these FMUs: in instantiated and
   initialization mode, parameters and inputs (ours have initial = exact, or
   a start value and are not constant); in step complete or step mode,
   inputs and tunable parameters only; never an output, a local, a
   calculated parameter or the independent variable. */
static int settable(Instance *s, const char *function, VariableType type, const unsigned vr[], size_t n) {
    for (size_t i = 0; i < n; i++) {
        const ContractVariable *v = variable_of(type, vr[i]);
        const char *why = NULL;
        if (v->causality == C_INPUT) continue;
        if (v->causality == C_PARAMETER && v->variability == V_TUNABLE) continue;
        if (v->causality == C_PARAMETER && v->variability == V_FIXED) {
            if (s->state & (INSTANTIATED | INITIALIZATION_MODE)) continue;
            why = "a fixed parameter can be set only before " EXIT_INITIALIZATION;
        } else {
            why = v->causality == C_OUTPUT ? "it is an output" :
                  v->causality == C_INDEPENDENT ? "it is the independent variable" :
                  v->causality == C_CALCULATED_PARAMETER ? "it is a calculated parameter" :
                  v->variability == V_CONSTANT ? "it is a constant" : "it is a local variable";
        }
        refuse(s, "%s: '%s' (value reference %u) cannot be set in state %s: %s", function, v->name, (unsigned)vr[i],
               state_name(s->state), why);
        return 0;
    }
    return 1;
}

/* -- FMU state ------------------------------------------------------------------------------ */

/* The state `state` points to if this instance handed it out, else NULL. */
static Saved *ours(Instance *s, const void *state) {
    for (Saved *p = s->saved; p; p = p->next)
        if ((const void *)p == state && p->magic == STATE_MAGIC) return p;
    return NULL;
}

static void free_saved(Instance *s, Saved *saved) {
    Saved **link = &s->saved;
    while (*link && *link != saved) link = &(*link)->next;
    if (*link) *link = saved->next;
    if (saved->inner) {
        FREE_INNER_STATE(s, &saved->inner);
        s->error_logged = 0;
    }
    saved->magic = 0;
    free(saved);
}

/* fmiXFreeInstance: every state the instance handed out, then the inner instance. */
static void free_inner(Instance *s) {
    while (s->saved) free_saved(s, s->saved);
    if (s->FreeInstance) s->FreeInstance(s->inner);
}

static Saved *new_saved(Instance *s) {
    Saved *saved = (Saved *)calloc(1, sizeof(Saved));
    if (!saved) return NULL;
    saved->magic = STATE_MAGIC;
    saved->next = s->saved;
    s->saved = saved;
    return saved;
}

/* Where a call that fills *FMUstate keeps what it makes: *FMUstate itself if
   it is not NULL (it must be ours), else a new state; NULL after refusing. */
static Saved *claim(Instance *s, const char *function, const void *current) {
    Saved *saved = NULL;
    if (current) {
        if (!(saved = ours(s, current)))
            refuse(s, "%s: *" STATE_WORD " is neither NULL nor a state of this instance", function);
    } else if (!(saved = new_saved(s))) {
        refuse(s, "%s: out of memory", function);
    }
    return saved;
}

/* Keep the inner library's new state `inner`, with the state machine's state
   and clock, in `saved` (freeing the inner state it held), and hand it out. */
static void keep(Instance *s, Saved *saved, InnerState inner, int state, double start, double next, void **out) {
    if (saved->inner) {
        FREE_INNER_STATE(s, &saved->inner);
        s->error_logged = 0;
    }
    saved->inner = inner;
    saved->state = state;
    saved->start_time = start;
    saved->next_time = next;
    *out = saved;
}

/* The state machine's state and clock as `saved` holds them (the inner library has restored its own). */
static void restore(Instance *s, const Saved *saved) {
    s->state = saved->state;
    s->start_time = saved->start_time;
    s->next_time = saved->next_time;
}

/* fmiXFreeFMUstate, once the state allows it. */
static Status free_state(Instance *s, const char *function, void **state) {
    if (!state || !*state) return STATUS_OK;
    Saved *saved = ours(s, *state);
    if (!saved) return refuse(s, "%s: not a state of this instance", function);
    free_saved(s, saved);
    *state = NULL;
    return STATUS_OK;
}

/* A serialized state: this header, then the inner library's bytes. */
typedef struct {
    char magic[8];
    char id[64]; /* CONTRACT_ID */
    int32_t state, reserved;
    double start_time, next_time;
    uint64_t length, checksum;
} Header;

static uint64_t fnv1a(const unsigned char *bytes, size_t n) {
    uint64_t h = 1469598103934665603ull;
    for (size_t i = 0; i < n; i++) h = (h ^ bytes[i]) * 1099511628211ull;
    return h;
}

/* Write the header of `saved`, whose inner bytes (n of them) follow it in `bytes`. */
static void write_header(void *bytes, const Saved *saved, size_t n) {
    Header header;
    memset(&header, 0, sizeof header);
    memcpy(header.magic, SERIAL_MAGIC, 8);
    strncpy(header.id, CONTRACT_ID, sizeof header.id - 1);
    header.state = saved->state;
    header.start_time = saved->start_time;
    header.next_time = saved->next_time;
    header.length = n;
    header.checksum = fnv1a((const unsigned char *)bytes + sizeof(Header), n);
    memcpy(bytes, &header, sizeof header);
}

/* 1 if `bytes` are a serialized state of this FMU, whole, with its header in
   *header; else refuse. */
static int read_header(Instance *s, const char *function, const void *bytes, size_t size, const void *state,
                       Header *header) {
    if (!bytes || !state || size < sizeof *header)
        return refuse(s, "%s: %zu bytes are not a serialized state of this FMU", function, size), 0;
    memcpy(header, bytes, sizeof *header);
    if (memcmp(header->magic, SERIAL_MAGIC, 8) || strncmp(header->id, CONTRACT_ID, sizeof header->id))
        return refuse(s, "%s: not a serialized state of this FMU (" CONTRACT_ID_WORD " %s)", function, CONTRACT_ID), 0;
    if (header->length != size - sizeof *header ||
        header->checksum != fnv1a((const unsigned char *)bytes + sizeof *header, size - sizeof *header) ||
        !(header->state & ANY_BUT_FATAL) || (header->state & (header->state - 1)))
        return refuse(s, "%s: the serialized state is truncated or corrupt", function), 0;
    if (!isfinite(header->start_time) || !isfinite(header->next_time))
        return refuse(s, "%s: the serialized state's times are not finite (start %g, next %g)", function,
                      header->start_time, header->next_time), 0;
    return 1;
}

#endif
