/*
 * pyfmu_loader3.c -- the FMI 3.0 front end of the native loader, for FMI 3.0 co-simulation FMUs
 * built with pythonfmu3 0.3.4 (Linux; win64 with mingw-w64).
 *
 * pythonfmu3's binary, like PythonFMU 0.7.0's, uses libpython's symbols without declaring
 * libpython, so it loads only into a process that already has Python.  This file is compiled,
 * together with the FMI-free pystart.c (finding and starting Python: the same search and the
 * same standalone support as the FMI 2.0 front end, pyfmu_loader.c) and qfmu_platform.c, into
 * binaries/x86_64-linux/<modelIdentifier>.so; pythonfmu3's binary is shipped unchanged beside it
 * as binaries/x86_64-linux/libpythonfmu3-export.so.  It exports every fmi3 function pythonfmu3's
 * binary exports (75) and its finalizePythonInterpreter, and links nothing but libc.
 * fmi3GetVersion answers by itself.  On the first fmi3InstantiateCoSimulation it has pystart.c find and start Python, opens
 * libpythonfmu3-export.so (RTLD_NOW|RTLD_LOCAL) from its own folder and forwards every call; the
 * instance pointer is pythonfmu3's own.  Whatever fails, the instantiation returns NULL after an
 * fmi3Error message to the host's logger that names what is missing; nothing aborts.
 *
 * Beyond forwarding, it mends three gaps of pythonfmu3 0.3.4's binary:
 *   - fmi3EnterInitializationMode drops startTime: the loader first hands it to the Python slave
 *     as fmi3SetFloat64 of the reserved value reference QFMU_START_TIME_VR, which quadfmu's
 *     adapter takes as the start time (quadfmu/models/adapter.py, START_TIME_VR: keep them equal);
 *   - fmi3DoStep never writes *eventHandlingNeeded, *earlyReturn (and *terminateSimulation only
 *     when Python says so): they are set to false before the call;
 *   - with QFMU_ERROR_STATUSES (quadfmu's build sets it), fmi3Fatal and fmi3Discard become
 *     fmi3Error, as in the FMI 2.0 front end: pythonfmu3 answers fmi3Fatal for any Python
 *     exception, and quadfmu's slaves raise only for errors the instance recovers from.
 * Model exchange and scheduled execution are not offered (the model descriptions declare
 * co-simulation only): their instantiation returns NULL with a message.  qfmuProbe (not FMI)
 * answers whether the FMU can start, with the message its instantiation would log, for a
 * container in front of it (as the FMI 2.0 front end's does).
 *
 * With -DQFMU_CONTAINER the same file is the FMI 3.0 container's front end, in front of FMPy's
 * container runtime (shipped beside it as libfmpy-container.so): before the runtime is opened,
 * it checks every inner FMU (qfmu_probe_inner in pystart.c: its binaries/x86_64-linux/<model>.so
 * is there, loads, and its qfmuProbe says it can start); when one cannot,
 * fmi3InstantiateCoSimulation returns NULL after an fmi3Error carrying the inner FMU's message,
 * where the runtime would abort the host process.  Otherwise every call is forwarded unchanged.
 *
 * The FMI 3.0 types come from the standard's headers fmi3PlatformTypes.h and fmi3FunctionTypes.h
 * (BSD-2-Clause, Modelica Association), which pythonfmu3 ships: quadfmu/fmi/loader.py compiles
 * with -I<pythonfmu3>/pythonfmu-export/src/fmi.
 *
 * Windows (compile_loader3_win64 in quadfmu/fmi/loader.py): the same file, compiled with
 * mingw-w64 and qfmu_platform_win32.c into binaries/x86_64-windows/<modelIdentifier>.dll in
 * front of pythonfmu3's win64 DLL, shipped beside it as pythonfmu3-export.dll.  That DLL imports
 * python3.dll by name; qfmu_platform_win32.c loads the python3.dll of the Python it started
 * first, so the import binds to it (the same search as the FMI 2.0 win64 loader).
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3PlatformTypes.h"
#include "fmi3FunctionTypes.h"
#include "pyslave.h"
#include "pystart.h"
#include "qfmu_platform.h"
#include "registry.h" /* the live instances and their states: every call is checked first */

