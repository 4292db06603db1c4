/*
 * pyfmu_loader.c -- the FMI 2.0 front end of quadfmu's native loader (Linux; win64 with
 * qfmu_platform_win32.c): the FMI 2.0 types and a thin table of the 34 fmi2 exports over the
 * core (registry.h: the registry, the take that holds an instance for a call, the logger's
 * settings; description.h: the GUID check) and the Python slave (pyslave.h), for FMUs whose
 * Python side is a PythonFMU 0.7.0 slave.
 *
 * It is compiled, together with pystart.c (finding and starting Python, FMI-free), pyslave.c
 * and qfmu_platform.c, into binaries/linux64/<modelIdentifier>.so, and links nothing but libc.
 * No binary of PythonFMU is shipped or loaded: every call is served here, with the statuses,
 * messages and log categories PythonFMU 0.7.0's C++ layer gives (tests/fmu/test_direct_calls.py
 * compares the two call by call), but for what would crash or abort a host there: every
 * pointer a host passes is checked (the instance against the registry, states against their
 * instance, arrays and strings against NULL), a NULL instance name or resource location is
 * refused, the resource location is decoded whole (PythonFMU decoded only %20), and the FMI
 * functions PythonFMU does not implement answer its messages and statuses.  fmi2GetVersion and
 * fmi2GetTypesPlatform answer by themselves.  On the first fmi2Instantiate pystart.c finds and
 * starts Python; whatever fails, fmi2Instantiate returns NULL after an fmi2Error message to
 * the host's logger that names what is missing.  Python, once started, is never finalized.
 *
 * With QFMU_ERROR_STATUSES (quadfmu's build sets it), the statuses PythonFMU gives a slave no
 * way to choose are the one FMI 2.0 names for them: PythonFMU answers fmi2Fatal for any Python
 * exception and fmi2Discard when do_step returns False, and quadfmu's slaves
 * (quadfmu/models/slave.py) raise only for errors an instance recovers from and return False
 * only to refuse a step, with nothing changed: both fmi2Error (section 2.1.3), and the message
 * is logged with that status too.  Without it the statuses pass unchanged.
 *
 * With -DQFMU_CONTAINER the same file is the container's front end, in front of FMPy's
 * container runtime (shipped beside it): it checks every inner FMU first (qfmu_probe_inner,
 * probe.c) where the runtime would abort the host, then forwards every call, each checked
 * against the registry as here.
 *
 * By hand (no libpython, no FMI header needed; with Python.h, PyConfig is used for that X.Y):
 *   cc -O2 -fPIC -shared -fvisibility=hidden -std=c99 -Wall -Wextra -s \
 *      [-DQFMU_HAVE_PYTHON_H -I<python include dir> -DQFMU_PYTHON_VERSION='"3.11"'] \
 *      -Wl,--no-undefined -o <modelIdentifier>.so pyfmu_loader.c pystart.c pyslave.c probe.c \
 *      qfmu_platform.c -ldl -lpthread
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "binaries.h"
#include "description.h"
#include "probe.h"
#include "pyslave.h"
#include "pystart.h"
#include "qfmu_platform.h"
#include "registry.h"

#define EXPORT QFMU_EXPORT

/* ---- FMI 2.0 types (from the standard, written out so that no header is needed) --------- */
typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef void* fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char* fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void* (*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void*);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;
typedef fmi2Component fmi2InstantiateTYPE(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions*,
                                          fmi2Boolean, fmi2Boolean);



/* The host's logger (a qfmu_host_log: host is the host's fmi2CallbackFunctions); its message is a
 * printf format: every '%' doubled. */
