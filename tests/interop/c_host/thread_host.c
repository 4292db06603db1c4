/*
 * thread_host.c -- an FMI 2.0 C host that steps several FMUs from threads of its own (interop
 * test fixture and benchmark host, issue 27: foreign threads).
 *
 * Usage:
 *   thread_host <mode> <steps> <h> <dir>,<model_identifier>,<guid>,<vr>[:<vr>...] ...
 *
 *   mode single   every FMU instantiated and stepped on the main thread, one after the other
 *        threads  instantiated on the main thread, then each FMU stepped by a thread of its own,
 *                 all at once (pthreads: threads Python never saw)
 *        other    instantiated on the main thread, then all stepped by one other thread
 *
 * Each FMU: setup (start 0), initialization, <steps> steps of <h> from an integer counter, then
 * its listed Real values read.  Prints one line per FMU, "fmu <k>: <hex floats>", then
 * "step_ns <mean wall-clock ns per fmi2DoStep over all FMUs>" and, if the loader exports
 * qfmuThreadStates, "thread_states <how many Python thread states they made, summed over the FMUs' loaders>".  Exit 0 on success,
 * 2 on load errors, 3 when a call answers fmi2Error or worse.
 *
 * Compile: gcc -O2 -std=c99 -Wall -o thread_host thread_host.c -ldl -lpthread
 */
#define _XOPEN_SOURCE 700
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef void* fmi2Component;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef void (*fmi2CallbackLogger)(void*, const char*, fmi2Status, const char*, const char*, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void* (*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void*);
    void (*stepFinished)(void*, fmi2Status);
    void* componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*inst_t)(const char*, int, const char*, const char*, const fmi2CallbackFunctions*, int, int);
typedef fmi2Status (*setup_t)(fmi2Component, int, double, double, int, double);
typedef fmi2Status (*call_t)(fmi2Component);
typedef fmi2Status (*step_t)(fmi2Component, double, double, int);
typedef fmi2Status (*get_t)(fmi2Component, const unsigned*, size_t, double*);
typedef void (*free_t)(fmi2Component);

static void logger(void* env, const char* name, fmi2Status s, const char* cat, const char* msg, ...)
{
    (void)env;
    if (s >= fmi2Warning) fprintf(stderr, "[%s] %s: %s\n", name, cat ? cat : "", msg);
}

typedef struct {
    inst_t inst;
    setup_t setup;
    call_t enter, exit_init, terminate;
    step_t step;
    get_t get;
    free_t free_instance;
    fmi2Component c;
    unsigned vr[64];
    size_t nvr;
    double out[64];
    void* lib;
    int steps;
    double h;
    int failed;
    double ns;
} fmu;

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e9 + ts.tv_nsec;
}

static void* run(void* arg)
{
    fmu* f = (fmu*)arg;
    double t0 = now_ns();
    for (int k = 0; k < f->steps && !f->failed; ++k)
        if (f->step(f->c, k * f->h, f->h, 1) != fmi2OK) f->failed = 1;
    f->ns = now_ns() - t0;
    if (!f->failed && f->get(f->c, f->vr, f->nvr, f->out) != fmi2OK) f->failed = 1;
    return NULL;
}

static void* run_all(void* arg)
{
    fmu** all = (fmu**)arg;
    for (int i = 0; all[i]; ++i) run(all[i]);
    return NULL;
}

int main(int argc, char** argv)
{
    if (argc < 5) {
        fprintf(stderr, "usage: thread_host single|threads|other STEPS H DIR,ID,GUID,VR[:VR]...\n");
        return 1;
    }
    const char* mode = argv[1];
    int n = argc - 4, steps = atoi(argv[2]);
    double h = atof(argv[3]);
    fmu* fmus = (fmu*)calloc((size_t)n, sizeof *fmus);
    void* lib = NULL;
    for (int i = 0; i < n; ++i) {
        fmu* f = &fmus[i];
        char* spec = strdup(argv[4 + i]);
        char* dir = strtok(spec, ",");
        char* id = strtok(NULL, ",");
        char* guid = strtok(NULL, ",");
        char* vrs = strtok(NULL, ",");
        if (!dir || !id || !guid || !vrs) return 1;
        for (char* v = strtok(vrs, ":"); v && f->nvr < 64; v = strtok(NULL, ":")) f->vr[f->nvr++] = (unsigned)atoi(v);
        char path[4096], uri[4200];
        snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
        snprintf(uri, sizeof uri, "file://%s/resources", dir);
        lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        if (!lib) {
            fprintf(stderr, "cannot load %s: %s\n", path, dlerror());
            return 2;
        }
        f->lib = lib;
        f->inst = (inst_t)dlsym(lib, "fmi2Instantiate");
        f->setup = (setup_t)dlsym(lib, "fmi2SetupExperiment");
        f->enter = (call_t)dlsym(lib, "fmi2EnterInitializationMode");
        f->exit_init = (call_t)dlsym(lib, "fmi2ExitInitializationMode");
        f->terminate = (call_t)dlsym(lib, "fmi2Terminate");
        f->step = (step_t)dlsym(lib, "fmi2DoStep");
        f->get = (get_t)dlsym(lib, "fmi2GetReal");
        f->free_instance = (free_t)dlsym(lib, "fmi2FreeInstance");
        char name[32];
        snprintf(name, sizeof name, "fmu%d", i);
        f->c = f->inst(name, 1, guid, uri, &callbacks, 0, 0);
        if (!f->c || f->setup(f->c, 0, 0.0, 0.0, 0, 0.0) != fmi2OK || f->enter(f->c) != fmi2OK ||
            f->exit_init(f->c) != fmi2OK) {
            fprintf(stderr, "fmu %d: cannot start\n", i);
            return 3;
        }
        f->steps = steps;
        f->h = h;
    }
    pthread_t* threads = (pthread_t*)calloc((size_t)n, sizeof *threads);
    double t0 = now_ns();
    if (strcmp(mode, "single") == 0) {
        for (int i = 0; i < n; ++i) run(&fmus[i]);
    } else if (strcmp(mode, "threads") == 0) {
        for (int i = 0; i < n; ++i) pthread_create(&threads[i], NULL, run, &fmus[i]);
        for (int i = 0; i < n; ++i) pthread_join(threads[i], NULL);
    } else {
        fmu** all = (fmu**)calloc((size_t)n + 1, sizeof *all);
        for (int i = 0; i < n; ++i) all[i] = &fmus[i];
        pthread_create(&threads[0], NULL, run_all, all);
        pthread_join(threads[0], NULL);
    }
    double wall = now_ns() - t0;
    int bad = 0;
    for (int i = 0; i < n; ++i) {
        fmu* f = &fmus[i];
        bad |= f->failed;
        printf("fmu %d:", i);
        for (size_t j = 0; j < f->nvr; ++j) printf(" %a", f->out[j]);
        printf("\n");
        f->terminate(f->c);
        f->free_instance(f->c);
    }
    printf("step_ns %.1f\n", wall / ((double)steps * n));
    /* each FMU's loader counts the states it made: their sum (one loader per FMU here) */
    unsigned long made = 0;
    int counted = 0;
    for (int i = 0; i < n; ++i) {
        unsigned long (*states)(void) = (unsigned long (*)(void))dlsym(fmus[i].lib, "qfmuThreadStates");
        if (states) made += states(), counted = 1;
    }
    if (counted) printf("thread_states %lu\n", made);
    return bad ? 3 : 0;
}