#ifdef QFMU_CONTAINER
/* The container variant: in front of FMPy's container runtime (its FMI 3.0 functions), which
 * aborts the host process when an inner FMU cannot start.  It checks every inner FMU first
 * (qfmu_probe_inner, FMI 3.0's platform folder) and needs no Python of its own; every call and
 * status passes unchanged (none of the mending below: the inner FMUs' loaders do that). */
#ifdef _WIN32
#define QFMU_REAL_BINARY3 "fmpy-container.dll"
#define QFMU_PLATFORM3 "x86_64-windows", ".dll"
#else
#define QFMU_REAL_BINARY3 "libfmpy-container.so"
#define QFMU_PLATFORM3 "x86_64-linux", ".so"
#endif
#define QFMU_REAL_WHAT3 "FMPy's container runtime"
#else
#ifdef _WIN32
/* pythonfmu3's win64 DLL calls itself pythonfmu-export.dll, as PythonFMU's does: the FMU ships
 * it under this name so that the two are told apart in a process that runs FMUs of both */
#define QFMU_REAL_BINARY3 "pythonfmu3-export.dll"
#else
#define QFMU_REAL_BINARY3 "libpythonfmu3-export.so"
#endif
#define QFMU_REAL_WHAT3 "pythonfmu3's binary"
#endif
#define QFMU_START_TIME_VR 0x7FFFFFF0u /* below 2^31: pythonfmu3 passes value references to Python as C ints */

#define EXPORT QFMU_EXPORT

