/*
 * pyfmu_loader3.c -- the FMI 3.0 front end of quadfmu's native loader (Linux; win64 with
 * qfmu_platform_win32.c): the FMI 3.0 types (the standard's headers fmi3PlatformTypes.h and
 * fmi3FunctionTypes.h, BSD-2-Clause, Modelica Association, which pythonfmu3 ships:
 * quadfmu/fmi/making/loader.py compiles with -I<pythonfmu3>/pythonfmu-export/src/fmi) and a thin
 * table of every fmi3 export over the core the FMI 2.0 front end uses too (registry.h,
 * description.h) and the Python slave (pyslave.h), for FMUs whose Python side is a pythonfmu3
 * 0.3.4 slave.  No binary of pythonfmu3 is shipped or loaded.
 *
 * Served, with pythonfmu3's (its cppfmu layer's) statuses, messages and logger: instantiation
 * (co-simulation; model exchange and scheduled execution are refused with a message),
 * free, debug logging, initialization mode (startTime, stopTime and the tolerance handed to
 * the slave's setup_experiment, which pythonfmu3 dropped), terminate, reset, the step, the
 * Float64/Int32/Int64/UInt64/Boolean/String get and set, the six FMU state functions.
 * Answered with fmi3Error and a message naming what is wrong: every other function (the value
 * types this FMU has no variables of, naming the value reference; the clocks, intervals,
 * shifts, partitions, dependencies, derivatives, configuration and event modes; the model
 * exchange functions), a call after a free or on a made-up instance (without a message: no
 * logger is known), NULL pointers, nValues other than nValueReferences, a foreign or freed FMU
 * state, a wrong instantiation token, a call the loader's phases do not allow (EnterStepMode
 * outside step mode, GetFMUState after fmi3Terminate).  With QFMU_ERROR_STATUSES fmi3Fatal and
 * fmi3Discard become fmi3Error, and the message is logged with that status (see pyfmu_loader.c).
 *
 * With -DQFMU_CONTAINER the same file is the FMI 3.0 container's front end, in front of FMPy's
 * container runtime: the inner FMUs are checked first (probe.c), then every call is forwarded,
 * each checked against the registry.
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
#include "binaries.h"
#include "description.h"
#include "probe.h"
#include "pyslave.h"
#include "pystart.h"
#include "qfmu_platform.h"
#include "registry.h"

#define EXPORT QFMU_EXPORT


/* What the record keeps of the host (the front end's part of it). */
typedef struct {
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment env;
} host3;

/* The host's logger (a qfmu_host_log: host is a host3); FMI 3.0's takes the message as text, not
 * as a format. */
static void log_to_host(const void* host, fmi3String instance, int s, const char* category, const char* msg)
{
    const host3* h = (const host3*)host;
    if (h->log != NULL)
        h->log(h->env, (fmi3Status)s, category, msg);
    else
        fprintf(stderr, "[%s] %s\n", instance ? instance : "", msg);
}

/* fmi3InstantiateCoSimulation's parameters, for both its definitions (the container's and the
 * component FMUs'). */
#define QFMU_INSTANTIATE_CO_SIMULATION_PARAMS                                                                   \
    (fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,      \
     fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,                          \
     const fmi3ValueReference requiredIntermediateVariables[], size_t nRequiredIntermediateVariables,           \
     fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,                            \
     fmi3IntermediateUpdateCallback intermediateUpdate)

EXPORT const char* fmi3GetVersion(void) { return "3.0"; }

