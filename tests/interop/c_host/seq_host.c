/*
 * seq_host.c -- runs several FMI 2.0 co-simulation FMUs one after another in one process, as
 * a tool does that opens, runs, frees and deletes one FMU, then opens the next (interop test
 * fixture for tests/interop/test_portable.py).
 *
 * Usage: seq_host [--delete] <fmu_dir> <model_identifier> <guid> [<fmu_dir> <model_identifier> <guid>]...
 * Each FMU: fmi2Instantiate, setup, initialization, 10 steps of 1 ms, terminate, free; with
 * --delete its folder is then removed (rm -rf) before the next is opened.  The libraries are
 * not dlclose()d.  Prints "ran <model_identifier>" per FMU; exit 3 on any status >= fmi2Error.
 *
 * Compile: gcc -O2 -std=c99 -Wall -o seq_host seq_host.c -ldl
 */
#define _XOPEN_SOURCE 700
#include <dlfcn.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define HOST_NAME "seq_host"
#include "fmi2_callbacks.h"

typedef void* fmi2Component;
typedef int fmi2Status;



#define CHECK(call)                                                     \
    do {                                                                \
        fmi2Status s_ = (call);                                         \
        if (s_ >= 3) {                                                  \
            fprintf(stderr, "seq_host: %s failed (%d)\n", #call, s_);   \
            return 3;                                                   \
        }                                                               \
    } while (0)

int main(int argc, char** argv)
{
    int first = 1, del = 0;
    if (argc > 1 && strcmp(argv[1], "--delete") == 0) del = 1, first = 2;
    if ((argc - first) % 3 != 0 || argc - first < 3) {
        fprintf(stderr, "usage: seq_host [--delete] <fmu_dir> <model_identifier> <guid>...\n");
        return 2;
    }
    static const fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    for (int i = first; i + 2 < argc; i += 3) {
        char dir[PATH_MAX], lib_path[PATH_MAX + 300], uri[PATH_MAX + 32], cmd[PATH_MAX + 32];
        if (!realpath(argv[i], dir)) {
            fprintf(stderr, "seq_host: no folder %s\n", argv[i]);
            return 2;
        }
        snprintf(lib_path, sizeof lib_path, "%s/binaries/linux64/%s.so", dir, argv[i + 1]);
        snprintf(uri, sizeof uri, "file://%s/resources", dir);
        void* lib = dlopen(lib_path, RTLD_NOW | RTLD_LOCAL);
        if (!lib) {
            fprintf(stderr, "seq_host: dlopen(%s): %s\n", lib_path, dlerror());
            return 2;
        }
        fmi2Component (*inst)(const char*, int, const char*, const char*, const fmi2CallbackFunctions*, int, int) =
            (fmi2Component(*)(const char*, int, const char*, const char*, const fmi2CallbackFunctions*, int, int))
                sym(lib, "fmi2Instantiate");
        fmi2Status (*setup)(fmi2Component, int, double, double, int, double) =
            (fmi2Status(*)(fmi2Component, int, double, double, int, double))sym(lib, "fmi2SetupExperiment");
        fmi2Status (*enter)(fmi2Component) = (fmi2Status(*)(fmi2Component))sym(lib, "fmi2EnterInitializationMode");
        fmi2Status (*exit_)(fmi2Component) = (fmi2Status(*)(fmi2Component))sym(lib, "fmi2ExitInitializationMode");
        fmi2Status (*step)(fmi2Component, double, double, int) =
            (fmi2Status(*)(fmi2Component, double, double, int))sym(lib, "fmi2DoStep");
        fmi2Status (*term)(fmi2Component) = (fmi2Status(*)(fmi2Component))sym(lib, "fmi2Terminate");
        void (*freei)(fmi2Component) = (void (*)(fmi2Component))sym(lib, "fmi2FreeInstance");
        fmi2Component c = inst(argv[i + 1], 1, argv[i + 2], uri, &cb, 0, 0);
        if (!c) {
            fprintf(stderr, "seq_host: fmi2Instantiate of %s returned NULL\n", argv[i + 1]);
            return 3;
        }
        CHECK(setup(c, 0, 0.0, 0.0, 0, 0.0));
        CHECK(enter(c));
        CHECK(exit_(c));
        for (int k = 0; k < 10; ++k) CHECK(step(c, k * 1e-3, 1e-3, 1));
        CHECK(term(c));
        freei(c);
        printf("ran %s\n", argv[i + 1]);
        fflush(stdout);
        if (del) {
            snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
            if (system(cmd) != 0) return 2;
        }
    }
    return 0;
}