/* ---- the forwarded functions: X(return type, name, parameters, arguments, value if not loaded) */
#define QFMU_PLAIN3(X) \
    X(fmi3Status, fmi3ExitInitializationMode, (fmi3Instance instance), (instance), fmi3Error) \
    X(fmi3Status, fmi3EnterEventMode, (fmi3Instance instance), (instance), fmi3Error) \
    X(fmi3Status, fmi3Terminate, (fmi3Instance instance), (instance), fmi3Error) \
    X(fmi3Status, fmi3GetFloat32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3GetInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int8 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3GetUInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt8 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3GetInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int16 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3GetUInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt16 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3GetInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3GetUInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3GetInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3GetUInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3GetBoolean, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Boolean values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3GetString, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3String values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3GetBinary, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues), (instance, valueReferences, nValueReferences, valueSizes, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3GetClock, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Clock values[]), (instance, valueReferences, nValueReferences, values), fmi3Error) \
    X(fmi3Status, fmi3SetFloat32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3SetInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int8 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3SetUInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt8 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3SetInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int16 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3SetUInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt16 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3SetInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3SetUInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3SetInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3SetUInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3SetBoolean, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Boolean values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3SetString, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3String values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3SetBinary, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[], size_t nValues), (instance, valueReferences, nValueReferences, valueSizes, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3SetClock, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Clock values[]), (instance, valueReferences, nValueReferences, values), fmi3Error) \
    X(fmi3Status, fmi3GetNumberOfVariableDependencies, (fmi3Instance instance, fmi3ValueReference valueReference, size_t* nDependencies), (instance, valueReference, nDependencies), fmi3Error) \
    X(fmi3Status, fmi3GetVariableDependencies, (fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[], fmi3ValueReference independents[], size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[], size_t nDependencies), (instance, dependent, elementIndicesOfDependent, independents, elementIndicesOfIndependents, dependencyKinds, nDependencies), fmi3Error) \
    X(fmi3Status, fmi3GetDirectionalDerivative, (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity), (instance, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity, nSensitivity), fmi3Error) \
    X(fmi3Status, fmi3GetAdjointDerivative, (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity), (instance, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity, nSensitivity), fmi3Error) \
    X(fmi3Status, fmi3EnterConfigurationMode, (fmi3Instance instance), (instance), fmi3Error) \
    X(fmi3Status, fmi3ExitConfigurationMode, (fmi3Instance instance), (instance), fmi3Error) \
    X(fmi3Status, fmi3GetIntervalDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]), (instance, valueReferences, nValueReferences, intervals, qualifiers), fmi3Error) \
    X(fmi3Status, fmi3GetIntervalFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]), (instance, valueReferences, nValueReferences, counters, resolutions, qualifiers), fmi3Error) \
    X(fmi3Status, fmi3GetShiftDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 shifts[]), (instance, valueReferences, nValueReferences, shifts), fmi3Error) \
    X(fmi3Status, fmi3GetShiftFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]), (instance, valueReferences, nValueReferences, counters, resolutions), fmi3Error) \
    X(fmi3Status, fmi3SetIntervalDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 intervals[]), (instance, valueReferences, nValueReferences, intervals), fmi3Error) \
    X(fmi3Status, fmi3SetIntervalFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]), (instance, valueReferences, nValueReferences, counters, resolutions), fmi3Error) \
    X(fmi3Status, fmi3SetShiftDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 shifts[]), (instance, valueReferences, nValueReferences, shifts), fmi3Error) \
    X(fmi3Status, fmi3SetShiftFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]), (instance, valueReferences, nValueReferences, counters, resolutions), fmi3Error) \
    X(fmi3Status, fmi3EvaluateDiscreteStates, (fmi3Instance instance), (instance), fmi3Error) \
    X(fmi3Status, fmi3UpdateDiscreteStates, (fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate, fmi3Boolean* terminateSimulation, fmi3Boolean* nominalsOfContinuousStatesChanged, fmi3Boolean* valuesOfContinuousStatesChanged, fmi3Boolean* nextEventTimeDefined, fmi3Float64* nextEventTime), (instance, discreteStatesNeedUpdate, terminateSimulation, nominalsOfContinuousStatesChanged, valuesOfContinuousStatesChanged, nextEventTimeDefined, nextEventTime), fmi3Error) \
    X(fmi3Status, fmi3EnterContinuousTimeMode, (fmi3Instance instance), (instance), fmi3Error) \
    X(fmi3Status, fmi3CompletedIntegratorStep, (fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation), (instance, noSetFMUStatePriorToCurrentPoint, enterEventMode, terminateSimulation), fmi3Error) \
    X(fmi3Status, fmi3SetTime, (fmi3Instance instance, fmi3Float64 time), (instance, time), fmi3Error) \
    X(fmi3Status, fmi3SetContinuousStates, (fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates), (instance, continuousStates, nContinuousStates), fmi3Error) \
    X(fmi3Status, fmi3GetContinuousStateDerivatives, (fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates), (instance, derivatives, nContinuousStates), fmi3Error) \
    X(fmi3Status, fmi3GetEventIndicators, (fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators), (instance, eventIndicators, nEventIndicators), fmi3Error) \
    X(fmi3Status, fmi3GetContinuousStates, (fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates), (instance, continuousStates, nContinuousStates), fmi3Error) \
    X(fmi3Status, fmi3GetNominalsOfContinuousStates, (fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates), (instance, nominals, nContinuousStates), fmi3Error) \
    X(fmi3Status, fmi3GetNumberOfEventIndicators, (fmi3Instance instance, size_t* nEventIndicators), (instance, nEventIndicators), fmi3Error) \
    X(fmi3Status, fmi3GetNumberOfContinuousStates, (fmi3Instance instance, size_t* nContinuousStates), (instance, nContinuousStates), fmi3Error) \
    X(fmi3Status, fmi3EnterStepMode, (fmi3Instance instance), (instance), fmi3Error) \
    X(fmi3Status, fmi3GetOutputDerivatives, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues), (instance, valueReferences, nValueReferences, orders, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3ActivateModelPartition, (fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime), (instance, clockReference, activationTime), fmi3Error)
/* written out below: served directly (pyslave.h) when the slave is ours, or followed; the FMU
 * states, checked against the registry */