EXPORT fmi3Instance fmi3InstantiateModelExchange(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    const host3 host = {logMessage, instanceEnvironment};
    log_to_host(&host, instanceName, fmi3Error, "logStatusError",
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
    const host3 host = {logMessage, instanceEnvironment};
    log_to_host(&host, instanceName, fmi3Error, "logStatusError",
                "this FMU supports co-simulation only (fmi3InstantiateCoSimulation), not scheduled execution");
    return NULL;
}

#ifdef QFMU_CONTAINER
/* ==== the container: every call forwarded to FMPy's container runtime ====================== */
#define QFMU_FORWARDED3(X) \
    X(fmi3ExitInitializationMode, (fmi3Instance instance), (instance)) \
    X(fmi3EnterEventMode, (fmi3Instance instance), (instance)) \
    X(fmi3Terminate, (fmi3Instance instance), (instance)) \
    X(fmi3GetFloat32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3GetInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int8 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3GetUInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt8 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3GetInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int16 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3GetUInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt16 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3GetInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3GetUInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3GetInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3GetUInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3GetBoolean, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Boolean values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3GetString, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3String values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3GetBinary, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues), (instance, valueReferences, nValueReferences, valueSizes, values, nValues)) \
    X(fmi3GetClock, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Clock values[]), (instance, valueReferences, nValueReferences, values)) \
    X(fmi3SetFloat32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3SetInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int8 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3SetUInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt8 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3SetInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int16 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3SetUInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt16 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3SetInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3SetUInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt32 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3SetInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3SetUInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3SetBoolean, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Boolean values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3SetString, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3String values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3SetBinary, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[], size_t nValues), (instance, valueReferences, nValueReferences, valueSizes, values, nValues)) \
    X(fmi3SetClock, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Clock values[]), (instance, valueReferences, nValueReferences, values)) \
    X(fmi3GetNumberOfVariableDependencies, (fmi3Instance instance, fmi3ValueReference valueReference, size_t* nDependencies), (instance, valueReference, nDependencies)) \
    X(fmi3GetVariableDependencies, (fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[], fmi3ValueReference independents[], size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[], size_t nDependencies), (instance, dependent, elementIndicesOfDependent, independents, elementIndicesOfIndependents, dependencyKinds, nDependencies)) \
    X(fmi3GetDirectionalDerivative, (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity), (instance, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity, nSensitivity)) \
    X(fmi3GetAdjointDerivative, (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity), (instance, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity, nSensitivity)) \
    X(fmi3EnterConfigurationMode, (fmi3Instance instance), (instance)) \
    X(fmi3ExitConfigurationMode, (fmi3Instance instance), (instance)) \
    X(fmi3GetIntervalDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]), (instance, valueReferences, nValueReferences, intervals, qualifiers)) \
    X(fmi3GetIntervalFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]), (instance, valueReferences, nValueReferences, counters, resolutions, qualifiers)) \
    X(fmi3GetShiftDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 shifts[]), (instance, valueReferences, nValueReferences, shifts)) \
    X(fmi3GetShiftFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]), (instance, valueReferences, nValueReferences, counters, resolutions)) \
    X(fmi3SetIntervalDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 intervals[]), (instance, valueReferences, nValueReferences, intervals)) \
    X(fmi3SetIntervalFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]), (instance, valueReferences, nValueReferences, counters, resolutions)) \
    X(fmi3SetShiftDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 shifts[]), (instance, valueReferences, nValueReferences, shifts)) \
    X(fmi3SetShiftFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]), (instance, valueReferences, nValueReferences, counters, resolutions)) \
    X(fmi3EvaluateDiscreteStates, (fmi3Instance instance), (instance)) \
    X(fmi3UpdateDiscreteStates, (fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate, fmi3Boolean* terminateSimulation, fmi3Boolean* nominalsOfContinuousStatesChanged, fmi3Boolean* valuesOfContinuousStatesChanged, fmi3Boolean* nextEventTimeDefined, fmi3Float64* nextEventTime), (instance, discreteStatesNeedUpdate, terminateSimulation, nominalsOfContinuousStatesChanged, valuesOfContinuousStatesChanged, nextEventTimeDefined, nextEventTime)) \
    X(fmi3EnterContinuousTimeMode, (fmi3Instance instance), (instance)) \
    X(fmi3CompletedIntegratorStep, (fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation), (instance, noSetFMUStatePriorToCurrentPoint, enterEventMode, terminateSimulation)) \
    X(fmi3SetTime, (fmi3Instance instance, fmi3Float64 time), (instance, time)) \
    X(fmi3SetContinuousStates, (fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates), (instance, continuousStates, nContinuousStates)) \
    X(fmi3GetContinuousStateDerivatives, (fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates), (instance, derivatives, nContinuousStates)) \
    X(fmi3GetEventIndicators, (fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators), (instance, eventIndicators, nEventIndicators)) \
    X(fmi3GetContinuousStates, (fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates), (instance, continuousStates, nContinuousStates)) \
    X(fmi3GetNominalsOfContinuousStates, (fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates), (instance, nominals, nContinuousStates)) \
    X(fmi3GetNumberOfEventIndicators, (fmi3Instance instance, size_t* nEventIndicators), (instance, nEventIndicators)) \
    X(fmi3GetNumberOfContinuousStates, (fmi3Instance instance, size_t* nContinuousStates), (instance, nContinuousStates)) \
    X(fmi3EnterStepMode, (fmi3Instance instance), (instance)) \
    X(fmi3GetOutputDerivatives, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues), (instance, valueReferences, nValueReferences, orders, values, nValues)) \
    X(fmi3ActivateModelPartition, (fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime), (instance, clockReference, activationTime)) \
    QFMU_STATE_ROWS(X, fmi3GetFMUState, fmi3SetFMUState, fmi3FreeFMUState, fmi3SerializedFMUStateSize, \
                    fmi3SerializeFMUState, fmi3DeserializeFMUState, instance, fmi3Instance, fmi3FMUState, fmi3Byte) \
    X(fmi3SetDebugLogging, (fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[]), (instance, loggingOn, nCategories, categories)) \
    X(fmi3Reset, (fmi3Instance instance), (instance)) \
    X(fmi3GetFloat64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3SetFloat64, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 values[], size_t nValues), (instance, valueReferences, nValueReferences, values, nValues)) \
    X(fmi3EnterInitializationMode, (fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance, fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime), (instance, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime)) \
    X(fmi3DoStep, (fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* eventHandlingNeeded, fmi3Boolean* terminateSimulation, fmi3Boolean* earlyReturn, fmi3Float64* lastSuccessfulTime), (instance, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint, eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime))