static void log_to_host(const void* host, fmi2String instance, int s, const char* category, const char* msg)
{
    const fmi2CallbackFunctions* f = (const fmi2CallbackFunctions*)host;
    size_t len = strlen(msg);
    char* buf = (char*)malloc(2 * len + 1);
    if (buf) {
        size_t j = 0;
        for (const char* p = msg; *p; ++p) {
            buf[j++] = *p;
            if (*p == '%') buf[j++] = '%';
        }
        buf[j] = '\0';
    }
    if (f != NULL && f->logger != NULL)
        f->logger(f->componentEnvironment, instance ? instance : "", (fmi2Status)s, category,
                  buf ? buf : "(out of memory)");
    else
        fprintf(stderr, "[%s] %s\n", instance ? instance : "", msg);
    free(buf);
}

#ifdef QFMU_CONTAINER
/* ==== the container: every call forwarded to FMPy's container runtime ====================== */
#define QFMU_FORWARDED(X) \
    X(fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]), (c, on, n, cat)) \
    X(fmi2SetupExperiment, (fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real t1), (c, td, tol, t0, sd, t1)) \
    X(fmi2EnterInitializationMode, (fmi2Component c), (c)) \
    X(fmi2ExitInitializationMode, (fmi2Component c), (c)) \
    X(fmi2Terminate, (fmi2Component c), (c)) \
    X(fmi2Reset, (fmi2Component c), (c)) \
    X(fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]), (c, vr, n, v)) \
    X(fmi2GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]), (c, vr, n, v)) \
    X(fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]), (c, vr, n, v)) \
    X(fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]), (c, vr, n, v)) \
    X(fmi2SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]), (c, vr, n, v)) \
    X(fmi2SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]), (c, vr, n, v)) \
    X(fmi2SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]), (c, vr, n, v)) \
    X(fmi2SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]), (c, vr, n, v)) \
    QFMU_STATE_ROWS(X, fmi2GetFMUstate, fmi2SetFMUstate, fmi2FreeFMUstate, fmi2SerializedFMUstateSize, \
                    fmi2SerializeFMUstate, fmi2DeSerializeFMUstate, c, fmi2Component, fmi2FMUstate, fmi2Byte) \
    X(fmi2GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[]), (c, u, nu, k, nk, dk, du)) \
    X(fmi2SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]), (c, vr, n, o, v)) \
    X(fmi2GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]), (c, vr, n, o, v)) \
    X(fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior), (c, t, h, noPrior)) \
    X(fmi2CancelStep, (fmi2Component c), (c)) \
    X(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status* v), (c, k, v)) \
    X(fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Real* v), (c, k, v)) \
    X(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer* v), (c, k, v)) \
    X(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Boolean* v), (c, k, v)) \
    X(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String* v), (c, k, v))

QFMU_CONTAINER_FRONT(QFMU_FORWARDED, QFMU_CONTAINER_PLATFORM2, fmi2Instantiate, fmi2FreeInstance)

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    if (!qfmu_started(log_to_host, functions, instanceName)) return NULL;
    return qfmu_container_adopt(((fmi2InstantiateTYPE*)qfmu_runtime_instantiate)(
        instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible, loggingOn));
}

#define QFMU_FORWARD(name, params, args) \
    EXPORT fmi2Status name params { if (!qfmu_take(c)) return fmi2Error; \
                                    fmi2Status r_ = ((fmi2Status(*) params)R.name) args; qfmu_give(c); return r_; }
QFMU_FORWARDED(QFMU_FORWARD)
#undef QFMU_FORWARD

EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }

#else
/* ==== the component FMUs: every call served over the Python slave ========================== */
#ifdef QFMU_ERROR_STATUSES
static fmi2Status qfmu_status(int s) { return (s == fmi2Fatal || s == fmi2Discard) ? fmi2Error : (fmi2Status)s; }
#else
static fmi2Status qfmu_status(int s) { return (fmi2Status)s; }
#endif
static int load(void)
{
    qfmu_pin_self();
    int ok = qfmu_python_start(qfmu_failure, sizeof qfmu_failure) && qfmu_slave_bind(qfmu_failure, sizeof qfmu_failure);
    return ok ? 1 : -1;
}