#define QFMU_SERVED3(X) \
    X(fmi3Status, fmi3GetFMUState, (fmi3Instance instance, fmi3FMUState* FMUState), (instance, FMUState), fmi3Error) \
    X(fmi3Status, fmi3SetFMUState, (fmi3Instance instance, fmi3FMUState FMUState), (instance, FMUState), fmi3Error) \
    X(fmi3Status, fmi3FreeFMUState, (fmi3Instance instance, fmi3FMUState* FMUState), (instance, FMUState), fmi3Error) \
    X(fmi3Status, fmi3SerializedFMUStateSize, (fmi3Instance instance, fmi3FMUState FMUState, size_t* size), (instance, FMUState, size), fmi3Error) \
    X(fmi3Status, fmi3SerializeFMUState, (fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size), (instance, FMUState, serializedState, size), fmi3Error) \
    X(fmi3Status, fmi3DeserializeFMUState, (fmi3Instance instance, const fmi3Byte serializedState[], size_t size, fmi3FMUState* FMUState), (instance, serializedState, size, FMUState), fmi3Error) \
    X(fmi3Status, fmi3SetDebugLogging, (fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[]), (instance, loggingOn, nCategories, categories), fmi3Error) \
    X(fmi3Status, fmi3Reset, (fmi3Instance instance), (instance), fmi3Error) \
    X(fmi3Status, fmi3GetFloat64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error) \
    X(fmi3Status, fmi3SetFloat64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues), fmi3Error)
#define QFMU_FUNCTIONS3(X) QFMU_PLAIN3(X) QFMU_SERVED3(X)

static struct {
#define QFMU_FIELD(ret, name, params, args, err) ret(*name) params;
    QFMU_FUNCTIONS3(QFMU_FIELD)
#undef QFMU_FIELD
    fmi3InstantiateCoSimulationTYPE* fmi3InstantiateCoSimulation;
    fmi3FreeInstanceTYPE* fmi3FreeInstance;
    fmi3EnterInitializationModeTYPE* fmi3EnterInitializationMode;
    fmi3DoStepTYPE* fmi3DoStep;
    void (*finalizePythonInterpreter)(void);
} R; /* pythonfmu3's functions, set once its binary is loaded */

static int state = 0;          /* 0: not tried, 1: ready, -1: failed (message in failure) */
static char failure[4096];