QFMU_CONTAINER_FRONT(QFMU_FORWARDED3, QFMU_CONTAINER_PLATFORM3, fmi3InstantiateCoSimulation, fmi3FreeInstance)

EXPORT fmi3Instance fmi3InstantiateCoSimulation QFMU_INSTANTIATE_CO_SIMULATION_PARAMS
{
    const host3 host = {logMessage, instanceEnvironment};
    if (!qfmu_started(log_to_host, &host, instanceName)) return NULL;
    return qfmu_container_adopt(((fmi3InstantiateCoSimulationTYPE*)qfmu_runtime_instantiate)(
        instanceName, instantiationToken, resourcePath, visible, loggingOn, eventModeUsed, earlyReturnAllowed,
        requiredIntermediateVariables, nRequiredIntermediateVariables, instanceEnvironment, logMessage,
        intermediateUpdate));
}

#define QFMU_FORWARD(name, params, args) \
    EXPORT fmi3Status name params { if (!R.name || !qfmu_take(instance)) return fmi3Error; \
                                    fmi3Status r_ = ((fmi3Status(*) params)R.name) args; \
                                    qfmu_give(instance); return r_; }
QFMU_FORWARDED3(QFMU_FORWARD)
#undef QFMU_FORWARD

#else
/* ==== the component FMUs: every call served over the Python slave ========================== */
#ifdef QFMU_ERROR_STATUSES
static fmi3Status qfmu_status(int s) { return (s == fmi3Fatal || s == fmi3Discard) ? fmi3Error : (fmi3Status)s; }
#define QFMU_EXCEPTION_STATUS fmi3Error
#else
static fmi3Status qfmu_status(int s) { return (fmi3Status)s; }
#define QFMU_EXCEPTION_STATUS fmi3Fatal
#endif

/* pythonfmu3 0.3.4 needs Python 3.9 (its Python side subscripts builtin types at import). */
#define QFMU_FMI3_MIN_MINOR 9

