/*
 * pair_host.c -- several co-simulation FMUs alive at once in one process, FMI 2.0 or 3.0
 * (interop fixture for tests/fmu/test_builds_side_by_side.py: FMUs of two builds of the project
 * in one host).
 *
 *   pair_host <2|3> <steps> <fmu_dir> <model_identifier> <guid_or_token> <vr> [<fmu_dir> ...]...
 *
 * Each FMU's binary is dlopen()ed (RTLD_NOW | RTLD_LOCAL, as FMI Library does) and instantiated
 * in the order given, all of them before any is initialized; then each is initialized at t = 0,
 * and stepped <steps> times by 1 ms (t_k = k*h), the FMUs in turn at every step. The Real
 * (FMI 3.0: Float64) output <vr> of each FMU is printed after the last step, one line
 * "<index> <model_identifier> <value>" per FMU in the order given (%.17g). Exit 3 on a NULL
 * instance or any status >= Error, 2 on a missing binary or export.
 *
 * Compile: gcc -O2 -std=c99 -Wall -o pair_host pair_host.c -ldl
 */
#define _XOPEN_SOURCE 700
#include <dlfcn.h>
#include <limits.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define HOST_NAME "pair_host"
#include "fmi2_callbacks.h"

#define MAX_FMUS 16

typedef void* (*Inst2)(const char*, int, const char*, const char*, const fmi2CallbackFunctions*, int, int);
typedef int (*Setup2)(void*, int, double, double, int, double);
typedef int (*One)(void*);
typedef int (*Step2)(void*, double, double, int);
typedef int (*GetReal2)(void*, const unsigned int*, size_t, double*);

typedef void (*Log3)(void*, int, const char*, const char*);
typedef void* (*Inst3)(const char*, const char*, const char*, bool, bool, bool, bool, const uint32_t*, size_t,
                       void*, Log3, void*);
typedef int (*EnterInit3)(void*, bool, double, double, bool, double);
typedef int (*Step3)(void*, double, double, bool, bool*, bool*, bool*, double*);
typedef int (*GetFloat3)(void*, const uint32_t*, size_t, double*, size_t);


static void logger3(void* env, int status, const char* category, const char* message)
{
    (void)env;
    fprintf(stderr, "[%d][%s] %s\n", status, category ? category : "", message ? message : "");
}


static void check(int status, const char* call, const char* model)
{
    if (status >= 3) {
        fprintf(stderr, "pair_host: %s of %s returned %d\n", call, model, status);
        exit(3);
    }
}

int main(int argc, char** argv)
{
    if (argc < 7 || (argc - 3) % 4 != 0 || (argc - 3) / 4 > MAX_FMUS || (strcmp(argv[1], "2") && strcmp(argv[1], "3"))) {
        fprintf(stderr, "usage: pair_host <2|3> <steps> <fmu_dir> <model_identifier> <guid> <vr> ...\n");
        return 2;
    }
    const int fmi3 = argv[1][0] == '3';
    const long steps = strtol(argv[2], NULL, 10);
    const int n = (argc - 3) / 4;
    void* libs[MAX_FMUS];
    void* inst[MAX_FMUS];
    static const fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    for (int i = 0; i < n; ++i) {
        char** a = argv + 3 + 4 * i;
        char dir[PATH_MAX], lib_path[PATH_MAX + 300], res[PATH_MAX + 32];
        if (!realpath(a[0], dir)) {
            fprintf(stderr, "pair_host: no folder %s\n", a[0]);
            return 2;
        }
        snprintf(lib_path, sizeof lib_path, "%s/binaries/%s/%s.so", dir, fmi3 ? "x86_64-linux" : "linux64", a[1]);
        libs[i] = dlopen(lib_path, RTLD_NOW | RTLD_LOCAL);
        if (!libs[i]) {
            fprintf(stderr, "pair_host: dlopen(%s): %s\n", lib_path, dlerror());
            return 2;
        }
        if (fmi3) {
            snprintf(res, sizeof res, "%s/resources/", dir);
            inst[i] = ((Inst3)sym(libs[i], "fmi3InstantiateCoSimulation"))(a[1], a[2], res, false, false, false, false,
                                                                          NULL, 0, NULL, logger3, NULL);
        } else {
            snprintf(res, sizeof res, "file://%s/resources", dir);
            inst[i] = ((Inst2)sym(libs[i], "fmi2Instantiate"))(a[1], 1, a[2], res, &cb, 0, 0);
        }
        if (!inst[i]) {
            fprintf(stderr, "pair_host: instantiation of %s (FMU %d) returned NULL\n", a[1], i);
            return 3;
        }
    }
    for (int i = 0; i < n; ++i) {
        const char* model = argv[3 + 4 * i + 1];
        if (fmi3) {
            check(((EnterInit3)sym(libs[i], "fmi3EnterInitializationMode"))(inst[i], false, 0.0, 0.0, false, 0.0),
                  "fmi3EnterInitializationMode", model);
            check(((One)sym(libs[i], "fmi3ExitInitializationMode"))(inst[i]), "fmi3ExitInitializationMode", model);
        } else {
            check(((Setup2)sym(libs[i], "fmi2SetupExperiment"))(inst[i], 0, 0.0, 0.0, 0, 0.0), "fmi2SetupExperiment",
                  model);
            check(((One)sym(libs[i], "fmi2EnterInitializationMode"))(inst[i]), "fmi2EnterInitializationMode", model);
            check(((One)sym(libs[i], "fmi2ExitInitializationMode"))(inst[i]), "fmi2ExitInitializationMode", model);
        }
    }
    const double h = 1e-3;
    for (long k = 0; k < steps; ++k) {
        for (int i = 0; i < n; ++i) {
            const char* model = argv[3 + 4 * i + 1];
            if (fmi3) {
                bool event = false, stop = false, early = false;
                double last = 0.0;
                check(((Step3)sym(libs[i], "fmi3DoStep"))(inst[i], (double)k * h, h, true, &event, &stop, &early, &last),
                      "fmi3DoStep", model);
            } else {
                check(((Step2)sym(libs[i], "fmi2DoStep"))(inst[i], (double)k * h, h, 1), "fmi2DoStep", model);
            }
        }
    }
    for (int i = 0; i < n; ++i) {
        char** a = argv + 3 + 4 * i;
        const unsigned int vr = (unsigned int)strtoul(a[3], NULL, 10);
        double value = 0.0;
        if (fmi3) {
            const uint32_t vr3 = vr;
            check(((GetFloat3)sym(libs[i], "fmi3GetFloat64"))(inst[i], &vr3, 1, &value, 1), "fmi3GetFloat64", a[1]);
        } else {
            check(((GetReal2)sym(libs[i], "fmi2GetReal"))(inst[i], &vr, 1, &value), "fmi2GetReal", a[1]);
        }
        printf("%d %s %.17g\n", i, a[1], value);
    }
    for (int i = 0; i < n; ++i) {
        check(((One)sym(libs[i], fmi3 ? "fmi3Terminate" : "fmi2Terminate"))(inst[i]), "Terminate", argv[3 + 4 * i + 1]);
        ((void (*)(void*))sym(libs[i], fmi3 ? "fmi3FreeInstance" : "fmi2FreeInstance"))(inst[i]);
    }
    fflush(stdout);
    return 0;
}