static void fail(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
static void fail(const char* fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(failure, sizeof failure, fmt, ap);
    va_end(ap);
    state = -1;
}

/* FMI 3.0's logger takes the message as text, not as a format. */
static void log_to_host(fmi3LogMessageCallback logger, fmi3InstanceEnvironment env, fmi3String instance,
                        fmi3Status s, const char* category, const char* msg)
{
    if (logger != NULL)
        logger(env, s, category, msg);
    else
        fprintf(stderr, "[%s] %s\n", instance ? instance : "", msg);
}

/* ---- loading pythonfmu3's binary (Python started first, by pystart.c), once --------------- */
static void load(void)
{
#ifdef QFMU_CONTAINER
    if (!qfmu_probe_inner(QFMU_PLATFORM3, failure, sizeof failure)) {
        state = -1;
        return;
    }
    void* h = qfmu_open_here(QFMU_REAL_BINARY3, QFMU_REAL_WHAT3, failure, sizeof failure);
#else
    void* h = qfmu_open_beside(QFMU_REAL_BINARY3, QFMU_REAL_WHAT3, failure, sizeof failure);
#endif
    if (!h) {
        state = -1;
        return;
    }
#define QFMU_BIND(ret, name, params, args, err) R.name = (ret(*) params)qfmu_lib_symbol(h, #name);
    QFMU_FUNCTIONS3(QFMU_BIND)
#undef QFMU_BIND
    R.fmi3FreeInstance = (fmi3FreeInstanceTYPE*)qfmu_lib_symbol(h, "fmi3FreeInstance");
    R.fmi3EnterInitializationMode = (fmi3EnterInitializationModeTYPE*)qfmu_lib_symbol(h, "fmi3EnterInitializationMode");
    R.fmi3DoStep = (fmi3DoStepTYPE*)qfmu_lib_symbol(h, "fmi3DoStep");
    R.finalizePythonInterpreter = (void (*)(void))qfmu_lib_symbol(h, "finalizePythonInterpreter");
    qfmu_finalize_at_exit(R.finalizePythonInterpreter); /* before its static destructor (qfmu_platform.c) */
    fmi3InstantiateCoSimulationTYPE* inst = (fmi3InstantiateCoSimulationTYPE*)qfmu_lib_symbol(h, "fmi3InstantiateCoSimulation");
    if (!inst || !R.fmi3FreeInstance || !R.fmi3EnterInitializationMode || !R.fmi3DoStep || !R.fmi3SetFloat64) {
        fail("%s %s does not export fmi3InstantiateCoSimulation, fmi3FreeInstance, "
             "fmi3EnterInitializationMode, fmi3DoStep and fmi3SetFloat64", QFMU_REAL_WHAT3, QFMU_REAL_BINARY3);
        return;
    }
#ifndef QFMU_CONTAINER
    qfmu_slave_bind(); /* the direct calls (pyslave.h); without them every call is forwarded */
#endif
    __atomic_store_n(&R.fmi3InstantiateCoSimulation, inst, __ATOMIC_RELEASE);
    state = 1;
}

/* ---- the loader's record of an instance, for the direct calls ----------------------------- */
/* What they need to answer as pythonfmu3 (its cppfmu layer) would: the host's logger and
 * cppfmu's logger settings (debug logging: loggingOn, then fmi3SetDebugLogging; the categories
 * of fmi3SetDebugLogging).  Kept in a list under the registry lock (qfmu_platform.h). */
typedef struct {
    fmi3Instance instance;
    qfmu_slave* slave; /* NULL: every call is forwarded */
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment env;
    int debug_logging;
    char** categories;
    size_t n_categories;
} qfmu_instance3;

static qfmu_instance3** records = NULL;
static size_t n_records = 0;
#ifndef QFMU_CONTAINER
static size_t cap_records = 0;
#endif

static qfmu_instance3* record_of(fmi3Instance instance)
{
    qfmu_instance3* found = NULL;
    qfmu_registry_lock();
    for (size_t i = 0; i < n_records && instance; ++i)
        if (records[i]->instance == instance) {
            found = records[i];
            break;
        }
    qfmu_registry_unlock();
    return found;
}

static void free_categories3(qfmu_instance3* in)
{
    for (size_t i = 0; i < in->n_categories; ++i) free(in->categories[i]);
    free(in->categories);
    in->categories = NULL;
    in->n_categories = 0;
}

#ifndef QFMU_CONTAINER
/* cppfmu's Logger: a debug message only with debug logging on; then only the categories asked
 * for (all when none were); the category "" where pythonfmu3 has none. */
static void instance_log3(void* context, int status, const char* category, const char* message, int debug)
{
    qfmu_instance3* in = (qfmu_instance3*)context;
    if (debug && !in->debug_logging) return;
    const char* c = category ? category : "";
    if (in->n_categories) {
        size_t i = 0;
        while (i < in->n_categories && strcmp(in->categories[i], c) != 0) ++i;
        if (i == in->n_categories) return;
    }
    if (in->log) in->log(in->env, (fmi3Status)status, c, message);
}

static const qfmu_slave_names NAMES3 = {"set_float64", "get_float64", "do_step",
                                        "[setFloat64] PyObject_CallMethod", "[getFloat64] PyObject_CallMethod",
                                        "[doStep] PyObject_CallMethod", 1};

static void add_record(fmi3Instance instance, fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                       fmi3LogMessageCallback log)
{
    qfmu_instance3* in = (qfmu_instance3*)calloc(1, sizeof *in);
    if (!in) return;
    in->instance = instance;
    in->log = log;
    in->env = env;
    in->debug_logging = loggingOn != 0;
    in->slave = qfmu_slave_take(&NAMES3, instance_log3, in);
    if (!in->slave) { /* nothing to serve: no record */
        free(in);
        return;
    }
    qfmu_registry_lock();
    if (n_records == cap_records) {
        size_t cap = cap_records ? 2 * cap_records : 16;
        qfmu_instance3** grown = (qfmu_instance3**)realloc(records, cap * sizeof *grown);
        if (grown) {
            records = grown;
            cap_records = cap;
        }
    }
    int added = n_records < cap_records;
    if (added) records[n_records++] = in;
    qfmu_registry_unlock();
    if (!added) {
        qfmu_slave_free(in->slave);
        free(in);
    }
}
#endif

static void remove_record(fmi3Instance instance)
{
    qfmu_instance3* in = NULL;
    qfmu_registry_lock();
    for (size_t i = 0; i < n_records && instance; ++i)
        if (records[i]->instance == instance) {
            in = records[i];
            records[i] = records[--n_records];
            break;
        }
    qfmu_registry_unlock();
    if (in) {
        qfmu_slave_free(in->slave);
        free_categories3(in);
        free(in);
    }
}

#ifdef QFMU_ERROR_STATUSES
static fmi3Status qfmu_status(fmi3Status s) { return (s == fmi3Fatal || s == fmi3Discard) ? fmi3Error : s; }
#else
static fmi3Status qfmu_status(fmi3Status s) { return s; }
#endif

/* ---- the exported FMI functions ---------------------------------------------------------- */
EXPORT const char* fmi3GetVersion(void) { return "3.0"; }

EXPORT fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference requiredIntermediateVariables[], size_t nRequiredIntermediateVariables,
    fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
    fmi3IntermediateUpdateCallback intermediateUpdate)
{
    qfmu_lock();
    if (state == 0) load();
    int ok = state == 1;
    qfmu_unlock();
    if (!ok) {
        log_to_host(logMessage, instanceEnvironment, instanceName, fmi3Error, "logStatusError", failure);
        return NULL;
    }
#ifndef QFMU_CONTAINER /* the container variant starts no Python itself */
    if (loggingOn) { /* which Python, and the search that found it (as the FMI 2.0 front end logs them) */
        log_to_host(logMessage, instanceEnvironment, instanceName, fmi3OK, "logAll", qfmu_python_info());
        char searched[sizeof failure];
        snprintf(searched, sizeof searched, "Python search: %s", qfmu_python_trace());
        log_to_host(logMessage, instanceEnvironment, instanceName, fmi3OK, "logAll", searched);
    }
#endif
    fmi3Instance c = R.fmi3InstantiateCoSimulation(instanceName, instantiationToken, resourcePath, visible,
                                                   loggingOn, eventModeUsed, earlyReturnAllowed,
                                                   requiredIntermediateVariables, nRequiredIntermediateVariables,
                                                   instanceEnvironment, logMessage, intermediateUpdate);
    if (c && !qfmu_reg_add(c, NULL)) {
        R.fmi3FreeInstance(c);
        return NULL;
    }
#ifndef QFMU_CONTAINER
    if (c) add_record(c, loggingOn, instanceEnvironment, logMessage);
#endif
    return c;
}

