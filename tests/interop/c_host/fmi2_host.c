/*
 * fmi2_host.c -- minimal FMI 2.0 co-simulation host (interop test fixture).
 *
 * Usage:
 *   fmi2_host <unzipped_fmu_dir> <model_identifier> <guid> <stop_time> <step> <out.csv>
 *             [--outputs VR,VR,...] [--names NAME,NAME,...]
 *             [--set VR=VALUE]... [--input VR=VALUE]... [--set-bool VR=0|1]...
 *             [--logging] [--time] [--sum-time] [VR=VALUE ...]
 *
 *   --outputs    value references of Real variables to record (default: none, only time)
 *   --names      CSV column names for --outputs (default: vr<N>)
 *   --set        Real value set once after fmi2Instantiate (parameters, start values, inputs)
 *   --input      Real input set after fmi2Instantiate and re-applied before every fmi2DoStep
 *   --set-bool   Boolean value set once after fmi2Instantiate
 *   --logging    call fmi2Instantiate with loggingOn = fmi2True
 *   --time       print how long fmi2Instantiate took (wall clock) to stderr
 *   --sum-time   keep time as a running sum, t += h, and step by h (as Ecos does), not k*h
 *   VR=VALUE     shorthand for --set VR=VALUE
 *
 * The FMU binary is <dir>/binaries/linux64/<model_identifier>.so; the resource location
 * passed to fmi2Instantiate is file://<absolute dir>/resources. Communication points are
 * t_k = k*h from an integer counter, step size t_{k+1} - t_k; stop_time must be a multiple
 * of h. The CSV has a header "time,<names...>" and one row at t = 0 (after initialization)
 * plus one after every step, all values printed with %.17g. Exit status: 0 on success,
 * 1 on usage errors, 2 on load errors, 3 if any fmi2 call returns a status >= fmi2Error
 * (or fmi2DoStep returns fmi2Discard/fmi2Pending).
 *
 * Compile: gcc -O2 -std=c99 -Wall -o fmi2_host fmi2_host.c -ldl
 */
#define _XOPEN_SOURCE 700
#include <dlfcn.h>
#include <time.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- FMI 2.0 types (from the FMI 2.0 standard, written out here) ---------------------- */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char *fmi2String;
#define fmi2True 1
#define fmi2False 0

typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);

typedef struct {
    const fmi2CallbackLogger logger;
    const fmi2CallbackAllocateMemory allocateMemory;
    const fmi2CallbackFreeMemory freeMemory;
    const fmi2StepFinished stepFinished;
    const fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*fmi2InstantiateTYPE)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                             const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*fmi2SetupExperimentTYPE)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real,
                                              fmi2Boolean, fmi2Real);
typedef fmi2Status (*fmi2EnterInitializationModeTYPE)(fmi2Component);
typedef fmi2Status (*fmi2ExitInitializationModeTYPE)(fmi2Component);
typedef fmi2Status (*fmi2SetRealTYPE)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
typedef fmi2Status (*fmi2GetRealTYPE)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
typedef fmi2Status (*fmi2SetBooleanTYPE)(fmi2Component, const fmi2ValueReference[], size_t,
                                         const fmi2Boolean[]);
typedef fmi2Status (*fmi2DoStepTYPE)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*fmi2TerminateTYPE)(fmi2Component);
typedef void (*fmi2FreeInstanceTYPE)(fmi2Component);

/* ---- helpers ---------------------------------------------------------------------------- */
static const char *status_name(fmi2Status s) {
    switch (s) {
    case fmi2OK: return "fmi2OK";
    case fmi2Warning: return "fmi2Warning";
    case fmi2Discard: return "fmi2Discard";
    case fmi2Error: return "fmi2Error";
    case fmi2Fatal: return "fmi2Fatal";
    case fmi2Pending: return "fmi2Pending";
    default: return "unknown-status";
    }
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    fprintf(stderr, "[%s][%s][%s] ", instance ? instance : "(null)", status_name(status),
            category ? category : "(null)");
    if (message) {
        va_list ap;
        va_start(ap, message);
        vfprintf(stderr, message, ap);
        va_end(ap);
    }
    fputc('\n', stderr);
}