/* PythonFMU's logger (Fmi2Logger): only with logging on, only the categories asked for (all
 * when none were); an empty category is passed as NULL. */
static void library_log(qfmu_record* rec, int status, const char* category, const char* message)
{
    if (!rec->logging || !qfmu_category_passes(rec, category)) return;
    log_to_host(rec->host, rec->name, qfmu_status(status), category && category[0] ? category : NULL, message);
}

static void slave_log(void* context, int status, const char* category, const char* message, int debug)
{
    (void)debug; /* PythonFMU 0.7.0's messages have no debug flag */
    library_log((qfmu_record*)context, status, category, message);
}

#ifdef QFMU_ERROR_STATUSES
#define QFMU_EXCEPTION_STATUS fmi2Error
#else
#define QFMU_EXCEPTION_STATUS fmi2Fatal
#endif

/* PythonFMU 0.7.0's method names and message tags (PySlaveInstance.cpp). */
static const qfmu_slave_names NAMES = {
    "Fmi2Slave",
    {"get_real", "get_integer", NULL, NULL, "get_boolean", "get_string"},
    {"set_real", "set_integer", NULL, NULL, "set_boolean", "set_string"},
    {"[getReal] PyObject_CallMethod", "[getInteger] PyObject_CallMethod", NULL, NULL,
     "[getBoolean] PyObject_CallMethod", "[getString] PyObject_CallMethod"},
    {"[setReal] PyObject_CallMethod", "[setInteger] PyObject_CallMethod", NULL, NULL,
     "[setBoolean] PyObject_CallMethod", "[setString] PyObject_CallMethod"},
    0, QFMU_EXCEPTION_STATUS};
static const qfmu_front FRONT = {"fmi2Instantiate", log_to_host, &NAMES, slave_log};

EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    if (!qfmu_started(log_to_host, functions, instanceName)) return NULL;
    char why[512], resources[QFMU_PATH_MAX];
    int token = qfmu_token_ok("fmi2Instantiate", "guid", "fmuGUID", fmuGUID, why, sizeof why);
    if (fmuType != fmi2CoSimulation && (fmuType != fmi2ModelExchange || qfmu_cosim_only)) {
        snprintf(why, sizeof why, "fmi2Instantiate refused: %s requested, but this FMU offers co-simulation only "
                 "(fmi2CoSimulation)", fmuType == fmi2ModelExchange ? "Model Exchange" : "an unknown FMU type");
        token = 0;
    } else if (token && !instanceName) {
        snprintf(why, sizeof why, "fmi2Instantiate refused: instanceName is NULL");
        token = 0;
    } else if (token && !fmuResourceLocation) {
        snprintf(why, sizeof why, "fmi2Instantiate refused: fmuResourceLocation is NULL");
        token = 0;
    } else if (token && !qfmu_resources(fmuResourceLocation, 1, resources, sizeof resources)) {
        snprintf(why, sizeof why, "fmi2Instantiate refused: neither fmuResourceLocation %.300s nor this FMU's own "
                 "resources folder holds slavemodule.txt", fmuResourceLocation);
        token = 0;
    }
    qfmu_record* rec = qfmu_instantiate(&FRONT, token ? NULL : why, functions, sizeof *functions, instanceName,
                                        loggingOn, resources, visible);
    if (rec) rec->last_time = NAN; /* PythonFMU's start */
    return rec;
}

EXPORT void fmi2FreeInstance(fmi2Component c) { qfmu_free_instance(c); }

QFMU_OWN_EXPORTS