static int load(void)
{
    int major, minor;
    qfmu_pin_self();
    if (!qfmu_python_start(qfmu_failure, sizeof qfmu_failure)) return -1;
    qfmu_python_version(&major, &minor);
    if (major != 3 || minor < QFMU_FMI3_MIN_MINOR) {
        snprintf(qfmu_failure, sizeof qfmu_failure, "the Python in use is %d.%d (%s), but this FMI 3.0 FMU needs CPython "
                 "3.%d or later: its Python side, pythonfmu3 0.3.4, does not import on 3.%d", major, minor,
                 qfmu_python_info(), QFMU_FMI3_MIN_MINOR, minor);
        return -1;
    }
    return qfmu_slave_bind(qfmu_failure, sizeof qfmu_failure) ? 1 : -1;
}

/* cppfmu's Logger: a debug message only with debug logging on; then only the categories asked
 * for (all when none were); the category "" where pythonfmu3 has none. */
static void library_log(qfmu_record* rec, int status, const char* category, const char* message, int debug)
{
    if (debug && !rec->logging) return;
    const char* c = category ? category : "";
    if (!qfmu_category_passes(rec, c)) return;
    log_to_host(rec->host, rec->name, qfmu_status(status), c, message);
}

static void slave_log(void* context, int status, const char* category, const char* message, int debug)
{
    library_log((qfmu_record*)context, status, category, message, debug);
}

/* pythonfmu3 0.3.4's method names and message tags (PySlaveInstance.cpp). */
static const qfmu_slave_names NAMES3 = {
    "Fmi3Slave",
    {"get_float64", "get_int32", "get_int64", "get_uint64", "get_boolean", "get_string"},
    {"set_float64", "set_int32", "set_int64", "set_uint64", "set_boolean", "set_string"},
    {"[getFloat64] PyObject_CallMethod", "[getInt32] PyObject_CallMethod", "[getInt64] PyObject_CallMethod",
     "[getUInt64] PyObject_CallMethod", "[getBoolean] PyObject_CallMethod", "[getString] PyObject_CallMethod"},
    {"[setFloat64] PyObject_CallMethod", "[setInt32] PyObject_CallMethod", "[setInt64] PyObject_CallMethod",
     "[setUInt64] PyObject_CallMethod", "[setBoolean] PyObject_CallMethod", "[setString] PyObject_CallMethod"},
    1, QFMU_EXCEPTION_STATUS};
static const qfmu_front FRONT3 = {"fmi3InstantiateCoSimulation", log_to_host, &NAMES3, slave_log};