EXPORT fmi3Instance fmi3InstantiateModelExchange(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    log_to_host(logMessage, instanceEnvironment, instanceName, fmi3Error, "logStatusError",
                "this FMU supports co-simulation only (fmi3InstantiateCoSimulation), not model exchange");
    return NULL;
}

EXPORT fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
    fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption,
    fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    log_to_host(logMessage, instanceEnvironment, instanceName, fmi3Error, "logStatusError",
                "this FMU supports co-simulation only (fmi3InstantiateCoSimulation), not scheduled execution");
    return NULL;
}

EXPORT void fmi3FreeInstance(fmi3Instance instance)
{
    if (!qfmu_reg_remove(instance, NULL)) return; /* unknown, or freed already: nothing to do */
    remove_record(instance);
    if (instance && R.fmi3FreeInstance) R.fmi3FreeInstance(instance);
}

/* For a container in front of this FMU (qfmu_probe_inner): can it start?  1, or 0 with the
 * message fmi3InstantiateCoSimulation would log (the FMI 2.0 front end's qfmuProbe). */
EXPORT int qfmuProbe(char* err, size_t n)
{
    qfmu_lock();
    if (state == 0) load();
    int ok = state == 1;
    if (!ok && err && n) snprintf(err, n, "%s", failure);
    qfmu_unlock();
    return ok;
}

/* pythonfmu3's binary exports this as PythonFMU 0.7.0's does (quadfmu/fmi/instance.py calls it
 * before a process that loaded the FMU exits): forwarded. */
EXPORT void finalizePythonInterpreter(void)
{
    if (R.finalizePythonInterpreter) R.finalizePythonInterpreter();
}

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                              fmi3Float64 tolerance, fmi3Float64 startTime,
                                              fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    if (!QFMU_LIVE(instance) || !R.fmi3EnterInitializationMode) return fmi3Error;
#ifdef QFMU_CONTAINER
    return R.fmi3EnterInitializationMode(instance, toleranceDefined, tolerance, startTime, stopTimeDefined,
                                         stopTime);