/* ---- the calls: each takes the instance for its length (TAKE, DONE: registry.h) ---------------- */
#define NEED(rec, cond) do { if (!(cond)) DONE(rec, fmi2Error); } while (0)

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[])
{
    TAKE(c, rec);
    NEED(rec, QFMU_ARRAY(cat, n));
    for (size_t i = 0; i < n; ++i) NEED(rec, cat[i]);
    if (!qfmu_set_categories(rec, on, n, cat)) {
        log_to_host(rec->host, rec->name, fmi2Error, "logStatusError", "fmi2SetDebugLogging: out of memory; the "
                    "logger's settings are unchanged");
        DONE(rec, fmi2Error);
    }
    DONE(rec, fmi2OK);
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd,
                                      fmi2Real t1)
{
    TAKE(c, rec);
    DONE(rec, qfmu_slave_setup(rec->slave, t0, sd, t1, td, tol));
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    TAKE(c, rec);
    DONE(rec, qfmu_slave_call(rec->slave, "enter_initialization_mode", "[enterInitializationMode] PyObject_CallMethod"));
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    TAKE(c, rec);
    DONE(rec, qfmu_slave_call(rec->slave, "exit_initialization_mode", "[exitInitializationMode] PyObject_CallMethod"));
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c)
{
    TAKE(c, rec);
    DONE(rec, qfmu_slave_call(rec->slave, "terminate", "[terminate] PyObject_CallMethod"));
}

/* PythonFMU's reset makes a new slave object of the same class; its record of the last step stays. */
EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    TAKE(c, rec);
    DONE(rec, qfmu_slave_reset(rec->slave));
}

#define QFMU_GET_SET(Kind, T, KIND, check)                                                                  \
    EXPORT fmi2Status fmi2Get##Kind(fmi2Component c, const fmi2ValueReference vr[], size_t n, T v[])         \
    {                                                                                                       \
        TAKE(c, rec);                                                                                       \
        NEED(rec, QFMU_ARRAY(vr, n) && QFMU_ARRAY(v, n));                                                   \
        DONE(rec, qfmu_slave_get(rec->slave, KIND, vr, n, (void*)v, n));                                    \
    }                                                                                                       \
    EXPORT fmi2Status fmi2Set##Kind(fmi2Component c, const fmi2ValueReference vr[], size_t n, const T v[])   \
    {                                                                                                       \
        TAKE(c, rec);                                                                                       \
        NEED(rec, QFMU_ARRAY(vr, n) && QFMU_ARRAY(v, n));                                                   \
        for (size_t i = 0; check && i < n; ++i) NEED(rec, v[i]);                                            \
        DONE(rec, qfmu_slave_set(rec->slave, KIND, vr, n, (const void*)v, n));                              \
    }
QFMU_GET_SET(Real, fmi2Real, QFMU_REAL, 0)
QFMU_GET_SET(Integer, fmi2Integer, QFMU_INT32, 0)
QFMU_GET_SET(Boolean, fmi2Boolean, QFMU_BOOL, 0)
QFMU_GET_SET(String, fmi2String, QFMU_STRING, 1) /* no NULL among the strings set */
#undef QFMU_GET_SET

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior)
{
    (void)noPrior;
    TAKE(c, rec);
    int terminate = 0; /* PythonFMU 0.7.0: not asked */
    int r = qfmu_slave_do_step(rec->slave, t, h, &terminate);
    if (r == fmi2OK) {
        rec->last_time = t + h;
    } else if (r == fmi2Discard) { /* PythonFMU: the step refused, the slave wants to end */
        rec->last_time = t;
        rec->terminated = 1;
    }
    DONE(rec, r);
}