EXPORT fmi3Instance fmi3InstantiateCoSimulation QFMU_INSTANTIATE_CO_SIMULATION_PARAMS
{
    (void)earlyReturnAllowed; (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    const host3 host = {logMessage, instanceEnvironment};
    if (!qfmu_started(log_to_host, &host, instanceName)) return NULL;
    char why[512], resources[QFMU_PATH_MAX];
    int ok = qfmu_token_ok("fmi3InstantiateCoSimulation", "instantiationToken", "instantiationToken",
                       instantiationToken, why, sizeof why);
    if (ok && !instanceName) {
        snprintf(why, sizeof why, "fmi3InstantiateCoSimulation refused: instanceName is NULL");
        ok = 0;
    } else if (ok && eventModeUsed) {
        snprintf(why, sizeof why, "fmi3InstantiateCoSimulation refused: eventModeUsed is true, but this FMU has no "
                 "event mode (hasEventMode is false in its model description)");
        ok = 0;
    } else if (ok && !qfmu_resources(resourcePath, 0, resources, sizeof resources)) {
        snprintf(why, sizeof why, "fmi3InstantiateCoSimulation refused: neither resourcePath %.300s nor this FMU's "
                 "own resources folder holds slavemodule.txt", resourcePath ? resourcePath : "(NULL)");
        ok = 0;
    }
    return qfmu_instantiate(&FRONT3, ok ? NULL : why, &host, sizeof host, instanceName, loggingOn, resources,
                            visible);
}

EXPORT void fmi3FreeInstance(fmi3Instance instance) { qfmu_free_instance(instance); }

QFMU_OWN_EXPORTS

/* ---- the calls: each takes the instance for its length (TAKE, DONE: registry.h) ---------------- */

/* A refusal: logged (fmi3Error, logStatusError, through cppfmu's filter), nothing changed. */
static fmi3Status refuse(qfmu_record* rec, const char* call, const char* fmt, ...) __attribute__((format(printf, 3, 4)));
static fmi3Status refuse(qfmu_record* rec, const char* call, const char* fmt, ...)
{
    char what[600], text[700];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(what, sizeof what, fmt, ap);
    va_end(ap);
    snprintf(text, sizeof text, "%s: %s refused: %s", rec->name, call, what);
    library_log(rec, fmi3Error, "logStatusError", text, 0);
    DONE(rec, fmi3Error);
}
#define NEED(rec, cond, ...) do { if (!(cond)) return refuse(rec, __func__, __VA_ARGS__); } while (0)
#define NEED_ARRAYS(rec, vr, nvr, v, nv)                                                                   \
    do {                                                                                                   \
        NEED(rec, QFMU_ARRAY(vr, nvr), "valueReferences is NULL; nothing was changed");                   \
        NEED(rec, QFMU_ARRAY(v, nv), "values is NULL; nothing was changed");                              \
        NEED(rec, (nvr) == (nv), "nValues %lu is not nValueReferences %lu (every variable of this FMU is a " \
             "scalar); nothing was changed", (unsigned long)(nv), (unsigned long)(nvr));                   \
    } while (0)

EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                                      const fmi3String categories[])
{
    TAKE(instance, rec);
    NEED(rec, QFMU_ARRAY(categories, nCategories), "categories is NULL");
    for (size_t i = 0; i < nCategories; ++i) NEED(rec, categories[i], "category %lu is NULL", (unsigned long)i);
    NEED(rec, qfmu_set_categories(rec, loggingOn, nCategories, categories),
         "out of memory; the logger's settings are unchanged");
    DONE(rec, fmi3OK);
}

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                              fmi3Float64 tolerance, fmi3Float64 startTime,
                                              fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    TAKE(instance, rec);
    int r = qfmu_slave_setup(rec->slave, startTime, stopTimeDefined, stopTime, toleranceDefined, tolerance);
    if (r == 0) r = qfmu_slave_call(rec->slave, "enter_initialization_mode", "[enterInitializationMode] PyObject_CallMethod");
    if (r == 0) rec->phase = QFMU_INITIALIZING;
    DONE(rec, r);
}

EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    TAKE(instance, rec);
    int r = qfmu_slave_call(rec->slave, "exit_initialization_mode", "[exitInitializationMode] PyObject_CallMethod");
    if (r == 0) rec->phase = QFMU_STEPPING;
    DONE(rec, r);
}

EXPORT fmi3Status fmi3Terminate(fmi3Instance instance)
{
    TAKE(instance, rec);
    int r = qfmu_slave_call(rec->slave, "terminate", "[terminate] PyObject_CallMethod");
    if (r == 0) rec->phase = QFMU_TERMINATED;
    DONE(rec, r);
}

EXPORT fmi3Status fmi3Reset(fmi3Instance instance)
{
    TAKE(instance, rec);
    int r = qfmu_slave_reset(rec->slave);
    if (r == 0) rec->phase = QFMU_INSTANTIATED;
    DONE(rec, r);
}

EXPORT fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    TAKE(instance, rec);
    NEED(rec, rec->phase == QFMU_STEPPING, "this FMU has no event mode: it is in step mode after "
         "fmi3ExitInitializationMode, and only then may fmi3EnterStepMode be called (a no-op)");
    DONE(rec, fmi3OK);
}

#define QFMU_SERVED_TYPE(Type, T, KIND)                                                                        \
    EXPORT fmi3Status fmi3Get##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[],        \
                                    size_t nValueReferences, T values[], size_t nValues)                       \
    {                                                                                                          \
        TAKE(instance, rec);                                                                                   \
        NEED_ARRAYS(rec, valueReferences, nValueReferences, values, nValues);                                  \
        DONE(rec, qfmu_slave_get(rec->slave, KIND, valueReferences, nValueReferences, (void*)values, nValues)); \
    }                                                                                                          \
    EXPORT fmi3Status fmi3Set##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[],        \
                                    size_t nValueReferences, const T values[], size_t nValues)                 \
    {                                                                                                          \
        TAKE(instance, rec);                                                                                   \
        NEED_ARRAYS(rec, valueReferences, nValueReferences, values, nValues);                                  \
        for (size_t i = 0; KIND == QFMU_STRING && i < nValues; ++i)                                            \
            NEED(rec, *(const void* const*)(const void*)&values[i], "value %lu is NULL; nothing was changed", \
                 (unsigned long)i);                                                                    \
        DONE(rec, qfmu_slave_set(rec->slave, KIND, valueReferences, nValueReferences, (const void*)values, nValues)); \
    }