static void die(int code, const char *fmt, ...) {
    va_list ap;
    fprintf(stderr, "fmi2_host: ");
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
    exit(code);
}

static void *xrealloc(void *p, size_t n) {
    void *q = realloc(p, n ? n : 1);
    if (!q) die(2, "out of memory");
    return q;
}

static double parse_double(const char *s, const char *what) {
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (end == s || *end != '\0' || errno == ERANGE) die(1, "invalid number for %s: '%s'", what, s);
    return v;
}

static fmi2ValueReference parse_vr(const char *s, size_t len) {
    char buf[32];
    char *end;
    if (len == 0 || len >= sizeof buf) die(1, "invalid value reference '%.*s'", (int)len, s);
    memcpy(buf, s, len);
    buf[len] = '\0';
    errno = 0;
    unsigned long v = strtoul(buf, &end, 10);
    if (*end != '\0' || errno == ERANGE || v > UINT_MAX || buf[0] == '-')
        die(1, "invalid value reference '%s'", buf);
    return (fmi2ValueReference)v;
}

typedef struct {
    fmi2ValueReference *vr;
    double *val;
    size_t n;
} Assignments;

static void add_assignment(Assignments *a, const char *arg) {
    const char *eq = strchr(arg, '=');
    if (!eq) die(1, "expected VR=VALUE, got '%s'", arg);
    a->vr = xrealloc(a->vr, (a->n + 1) * sizeof *a->vr);
    a->val = xrealloc(a->val, (a->n + 1) * sizeof *a->val);
    a->vr[a->n] = parse_vr(arg, (size_t)(eq - arg));
    a->val[a->n] = parse_double(eq + 1, arg);
    a->n++;
}

/* split "a,b,c" into a freshly allocated array of strings */
static char **split_commas(const char *s, size_t *n_out) {
    char *copy = strdup(s);
    char **items = NULL;
    size_t n = 0;
    char *save = NULL;
    if (!copy) die(2, "out of memory");
    for (char *tok = strtok_r(copy, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
        items = xrealloc(items, (n + 1) * sizeof *items);
        items[n++] = tok;
    }
    *n_out = n;
    return items;
}

static void *sym(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) die(2, "cannot resolve %s: %s", name, dlerror());
    return f;
}

/* ---- globals used by check() ------------------------------------------------------------ */
static fmi2Component g_comp = NULL;
static fmi2FreeInstanceTYPE g_free = NULL;

