/*
 * cycle_host.c -- instantiate/free cycles of one FMU in a C host, and what they cost in memory
 * (benchmarks/bench_native_loader.py compiles and runs it).
 *
 * Usage: cycle_host 2|3 <dir> <model_identifier> <guid/token> <cycles>
 *
 * Each cycle: instantiate, (FMI 2.0: setup,) enter and exit initialization, one step of 1 ms,
 * terminate, free.  After 100 warm-up cycles the resident set size is read from
 * /proc/self/statm; halfway through <cycles> more, and after them, it is read again.  Prints
 * "first_ms <ms of the first instantiation>", "kb_per_cycle <growth / cycles, in kB>" and
 * "kb_per_cycle_late <the growth over the second half / its cycles>": memory kept by every
 * cycle shows in both, memory taken once after the warm-up (allocator arenas, caches filled)
 * in the first only.  Exit 3 when a call fails.
 *
 * Compile: cc -O2 -std=c99 -o cycle_host cycle_host.c -ldl
 */
#define _XOPEN_SOURCE 700
#include <dlfcn.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

static void logger2(void* e, const char* n, int s, const char* c, const char* m, ...) { (void)e; (void)n; (void)s; (void)c; (void)m; }
static void logger3(void* e, int s, const char* c, const char* m) { (void)e; (void)s; (void)c; (void)m; }

typedef struct {
    void* logger;
    void* (*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void*);
    void* stepFinished;
    void* componentEnvironment;
} callbacks2;

static long rss_pages(void)
{
    long size = 0, resident = 0;
    FILE* f = fopen("/proc/self/statm", "r");
    if (f && fscanf(f, "%ld %ld", &size, &resident) != 2) resident = 0;
    if (f) fclose(f);
    return resident;
}

static double now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

int main(int argc, char** argv)
{
    if (argc != 6) {
        fprintf(stderr, "usage: cycle_host 2|3 DIR ID GUID CYCLES\n");
        return 1;
    }
    int v3 = strcmp(argv[1], "3") == 0;
    const char *dir = argv[2], *id = argv[3], *guid = argv[4];
    int cycles = atoi(argv[5]);
    char path[4096], res[4200];
    snprintf(path, sizeof path, "%s/binaries/%s/%s.so", dir, v3 ? "x86_64-linux" : "linux64", id);
    if (v3) snprintf(res, sizeof res, "%s/resources/", dir);
    else snprintf(res, sizeof res, "file://%s/resources", dir);
    void* lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "%s\n", dlerror());
        return 2;
    }
    callbacks2 cb = {(void*)logger2, calloc, free, NULL, NULL};
    void* (*inst2)(const char*, int, const char*, const char*, const callbacks2*, int, int) =
        (void* (*)(const char*, int, const char*, const char*, const callbacks2*, int, int))dlsym(lib, "fmi2Instantiate");
    void* (*inst3)(const char*, const char*, const char*, bool, bool, bool, bool, const void*, size_t, void*, void*,
                   void*) = (void* (*)(const char*, const char*, const char*, bool, bool, bool, bool, const void*,
                                       size_t, void*, void*, void*))dlsym(lib, "fmi3InstantiateCoSimulation");
    int (*setup)(void*, int, double, double, int, double) =
        (int (*)(void*, int, double, double, int, double))dlsym(lib, "fmi2SetupExperiment");
    int (*enter2)(void*) = (int (*)(void*))dlsym(lib, "fmi2EnterInitializationMode");
    int (*enter3)(void*, bool, double, double, bool, double) =
        (int (*)(void*, bool, double, double, bool, double))dlsym(lib, "fmi3EnterInitializationMode");
    int (*exit_init)(void*) = (int (*)(void*))dlsym(lib, v3 ? "fmi3ExitInitializationMode" : "fmi2ExitInitializationMode");
    int (*step2)(void*, double, double, int) = (int (*)(void*, double, double, int))dlsym(lib, "fmi2DoStep");
    int (*step3)(void*, double, double, bool, bool*, bool*, bool*, double*) =
        (int (*)(void*, double, double, bool, bool*, bool*, bool*, double*))dlsym(lib, "fmi3DoStep");
    int (*terminate)(void*) = (int (*)(void*))dlsym(lib, v3 ? "fmi3Terminate" : "fmi2Terminate");
    void (*free_instance)(void*) = (void (*)(void*))dlsym(lib, v3 ? "fmi3FreeInstance" : "fmi2FreeInstance");
    long before = 0, middle = 0;
    double first = 0;
    for (int k = 0; k < 100 + cycles; ++k) {
        if (k == 100) before = rss_pages();
        if (k == 100 + cycles / 2) middle = rss_pages();
        double t0 = now_ms();
        void* c = v3 ? inst3("c", guid, res, false, false, false, false, NULL, 0, NULL, (void*)logger3, NULL)
                     : inst2("c", 1, guid, res, &cb, 0, 0);
        if (k == 0) first = now_ms() - t0;
        if (!c) return 3;
        bool a, b, e;
        double last;
        int r = v3 ? enter3(c, false, 0.0, 0.0, false, 0.0) : (setup(c, 0, 0.0, 0.0, 0, 0.0) || enter2(c));
        r = r || exit_init(c) || (v3 ? step3(c, 0.0, 1e-3, true, &a, &b, &e, &last) : step2(c, 0.0, 1e-3, 1)) ||
            terminate(c);
        free_instance(c);
        if (r) return 3;
    }
    long after = rss_pages();
    printf("first_ms %.1f\n", first);
    printf("kb_per_cycle %.3f\n", (double)(after - before) * sysconf(_SC_PAGESIZE) / 1024.0 / cycles);
    printf("kb_per_cycle_late %.3f\n",
           (double)(after - middle) * sysconf(_SC_PAGESIZE) / 1024.0 / (cycles - cycles / 2));
    return 0;
}
