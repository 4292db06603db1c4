/*
 * fmi2_host_win.c -- a minimal win64 FMI 2.0 co-simulation host (interop fixture; see README.md).
 *
 *   fmi2_host_win.exe [--preload <python.dll>] <binary.dll> <guid> <resource_uri> [<stop_time> <step>]
 *
 * First "fmi2_host_win started", flushed (a Wine that never ran the program prints nothing).
 * 0. with --preload: LoadLibraryA(<python.dll>) first, as a Python host has its Python loaded
 *    (exit 2 if that fails);
 * 1. LoadLibraryW(<binary.dll>) (exit 2 if it fails, with the Windows error);
 * 2. GetProcAddress of the 34 FMI 2.0 co-simulation functions and finalizePythonInterpreter
 *    (exit 4 naming every one that is missing);
 * 3. fmi2GetVersion / fmi2GetTypesPlatform, printed;
 * 4. fmi2Instantiate(loggingOn) with a logger that prints "[instance][status][category] message"
 *    (exit 5 if it returns NULL);
 * 5. with <stop_time> and <step>: fmi2SetupExperiment, fmi2Enter/ExitInitializationMode,
 *    fmi2DoStep to <stop_time>, fmi2Terminate; then fmi2FreeInstance (exit 3 on any status
 *    >= fmi2Error).
 * Exit 0 when everything asked for succeeded.  Compile (mingw-w64, on Linux):
 *   x86_64-w64-mingw32-gcc -O2 -std=c99 -Wall -o fmi2_host_win.exe fmi2_host_win.c
 * and run under Wine: `wine fmi2_host_win.exe Z:\\path\\to\\binaries\\win64\\X.dll ...`.
 */
#define WIN32_LEAN_AND_MEAN
#include <windows.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef int fmi2Boolean;
typedef double fmi2Real;
typedef const char* fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void* (*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void*);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

static const char* const FUNCTIONS[] = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate", "fmi2FreeInstance",
    "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
    "fmi2Reset", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal",
    "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
    "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
    "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus", "finalizePythonInterpreter",
};
#define NFUNCTIONS (sizeof FUNCTIONS / sizeof FUNCTIONS[0])

static const char* status_name(fmi2Status s)
{
    static const char* names[] = {"fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending"};
    return (unsigned)s < 6 ? names[s] : "fmi2(unknown)";
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    va_list ap;
    va_start(ap, message);
    printf("[%s][%s][%s] ", instance ? instance : "", status_name(status), category ? category : "");
    vprintf(message ? message : "", ap);
    printf("\n");
    fflush(stdout);
    va_end(ap);
}

static void step_finished(fmi2ComponentEnvironment env, fmi2Status s) { (void)env, (void)s; }

int main(int argc, char** argv)
{
    SetErrorMode(SEM_FAILCRITICALERRORS | SEM_NOOPENFILEERRORBOX);
    /* first, before any DLL is loaded: an output without it means the program never ran */
    printf("fmi2_host_win started\n");
    fflush(stdout);
    if (argc > 2 && strcmp(argv[1], "--preload") == 0) {
        if (!LoadLibraryA(argv[2])) {
            printf("LoadLibrary(%s) failed: Windows error %lu\n", argv[2], (unsigned long)GetLastError());
            return 2;
        }
        printf("preloaded %s\n", argv[2]);
        argv[2] = argv[0];
        argv += 2;
        argc -= 2;
    }
    if (argc != 4 && argc != 6) {
        fprintf(stderr, "usage: %s [--preload <python.dll>] <binary.dll> <guid> <resource_uri> [<stop_time> <step>]\n",
                argv[0]);
        return 1;
    }
    HMODULE h = LoadLibraryA(argv[1]);
    if (!h) {
        printf("LoadLibrary(%s) failed: Windows error %lu\n", argv[1], (unsigned long)GetLastError());
        return 2;
    }
    FARPROC f[NFUNCTIONS];
    int missing = 0;
    for (size_t i = 0; i < NFUNCTIONS; ++i)
        if (!(f[i] = GetProcAddress(h, FUNCTIONS[i]))) printf("missing export: %s\n", FUNCTIONS[i]), ++missing;
    if (missing) return 4;
    printf("exports: all %u present\n", (unsigned)NFUNCTIONS);
    printf("fmi2GetVersion: %s\n", ((const char* (*)(void))(void*)f[1])());
    printf("fmi2GetTypesPlatform: %s\n", ((const char* (*)(void))(void*)f[0])());
    fflush(stdout);

    fmi2CallbackFunctions cb = {logger, calloc, free, step_finished, NULL};
    typedef fmi2Component (*inst_t)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions*,
                                    fmi2Boolean, fmi2Boolean);
    fmi2Component c = ((inst_t)(void*)f[3])("fmi2_host_win", fmi2CoSimulation, argv[2], argv[3], &cb, 0, 1);
    if (!c) {
        printf("fmi2Instantiate returned NULL\n");
        return 5;
    }
    printf("fmi2Instantiate: an instance\n");
    int rc = 0;
    if (argc == 6) {
        double stop = atof(argv[4]), h_step = atof(argv[5]);
        fmi2Status s = ((fmi2Status(*)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real))(void*)f[5])(
            c, 0, 0.0, 0.0, 1, stop);
        if (s < fmi2Error) s = ((fmi2Status(*)(fmi2Component))(void*)f[6])(c);
        if (s < fmi2Error) s = ((fmi2Status(*)(fmi2Component))(void*)f[7])(c);
        long n = (long)(stop / h_step + 0.5), k = 0;
        for (; k < n && s < fmi2Error; ++k)
            s = ((fmi2Status(*)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean))(void*)f[27])(c, k * h_step, h_step, 1);
        if (s < fmi2Error) s = ((fmi2Status(*)(fmi2Component))(void*)f[8])(c);
        printf("ran %ld steps: %s\n", k, status_name(s));
        rc = s >= fmi2Error ? 3 : 0;
    }
    ((void (*)(fmi2Component))(void*)f[4])(c);
    fflush(stdout);
    return rc;
}