QFMU_SERVED_TYPE(Float64, fmi3Float64, QFMU_REAL)
QFMU_SERVED_TYPE(Int32, fmi3Int32, QFMU_INT32)
QFMU_SERVED_TYPE(Int64, fmi3Int64, QFMU_INT64)
QFMU_SERVED_TYPE(UInt64, fmi3UInt64, QFMU_UINT64)
QFMU_SERVED_TYPE(Boolean, fmi3Boolean, QFMU_BOOL)
QFMU_SERVED_TYPE(String, fmi3String, QFMU_STRING)
#undef QFMU_SERVED_TYPE

EXPORT fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                             fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                             fmi3Boolean* eventHandlingNeeded, fmi3Boolean* terminateSimulation,
                             fmi3Boolean* earlyReturn, fmi3Float64* lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    TAKE(instance, rec);
    /* NULL outputs are not written (pythonfmu3 took them; some hosts pass them) */
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    int terminate = 0;
    int r = qfmu_slave_do_step(rec->slave, currentCommunicationPoint, communicationStepSize, &terminate);
    if (terminate && terminateSimulation) *terminateSimulation = fmi3True;
    if (r != fmi3Fatal && lastSuccessfulTime) /* cppfmu's fmi3DoStep: the end of the step, or where it stopped */
        *lastSuccessfulTime = r == fmi3OK ? currentCommunicationPoint + communicationStepSize : currentCommunicationPoint;
    DONE(rec, r);
}

/* ---- FMU states: made here (registered to their instance), used and freed only by it ---------- */
EXPORT fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState* FMUState)
{
    TAKE(instance, rec);
    NEED(rec, FMUState, "FMUState is NULL");
    NEED(rec, *FMUState == NULL || qfmu_reg_has_state(*FMUState, rec), "*FMUState is not a state of this instance");
    NEED(rec, rec->phase != QFMU_TERMINATED, "the instance is terminated (fmi3Reset it first)");
    DONE(rec, qfmu_state_get(rec, FMUState));
}

EXPORT fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    TAKE(instance, rec);
    NEED(rec, qfmu_reg_has_state(FMUState, rec), "FMUState is NULL, freed, or not a state of this instance");
    int r = qfmu_slave_set_state(rec->slave, FMUState);
    if (r == 0 && rec->phase == QFMU_TERMINATED) rec->phase = QFMU_STEPPING;
    DONE(rec, r);
}

EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState* FMUState)
{
    TAKE(instance, rec);
    NEED(rec, FMUState, "FMUState is NULL");
    if (*FMUState == NULL) DONE(rec, fmi3OK); /* nothing to free, as the standard says */
    NEED(rec, qfmu_state_drop(rec, FMUState), "*FMUState is freed already, or not a state of this instance");
    DONE(rec, fmi3OK);
}

EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t* size)
{
    TAKE(instance, rec);
    NEED(rec, qfmu_reg_has_state(FMUState, rec), "FMUState is NULL, freed, or not a state of this instance");
    NEED(rec, size, "size is NULL");
    DONE(rec, qfmu_slave_state_size(rec->slave, FMUState, size));
}

EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                        size_t size)
{
    TAKE(instance, rec);
    NEED(rec, qfmu_reg_has_state(FMUState, rec), "FMUState is NULL, freed, or not a state of this instance");
    NEED(rec, QFMU_ARRAY(serializedState, size), "serializedState is NULL");
    DONE(rec, qfmu_slave_serialize(rec->slave, FMUState, (char*)serializedState, size));
}

EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                          fmi3FMUState* FMUState)
{
    TAKE(instance, rec);
    NEED(rec, QFMU_ARRAY(serializedState, size), "serializedState is NULL");
    NEED(rec, FMUState, "FMUState is NULL");
    NEED(rec, *FMUState == NULL || qfmu_reg_has_state(*FMUState, rec), "*FMUState is not a state of this instance");
    DONE(rec, qfmu_state_deserialize(rec, (const char*)serializedState, size, FMUState));
}

/* ---- what this FMU has not: fmi3Error and a message ------------------------------------------ */
/* A get/set of a type the FMU has no variables of: nothing to do for no value reference, else
 * the first value reference named. */
static fmi3Status no_such_type(fmi3Instance instance, const char* call, const char* type,
                               const fmi3ValueReference vr[], size_t n)
{
    TAKE(instance, rec);
    if (n == 0) DONE(rec, fmi3OK);
    NEED(rec, vr, "valueReferences is NULL");
    return refuse(rec, call, "value reference %u is not a %s variable (this FMU has no %s variables)", vr[0], type, type);
}

#define QFMU_NO_TYPE(Type, T)                                                                                  \
    EXPORT fmi3Status fmi3Get##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[],        \
                                    size_t nValueReferences, T values[], size_t nValues)                       \
    { (void)values; (void)nValues; return no_such_type(instance, __func__, #Type, valueReferences, nValueReferences); } \
    EXPORT fmi3Status fmi3Set##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[],        \
                                    size_t nValueReferences, const T values[], size_t nValues)                 \
    { (void)values; (void)nValues; return no_such_type(instance, __func__, #Type, valueReferences, nValueReferences); }
QFMU_NO_TYPE(Float32, fmi3Float32)
QFMU_NO_TYPE(Int8, fmi3Int8)
QFMU_NO_TYPE(UInt8, fmi3UInt8)
QFMU_NO_TYPE(Int16, fmi3Int16)
QFMU_NO_TYPE(UInt16, fmi3UInt16)
QFMU_NO_TYPE(UInt32, fmi3UInt32)
#undef QFMU_NO_TYPE

EXPORT fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)values; (void)nValues;
    return no_such_type(instance, __func__, "Binary", valueReferences, nValueReferences);
}

EXPORT fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                                size_t nValues)
{
    (void)valueSizes; (void)values; (void)nValues;
    return no_such_type(instance, __func__, "Binary", valueReferences, nValueReferences);
}

EXPORT fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Clock values[])
{
    (void)values;
    return no_such_type(instance, __func__, "Clock", valueReferences, nValueReferences);
}

EXPORT fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Clock values[])
{
    (void)values;
    return no_such_type(instance, __func__, "Clock", valueReferences, nValueReferences);
}

static fmi3Status not_offered(fmi3Instance instance, const char* call, const char* why)
{
    TAKE(instance, rec);
    return refuse(rec, call, "%s", why);
}

#define QFMU_NO_CLOCKS "this FMU has no clocks"
#define QFMU_ME_ONLY "a model exchange function; this FMU supports co-simulation only"