/* ---- FMU states: made here (registered to their instance), used and freed only by it ---------- */
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s)
{
    TAKE(c, rec);
    NEED(rec, s && (*s == NULL || qfmu_reg_has_state(*s, rec))); /* an existing state is replaced */
    DONE(rec, qfmu_state_get(rec, s));
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s)
{
    TAKE(c, rec);
    NEED(rec, qfmu_reg_has_state(s, rec));
    DONE(rec, qfmu_slave_set_state(rec->slave, s));
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s)
{
    TAKE(c, rec);
    NEED(rec, s);
    if (*s == NULL) DONE(rec, fmi2OK); /* nothing to free, as the standard says */
    NEED(rec, qfmu_state_drop(rec, s));
    DONE(rec, fmi2OK);
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* n)
{
    TAKE(c, rec);
    NEED(rec, qfmu_reg_has_state(s, rec) && n);
    DONE(rec, qfmu_slave_state_size(rec->slave, s, n));
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{
    TAKE(c, rec);
    NEED(rec, qfmu_reg_has_state(s, rec) && QFMU_ARRAY(b, n));
    DONE(rec, qfmu_slave_serialize(rec->slave, s, b, n));
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* s)
{
    TAKE(c, rec);
    NEED(rec, QFMU_ARRAY(b, n) && s && (*s == NULL || qfmu_reg_has_state(*s, rec)));
    DONE(rec, qfmu_state_deserialize(rec, b, n, s));
}

/* ---- what PythonFMU does not implement: its messages and statuses (fmi2.cpp) ------------------ */
static fmi2Status unsupported(qfmu_record* rec, fmi2Status s, const char* category, const char* message)
{
    library_log(rec, s, category, message);
    DONE(rec, s);
}

/* Each: its parameters, the arguments it does not use, PythonFMU's status, category and message. */
#define QFMU_UNSUPPORTED(X) \
    X(fmi2GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[]), (u, nu, k, nk, dk, du), fmi2Error, "cppfmu", "FMI function not supported: fmi2GetDirectionalDerivative") \
    X(fmi2SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]), (vr, n, o, v), fmi2Error, "cppfmu", "FMI function not supported: fmi2SetRealInputDerivatives") \
    X(fmi2GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]), (vr, n, o, v), fmi2Error, "cppfmu", "FMI function not supported: fmiGetRealOutputDerivatives") \
    X(fmi2CancelStep, (fmi2Component c), (c), fmi2Error, NULL, "FMI function not supported: fmi2CancelStep") \
    X(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status* v), (k, v), fmi2Error, NULL, "FMI function not supported: fmi2GetStatus") \
    X(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer* v), (k, v), fmi2Discard, NULL, "FMI function not supported: fmi2GetIntegerStatus") \
    X(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String* v), (k, v), fmi2Discard, NULL, "FMI function not supported: fmi2GetStringStatus")

#define QFMU_REFUSE(name, params, args, status, category, message) \
    EXPORT fmi2Status name params { qfmu_unused(0, QFMU_UNPACK args); TAKE(c, rec); \
                                    return unsupported(rec, status, category, message); }
QFMU_UNSUPPORTED(QFMU_REFUSE)
#undef QFMU_REFUSE

/* The two status inquiries PythonFMU answers, each for one kind, from its record of the last step:
 * the kind answered, the record's field, PythonFMU's message for any other kind (fmi2Discard). */
#define QFMU_STATUS_INQUIRY(Kind, T, answered, field, message)                                     \
    EXPORT fmi2Status fmi2Get##Kind##Status(fmi2Component c, const fmi2StatusKind k, T* v)         \
    {                                                                                              \
        TAKE(c, rec);                                                                              \
        NEED(rec, v);                                                                              \
        if (k != answered) return unsupported(rec, fmi2Discard, NULL, message);                    \
        *v = rec->field;                                                                           \
        DONE(rec, fmi2OK);                                                                         \
    }
QFMU_STATUS_INQUIRY(Real, fmi2Real, fmi2LastSuccessfulTime, last_time, "Invalid status inquiry for fmi2GetRealStatus")
QFMU_STATUS_INQUIRY(Boolean, fmi2Boolean, fmi2Terminated, terminated, "FMI function not supported: fmi2GetBooleanStatus")
#undef QFMU_STATUS_INQUIRY

#undef NEED
#endif

QFMU_START_EXPORTS
