/*
 * fmi3_host_win.c -- a minimal win64 FMI 3.0 co-simulation host (interop fixture; see README.md),
 * the FMI 3.0 counterpart of fmi2_host_win.c.
 *
 *   fmi3_host_win.exe <binary.dll> <instantiation_token> <resource_path>
 *
 * First "fmi3_host_win started", flushed (a Wine that never ran the program prints nothing).
 * 1. LoadLibraryA(<binary.dll>) (exit 2 if it fails, with the Windows error);
 * 2. GetProcAddress of the 75 functions of FMI 3.0 (fmi3FunctionTypes.h) and
 *    finalizePythonInterpreter (exit 4 naming every one that is missing);
 * 3. fmi3GetVersion, printed;
 * 4. fmi3InstantiateCoSimulation(loggingOn) with a logger that prints "[status][category] message"
 *    (exit 5 if it returns NULL); then fmi3FreeInstance.
 * Exit 0 when an instance was made.  Compile (mingw-w64, on Linux):
 *   x86_64-w64-mingw32-gcc -O2 -std=c99 -Wall -o fmi3_host_win.exe fmi3_host_win.c
 * and run under Wine: `wine fmi3_host_win.exe Z:\\path\\to\\binaries\\x86_64-windows\\X.dll ...`.
 */
#define WIN32_LEAN_AND_MEAN
#include <windows.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

typedef void* fmi3Instance;
typedef void* fmi3InstanceEnvironment;
typedef bool fmi3Boolean;
typedef const char* fmi3String;
typedef uint32_t fmi3ValueReference;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);
typedef fmi3Instance (*fmi3InstantiateCoSimulation_t)(
    fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean, fmi3Boolean, fmi3Boolean,
    const fmi3ValueReference[], size_t, fmi3InstanceEnvironment, fmi3LogMessageCallback, void*);

static const char* const FUNCTIONS[] = {
    "fmi3ActivateModelPartition", "fmi3CompletedIntegratorStep", "fmi3DeserializeFMUState", "fmi3DoStep",
    "fmi3EnterConfigurationMode", "fmi3EnterContinuousTimeMode", "fmi3EnterEventMode",
    "fmi3EnterInitializationMode", "fmi3EnterStepMode", "fmi3EvaluateDiscreteStates",
    "fmi3ExitConfigurationMode", "fmi3ExitInitializationMode", "fmi3FreeFMUState", "fmi3FreeInstance",
    "fmi3GetAdjointDerivative", "fmi3GetBinary", "fmi3GetBoolean", "fmi3GetClock",
    "fmi3GetContinuousStateDerivatives", "fmi3GetContinuousStates", "fmi3GetDirectionalDerivative",
    "fmi3GetEventIndicators", "fmi3GetFMUState", "fmi3GetFloat32", "fmi3GetFloat64", "fmi3GetInt16",
    "fmi3GetInt32", "fmi3GetInt64", "fmi3GetInt8", "fmi3GetIntervalDecimal", "fmi3GetIntervalFraction",
    "fmi3GetNominalsOfContinuousStates", "fmi3GetNumberOfContinuousStates", "fmi3GetNumberOfEventIndicators",
    "fmi3GetNumberOfVariableDependencies", "fmi3GetOutputDerivatives", "fmi3GetShiftDecimal",
    "fmi3GetShiftFraction", "fmi3GetString", "fmi3GetUInt16", "fmi3GetUInt32", "fmi3GetUInt64",
    "fmi3GetUInt8", "fmi3GetVariableDependencies", "fmi3GetVersion", "fmi3InstantiateCoSimulation",
    "fmi3InstantiateModelExchange", "fmi3InstantiateScheduledExecution", "fmi3Reset",
    "fmi3SerializeFMUState", "fmi3SerializedFMUStateSize", "fmi3SetBinary", "fmi3SetBoolean", "fmi3SetClock",
    "fmi3SetContinuousStates", "fmi3SetDebugLogging", "fmi3SetFMUState", "fmi3SetFloat32", "fmi3SetFloat64",
    "fmi3SetInt16", "fmi3SetInt32", "fmi3SetInt64", "fmi3SetInt8", "fmi3SetIntervalDecimal",
    "fmi3SetIntervalFraction", "fmi3SetShiftDecimal", "fmi3SetShiftFraction", "fmi3SetString", "fmi3SetTime",
    "fmi3SetUInt16", "fmi3SetUInt32", "fmi3SetUInt64", "fmi3SetUInt8", "fmi3Terminate",
    "fmi3UpdateDiscreteStates", "finalizePythonInterpreter",
};
#define NFUNCTIONS (sizeof FUNCTIONS / sizeof FUNCTIONS[0])

static const char* status_name(fmi3Status s)
{
    static const char* names[] = {"fmi3OK", "fmi3Warning", "fmi3Discard", "fmi3Error", "fmi3Fatal"};
    return (unsigned)s < 5 ? names[s] : "fmi3(unknown)";
}

/* FMI 3.0's logger takes the message as text, not as a format. */
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env;
    printf("[%s][%s] %s\n", status_name(status), category ? category : "", message ? message : "");
    fflush(stdout);
}

static FARPROC find(FARPROC* f, const char* name)
{
    for (size_t i = 0; i < NFUNCTIONS; ++i)
        if (strcmp(FUNCTIONS[i], name) == 0) return f[i];
    return NULL;
}

int main(int argc, char** argv)
{
    SetErrorMode(SEM_FAILCRITICALERRORS | SEM_NOOPENFILEERRORBOX);
    /* first, before any DLL is loaded: an output without it means the program never ran */
    printf("fmi3_host_win started\n");
    fflush(stdout);
    if (argc != 4) {
        fprintf(stderr, "usage: %s <binary.dll> <instantiation_token> <resource_path>\n", argv[0]);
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
    printf("fmi3GetVersion: %s\n", ((const char* (*)(void))(void*)find(f, "fmi3GetVersion"))());
    fflush(stdout);

    fmi3Instance c = ((fmi3InstantiateCoSimulation_t)(void*)find(f, "fmi3InstantiateCoSimulation"))(
        "fmi3_host_win", argv[2], argv[3], false, true, false, false, NULL, 0, NULL, logger, NULL);
    if (!c) {
        printf("fmi3InstantiateCoSimulation returned NULL\n");
        return 5;
    }
    printf("fmi3InstantiateCoSimulation: an instance\n");
    ((void (*)(fmi3Instance))(void*)find(f, "fmi3FreeInstance"))(c);
    fflush(stdout);
    return 0;
}