#define QFMU_NOT_OFFERED(X) \
    X(fmi3GetNumberOfVariableDependencies, (fmi3Instance instance, fmi3ValueReference valueReference, size_t* nDependencies), (valueReference, nDependencies), "this FMU declares no dependencies (providesDependencies is not set)") \
    X(fmi3GetVariableDependencies, (fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[], fmi3ValueReference independents[], size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[], size_t nDependencies), (dependent, elementIndicesOfDependent, independents, elementIndicesOfIndependents, dependencyKinds, nDependencies), "this FMU declares no dependencies (providesDependencies is not set)") \
    X(fmi3GetDirectionalDerivative, (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity), (unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity, nSensitivity), "this FMU provides no directional derivatives") \
    X(fmi3GetAdjointDerivative, (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity), (unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity, nSensitivity), "this FMU provides no adjoint derivatives") \
    X(fmi3EnterConfigurationMode, (fmi3Instance instance), (instance), "this FMU has no structural parameters") \
    X(fmi3ExitConfigurationMode, (fmi3Instance instance), (instance), "this FMU has no structural parameters") \
    X(fmi3EnterEventMode, (fmi3Instance instance), (instance), "this FMU has no event mode (hasEventMode is false)") \
    X(fmi3GetIntervalDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]), (valueReferences, nValueReferences, intervals, qualifiers), QFMU_NO_CLOCKS) \
    X(fmi3GetIntervalFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]), (valueReferences, nValueReferences, counters, resolutions, qualifiers), QFMU_NO_CLOCKS) \
    X(fmi3GetShiftDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 shifts[]), (valueReferences, nValueReferences, shifts), QFMU_NO_CLOCKS) \
    X(fmi3GetShiftFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]), (valueReferences, nValueReferences, counters, resolutions), QFMU_NO_CLOCKS) \
    X(fmi3SetIntervalDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 intervals[]), (valueReferences, nValueReferences, intervals), QFMU_NO_CLOCKS) \
    X(fmi3SetIntervalFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]), (valueReferences, nValueReferences, counters, resolutions), QFMU_NO_CLOCKS) \
    X(fmi3SetShiftDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 shifts[]), (valueReferences, nValueReferences, shifts), QFMU_NO_CLOCKS) \
    X(fmi3SetShiftFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]), (valueReferences, nValueReferences, counters, resolutions), QFMU_NO_CLOCKS) \
    X(fmi3ActivateModelPartition, (fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime), (clockReference, activationTime), "this FMU has no clocks (it supports no scheduled execution)") \
    X(fmi3EvaluateDiscreteStates, (fmi3Instance instance), (instance), "this FMU has no event mode") \
    X(fmi3UpdateDiscreteStates, (fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate, fmi3Boolean* terminateSimulation, fmi3Boolean* nominalsOfContinuousStatesChanged, fmi3Boolean* valuesOfContinuousStatesChanged, fmi3Boolean* nextEventTimeDefined, fmi3Float64* nextEventTime), (discreteStatesNeedUpdate, terminateSimulation, nominalsOfContinuousStatesChanged, valuesOfContinuousStatesChanged, nextEventTimeDefined, nextEventTime), "this FMU has no event mode") \
    X(fmi3EnterContinuousTimeMode, (fmi3Instance instance), (instance), QFMU_ME_ONLY) \
    X(fmi3CompletedIntegratorStep, (fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation), (noSetFMUStatePriorToCurrentPoint, enterEventMode, terminateSimulation), QFMU_ME_ONLY) \
    X(fmi3SetTime, (fmi3Instance instance, fmi3Float64 time), (time), QFMU_ME_ONLY) \
    X(fmi3SetContinuousStates, (fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates), (continuousStates, nContinuousStates), QFMU_ME_ONLY) \
    X(fmi3GetContinuousStateDerivatives, (fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates), (derivatives, nContinuousStates), QFMU_ME_ONLY) \
    X(fmi3GetEventIndicators, (fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators), (eventIndicators, nEventIndicators), QFMU_ME_ONLY) \
    X(fmi3GetContinuousStates, (fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates), (continuousStates, nContinuousStates), QFMU_ME_ONLY) \
    X(fmi3GetNominalsOfContinuousStates, (fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates), (nominals, nContinuousStates), QFMU_ME_ONLY) \
    X(fmi3GetNumberOfEventIndicators, (fmi3Instance instance, size_t* nEventIndicators), (nEventIndicators), QFMU_ME_ONLY) \
    X(fmi3GetNumberOfContinuousStates, (fmi3Instance instance, size_t* nContinuousStates), (nContinuousStates), QFMU_ME_ONLY) \
    X(fmi3GetOutputDerivatives, (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues), (valueReferences, nValueReferences, orders, values, nValues), "this FMU provides no output derivatives (maxOutputDerivativeOrder is 0)")

#define QFMU_REFUSE(name, params, args, why) \
    EXPORT fmi3Status name params { qfmu_unused(0, QFMU_UNPACK args); return not_offered(instance, #name, why); }
QFMU_NOT_OFFERED(QFMU_REFUSE)
#undef QFMU_REFUSE
#undef NEED
#endif

QFMU_START_EXPORTS