#else
    const fmi3ValueReference vr = QFMU_START_TIME_VR;
    fmi3Status s = R.fmi3SetFloat64(instance, &vr, 1, &startTime, 1);
    if (s > fmi3Warning) return qfmu_status(s);
    return qfmu_status(R.fmi3EnterInitializationMode(instance, toleranceDefined, tolerance, startTime,
                                                     stopTimeDefined, stopTime));
#endif
}

EXPORT fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                             fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                             fmi3Boolean* eventHandlingNeeded, fmi3Boolean* terminateSimulation,
                             fmi3Boolean* earlyReturn, fmi3Float64* lastSuccessfulTime)
{
    if (!QFMU_LIVE(instance) || !R.fmi3DoStep) return fmi3Error;
#ifdef QFMU_CONTAINER
    return R.fmi3DoStep(instance, currentCommunicationPoint, communicationStepSize,
                        noSetFMUStatePriorToCurrentPoint, eventHandlingNeeded, terminateSimulation, earlyReturn,
                        lastSuccessfulTime);
#else
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    qfmu_instance3* in = record_of(instance);
    if (in) { /* served directly: cppfmu's fmi3DoStep around pythonfmu3's DoStep */
        int terminate = 0;
        int r = qfmu_slave_do_step(in->slave, currentCommunicationPoint, communicationStepSize, &terminate);
        if (terminate && terminateSimulation) *terminateSimulation = fmi3True;
        if (r != fmi3Fatal && lastSuccessfulTime)
            *lastSuccessfulTime = r == fmi3OK ? currentCommunicationPoint + communicationStepSize
                                              : currentCommunicationPoint;
        return qfmu_status((fmi3Status)r);
    }
    return qfmu_status(R.fmi3DoStep(instance, currentCommunicationPoint, communicationStepSize,
                                    noSetFMUStatePriorToCurrentPoint, eventHandlingNeeded, terminateSimulation,
                                    earlyReturn, lastSuccessfulTime));
#endif
}

#define QFMU_FORWARD(ret, name, params, args, err) \
    EXPORT ret name params { return R.name && QFMU_LIVE(instance) ? qfmu_status(R.name args) : (err); }
QFMU_PLAIN3(QFMU_FORWARD)
#undef QFMU_FORWARD

/* ---- the calls served directly when the slave is ours (pyslave.h) ------------------------- */
EXPORT fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                 size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    if (!QFMU_LIVE(instance) || !QFMU_ARRAY(valueReferences, nValueReferences) || !QFMU_ARRAY(values, nValues))
        return fmi3Error;
    qfmu_instance3* in = record_of(instance);
    if (in)
        return qfmu_status((fmi3Status)qfmu_slave_set_real(in->slave, valueReferences, nValueReferences, values,
                                                           nValues));
    return R.fmi3SetFloat64 ? qfmu_status(R.fmi3SetFloat64(instance, valueReferences, nValueReferences, values,
                                                           nValues)) : fmi3Error;
}

EXPORT fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                 size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    if (!QFMU_LIVE(instance) || !QFMU_ARRAY(valueReferences, nValueReferences) || !QFMU_ARRAY(values, nValues))
        return fmi3Error;
    qfmu_instance3* in = record_of(instance);
    if (in)
        return qfmu_status((fmi3Status)qfmu_slave_get_real(in->slave, valueReferences, nValueReferences, values,
                                                           nValues));
    return R.fmi3GetFloat64 ? qfmu_status(R.fmi3GetFloat64(instance, valueReferences, nValueReferences, values,
                                                           nValues)) : fmi3Error;
}

/* pythonfmu3's reset makes a new Python slave: the direct calls follow it. */
EXPORT fmi3Status fmi3Reset(fmi3Instance instance)
{
    if (!QFMU_LIVE(instance) || !R.fmi3Reset) return fmi3Error;
    fmi3Status r = R.fmi3Reset(instance);
    qfmu_instance3* in = record_of(instance);
    if (in && !qfmu_slave_retake(in->slave)) {
        in->slave = NULL; /* freed by retake */
        remove_record(instance);
    }
    return qfmu_status(r);
}

EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                                      const fmi3String categories[])
{
    if (!QFMU_LIVE(instance) || !QFMU_ARRAY(categories, nCategories) || !R.fmi3SetDebugLogging) return fmi3Error;
    for (size_t i = 0; i < nCategories; ++i)
        if (!categories[i]) return fmi3Error;
    fmi3Status r = R.fmi3SetDebugLogging(instance, loggingOn, nCategories, categories);
    qfmu_instance3* in = record_of(instance);
    if (in && r == fmi3OK) { /* cppfmu's logger settings, mirrored */
        free_categories3(in);
        in->debug_logging = loggingOn != 0;
        in->categories = nCategories ? (char**)calloc(nCategories, sizeof *in->categories) : NULL;
        for (size_t i = 0; in->categories && i < nCategories; ++i) {
            const char* c = categories[i] ? categories[i] : "";
            size_t len = strlen(c) + 1;
            in->categories[i] = (char*)malloc(len);
            if (!in->categories[i]) break;
            memcpy(in->categories[i], c, len);
            in->n_categories = i + 1;
        }
    }
    return qfmu_status(r);
}

/* ---- the FMU states: made here (registered), used and freed only by their own instance ----
 * pythonfmu3 trusts the pointers: a NULL, freed or foreign state, or a second free, would reach
 * its Python reference counts.  Refused with fmi3Error and nothing changed (as the FMI 2.0
 * front end's guards, instances.h). */
EXPORT fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState* FMUState)
{
    if (!QFMU_LIVE(instance) || !FMUState || !R.fmi3GetFMUState) return fmi3Error;
    if (*FMUState && !QFMU_STATE(instance, *FMUState)) return fmi3Error; /* an existing state is updated */
    fmi3FMUState old = *FMUState;
    fmi3Status r = qfmu_status(R.fmi3GetFMUState(instance, FMUState));
    if (r <= fmi3Warning && *FMUState) {
        if (old && old != *FMUState) qfmu_reg_remove(old, instance);
        if (!qfmu_reg_add(*FMUState, instance)) return fmi3Error;
    }
    return r;
}

EXPORT fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    if (!QFMU_LIVE(instance) || !QFMU_STATE(instance, FMUState) || !R.fmi3SetFMUState) return fmi3Error;
    return qfmu_status(R.fmi3SetFMUState(instance, FMUState));
}

EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState* FMUState)
{
    if (!QFMU_LIVE(instance) || !FMUState) return fmi3Error;
    if (*FMUState == NULL) return fmi3OK; /* nothing to free, as the standard says */
    if (!QFMU_STATE(instance, *FMUState) || !R.fmi3FreeFMUState) return fmi3Error;
    fmi3FMUState was = *FMUState;
    fmi3Status r = qfmu_status(R.fmi3FreeFMUState(instance, FMUState));
    if (r <= fmi3Warning) qfmu_reg_remove(was, instance);
    return r;
}

EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t* size)
{
    if (!QFMU_LIVE(instance) || !QFMU_STATE(instance, FMUState) || !size || !R.fmi3SerializedFMUStateSize)
        return fmi3Error;
    return qfmu_status(R.fmi3SerializedFMUStateSize(instance, FMUState, size));
}

EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                        size_t size)
{
    if (!QFMU_LIVE(instance) || !QFMU_STATE(instance, FMUState) || !QFMU_ARRAY(serializedState, size)
        || !R.fmi3SerializeFMUState)
        return fmi3Error;
    return qfmu_status(R.fmi3SerializeFMUState(instance, FMUState, serializedState, size));
}

EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                          fmi3FMUState* FMUState)
{
    if (!QFMU_LIVE(instance) || !QFMU_ARRAY(serializedState, size) || !FMUState || !R.fmi3DeserializeFMUState)
        return fmi3Error;
    if (*FMUState && !QFMU_STATE(instance, *FMUState)) return fmi3Error;
    fmi3FMUState old = *FMUState;
    fmi3Status r = qfmu_status(R.fmi3DeserializeFMUState(instance, serializedState, size, FMUState));
    if (r <= fmi3Warning && *FMUState) {
        if (old && old != *FMUState) qfmu_reg_remove(old, instance);
        if (!qfmu_reg_add(*FMUState, instance)) return fmi3Error;
    }
    return r;
}

/* 1 if the instance's set/get/step calls are served directly (pyslave.h), else 0 (as the FMI
 * 2.0 front end's). */
EXPORT int qfmuDirectCalls(fmi3Instance instance) { return QFMU_LIVE(instance) && record_of(instance) != NULL; }