static void check(fmi2Status s, const char *call) {
    if (s == fmi2Warning) fprintf(stderr, "fmi2_host: warning: %s returned fmi2Warning\n", call);
    if (s >= fmi2Error || s < fmi2OK) {
        fprintf(stderr, "fmi2_host: %s failed with status %s (%d)\n", call, status_name(s), (int)s);
        if (s == fmi2Error && g_comp && g_free) g_free(g_comp); /* not allowed after fmi2Fatal */
        exit(3);
    }
}

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr,
                "usage: %s <unzipped_fmu_dir> <model_identifier> <guid> <stop_time> <step> <out.csv>\n"
                "          [--outputs VR,...] [--names NAME,...] [--set VR=VALUE]... [--input VR=VALUE]...\n"
                "          [--set-bool VR=0|1]... [--logging] [VR=VALUE ...]\n",
                argv[0]);
        return 1;
    }
    const char *fmu_dir = argv[1], *model_id = argv[2], *guid = argv[3], *csv_path = argv[6];
    const double stop_time = parse_double(argv[4], "stop_time");
    const double h = parse_double(argv[5], "step");
    if (!(h > 0.0) || !isfinite(h)) die(1, "step must be a positive finite number");
    if (!(stop_time >= 0.0) || !isfinite(stop_time)) die(1, "stop_time must be >= 0");
    const long nsteps = (long)(stop_time / h + 0.5); /* no libm needed: both are >= 0 */
    const double tol = 1e-9 * (stop_time > 1.0 ? stop_time : 1.0);
    const double miss = (double)nsteps * h - stop_time;
    if (miss > tol || miss < -tol)
        die(1, "stop_time %.17g is not a multiple of step %.17g", stop_time, h);

    Assignments sets = {0}, inputs = {0}, bools = {0};
    fmi2ValueReference *out_vr = NULL;
    char **names = NULL, **out_items = NULL;
    size_t n_out = 0, n_names = 0;
    int logging = 0, timing = 0, sum_time = 0;
    for (int i = 7; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--outputs") || !strcmp(a, "--names") || !strcmp(a, "--set") ||
            !strcmp(a, "--input") || !strcmp(a, "--set-bool")) {
            if (i + 1 >= argc) die(1, "%s needs an argument", a);
            const char *v = argv[++i];
            if (!strcmp(a, "--outputs")) {
                out_items = split_commas(v, &n_out);
                out_vr = xrealloc(NULL, n_out * sizeof *out_vr);
                for (size_t j = 0; j < n_out; j++) out_vr[j] = parse_vr(out_items[j], strlen(out_items[j]));
            } else if (!strcmp(a, "--names")) {
                names = split_commas(v, &n_names);
            } else if (!strcmp(a, "--set")) {
                add_assignment(&sets, v);
            } else if (!strcmp(a, "--input")) {
                add_assignment(&inputs, v);
            } else {
                add_assignment(&bools, v);
            }
        } else if (!strcmp(a, "--logging")) {
            logging = 1;
        } else if (!strcmp(a, "--time")) {
            timing = 1;
        } else if (!strcmp(a, "--sum-time")) {
            sum_time = 1;
        } else if (a[0] != '-' && strchr(a, '=')) {
            add_assignment(&sets, a);
        } else {
            die(1, "unknown argument '%s'", a);
        }
    }
    if (names && n_names != n_out) die(1, "--names has %zu entries but --outputs has %zu", n_names, n_out);
    fmi2Boolean *bool_vals = xrealloc(NULL, bools.n * sizeof *bool_vals);
    for (size_t j = 0; j < bools.n; j++) {
        if (bools.val[j] != 0.0 && bools.val[j] != 1.0) die(1, "--set-bool value must be 0 or 1");
        bool_vals[j] = bools.val[j] != 0.0 ? fmi2True : fmi2False;
    }

    /* ---- load the binary -------------------------------------------------------------- */
    char abs_dir[PATH_MAX];
    if (!realpath(fmu_dir, abs_dir)) die(2, "cannot resolve FMU directory '%s': %s", fmu_dir, strerror(errno));
    size_t lib_len = strlen(abs_dir) + strlen(model_id) + 64;
    char *lib_path = xrealloc(NULL, lib_len);
    snprintf(lib_path, lib_len, "%s/binaries/linux64/%s.so", abs_dir, model_id);
    size_t res_len = strlen(abs_dir) + 32;
    char *resource_uri = xrealloc(NULL, res_len);
    snprintf(resource_uri, res_len, "file://%s/resources", abs_dir);

    void *lib = dlopen(lib_path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) die(2, "dlopen(%s) failed: %s", lib_path, dlerror());

    fmi2InstantiateTYPE fmi2Instantiate = (fmi2InstantiateTYPE)sym(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE fmi2SetupExperiment = (fmi2SetupExperimentTYPE)sym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE fmi2EnterInitializationMode =
        (fmi2EnterInitializationModeTYPE)sym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE fmi2ExitInitializationMode =
        (fmi2ExitInitializationModeTYPE)sym(lib, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE fmi2SetReal = (fmi2SetRealTYPE)sym(lib, "fmi2SetReal");
    fmi2GetRealTYPE fmi2GetReal = (fmi2GetRealTYPE)sym(lib, "fmi2GetReal");
    fmi2SetBooleanTYPE fmi2SetBoolean = (fmi2SetBooleanTYPE)sym(lib, "fmi2SetBoolean");
    fmi2DoStepTYPE fmi2DoStep = (fmi2DoStepTYPE)sym(lib, "fmi2DoStep");
    fmi2TerminateTYPE fmi2Terminate = (fmi2TerminateTYPE)sym(lib, "fmi2Terminate");
    g_free = (fmi2FreeInstanceTYPE)sym(lib, "fmi2FreeInstance");

    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

    /* ---- instantiate and initialize ----------------------------------------------------- */
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    g_comp = fmi2Instantiate("fmi2_host", fmi2CoSimulation, guid, resource_uri, &callbacks, fmi2False,
                             logging ? fmi2True : fmi2False);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    if (timing)
        fprintf(stderr, "fmi2_host: fmi2Instantiate took %.3f s\n",
                (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec));
    if (!g_comp) die(3, "fmi2Instantiate returned NULL (model '%s', guid '%s', resources '%s')", model_id,
                     guid, resource_uri);

    if (sets.n) check(fmi2SetReal(g_comp, sets.vr, sets.n, sets.val), "fmi2SetReal(--set)");
    if (bools.n) check(fmi2SetBoolean(g_comp, bools.vr, bools.n, bool_vals), "fmi2SetBoolean(--set-bool)");
    if (inputs.n) check(fmi2SetReal(g_comp, inputs.vr, inputs.n, inputs.val), "fmi2SetReal(--input)");
    check(fmi2SetupExperiment(g_comp, fmi2False, 0.0, 0.0, fmi2True, stop_time), "fmi2SetupExperiment");
    check(fmi2EnterInitializationMode(g_comp), "fmi2EnterInitializationMode");
    check(fmi2ExitInitializationMode(g_comp), "fmi2ExitInitializationMode");

    FILE *csv = fopen(csv_path, "w");
    if (!csv) die(2, "cannot open '%s' for writing: %s", csv_path, strerror(errno));
    fprintf(csv, "time");
    for (size_t j = 0; j < n_out; j++) {
        if (names) fprintf(csv, ",%s", names[j]);
        else fprintf(csv, ",vr%u", out_vr[j]);
    }
    fputc('\n', csv);

    double *values = xrealloc(NULL, n_out * sizeof *values);
    double t_sum = 0.0;
    for (long k = 0;; k++) {
        const double t = sum_time ? t_sum : (double)k * h;
        if (n_out) check(fmi2GetReal(g_comp, out_vr, n_out, values), "fmi2GetReal");
        fprintf(csv, "%.17g", t);
        for (size_t j = 0; j < n_out; j++) fprintf(csv, ",%.17g", values[j]);
        fputc('\n', csv);
        if (k >= nsteps) break;
        const double t_next = sum_time ? t_sum + h : (double)(k + 1) * h;
        t_sum += h;
        if (inputs.n) check(fmi2SetReal(g_comp, inputs.vr, inputs.n, inputs.val), "fmi2SetReal(--input)");
        fmi2Status s = fmi2DoStep(g_comp, t, sum_time ? h : t_next - t, fmi2True);
        if (s == fmi2Discard || s == fmi2Pending) {
            fprintf(stderr, "fmi2_host: fmi2DoStep at t=%.17g returned %s\n", t, status_name(s));
            fclose(csv);
            g_free(g_comp);
            return 3;
        }
        check(s, "fmi2DoStep");
    }
    if (fclose(csv) != 0) die(2, "error writing '%s'", csv_path);

    check(fmi2Terminate(g_comp), "fmi2Terminate");
    g_free(g_comp);
    g_comp = NULL;
    /* the library is intentionally not dlclose()d: embedded interpreters may not unload cleanly */
    free(values);
    free(resource_uri);
    free(lib_path);
    return 0;
}
