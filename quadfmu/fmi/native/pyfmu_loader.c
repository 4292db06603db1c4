/*
 * pyfmu_loader.c -- a loader shim for FMI 2.0 FMUs built with PythonFMU (Linux).
 *
 * PythonFMU 0.7.0's binary (binaries/linux64/<modelIdentifier>.so) uses libpython's symbols
 * but does not declare libpython as a dependency, so it loads only in a process that already
 * has Python (FMPy, libcosimpy).  In a C host (FMI Library, fmusim, ...) dlopen fails with
 * "undefined symbol: _Py_NoneStruct".
 *
 * This file is the FMI 2.0 front end: it is compiled, together with pystart.c (finding and
 * starting Python, FMI-free) and qfmu_platform.c (the operating-system calls), into
 * binaries/linux64/<modelIdentifier>.so; PythonFMU's binary is shipped unchanged beside it as
 * binaries/linux64/libpythonfmu-export.so (its own SONAME).  It exports the 34 fmi2 functions
 * and finalizePythonInterpreter, and links nothing but libc.  fmi2GetVersion and
 * fmi2GetTypesPlatform answer by themselves.  On the first fmi2Instantiate it has pystart.c
 * find and start Python (see there for the search), then opens libpythonfmu-export.so
 * (RTLD_NOW|RTLD_LOCAL) from its own folder and forwards every call to it; the component
 * pointer is PythonFMU's own.  Whatever fails, fmi2Instantiate returns NULL after an fmi2Error
 * message to the host's logger that names what is missing; nothing aborts.  The interpreter,
 * once started here, is never finalized (it lives until the process exits), and
 * libpythonfmu-export.so is never unloaded.
 *
 * quadfmu's build (quadfmu/fmi/loader.py) compiles these files once per build and puts the
 * result in every FMU (also the container's inner ones); what the FMU was built with goes in
 * resources/python-runtime/python.cfg, read at run time (pystart.c).  With -DQFMU_CONTAINER the
 * same file is the container's front end, in front of FMPy's container runtime.
 * By hand (no libpython, no FMI header needed; with Python.h, PyConfig is used for that X.Y):
 *   cc -O2 -fPIC -shared -fvisibility=hidden -std=c99 -Wall -Wextra -s \
 *      [-DQFMU_HAVE_PYTHON_H -I<python include dir> -DQFMU_PYTHON_VERSION='"3.11"'] \
 *      -Wl,--no-undefined -o <modelIdentifier>.so pyfmu_loader.c pystart.c qfmu_platform.c -ldl -lpthread
 * (-Wl,--no-undefined proves that nothing of libpython is referenced directly.)
 *
 * SPDX-License-Identifier: MIT (to match PythonFMU's licence for an upstream contribution)
 */
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include <math.h>
#include <stdlib.h>

#include "pyslave.h"
#include "pystart.h"
#include "qfmu_platform.h"

#ifdef QFMU_CONTAINER
/* The container variant: in front of FMPy's container runtime, which aborts the host process
 * when an inner FMU cannot start.  It checks every inner FMU first (qfmu_probe_inner) and
 * needs no Python of its own; statuses pass unchanged. */
#ifdef _WIN32
#define QFMU_REAL_BINARY "fmpy-container.dll"
#define QFMU_PLATFORM "win64", ".dll"
#else
#define QFMU_REAL_BINARY "libfmpy-container.so"
#define QFMU_PLATFORM "linux64", ".so"
#endif
#define QFMU_REAL_WHAT "FMPy's container runtime"
#else
#ifdef _WIN32
#define QFMU_REAL_BINARY "pythonfmu-export.dll" /* the name PythonFMU's win64 DLL gives itself */
#else
#define QFMU_REAL_BINARY "libpythonfmu-export.so"
#endif
#define QFMU_REAL_WHAT "PythonFMU's binary"
#endif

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

/* ---- the forwarded functions: X(return type, name, parameters, arguments, value if not loaded) */
/* forwarded as they are (after their guard, instances.h) */
#define QFMU_PLAIN(X) \
    X(fmi2Status, fmi2SetupExperiment, (fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real t1), (c, td, tol, t0, sd, t1), fmi2Error) \
    X(fmi2Status, fmi2EnterInitializationMode, (fmi2Component c), (c), fmi2Error) \
    X(fmi2Status, fmi2ExitInitializationMode, (fmi2Component c), (c), fmi2Error) \
    X(fmi2Status, fmi2Terminate, (fmi2Component c), (c), fmi2Error) \
    X(fmi2Status, fmi2GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]), (c, vr, n, v), fmi2Error) \
    X(fmi2Status, fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]), (c, vr, n, v), fmi2Error) \
    X(fmi2Status, fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]), (c, vr, n, v), fmi2Error) \
    X(fmi2Status, fmi2SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]), (c, vr, n, v), fmi2Error) \
    X(fmi2Status, fmi2SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]), (c, vr, n, v), fmi2Error) \
    X(fmi2Status, fmi2SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]), (c, vr, n, v), fmi2Error) \
    X(fmi2Status, fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate* s), (c, s), fmi2Error) \
    X(fmi2Status, fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (c, s), fmi2Error) \
    X(fmi2Status, fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate* s), (c, s), fmi2Error) \
    X(fmi2Status, fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t* n), (c, s, n), fmi2Error) \
    X(fmi2Status, fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n), (c, s, b, n), fmi2Error) \
    X(fmi2Status, fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* s), (c, b, n, s), fmi2Error) \
    X(fmi2Status, fmi2GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[]), (c, u, nu, k, nk, dk, du), fmi2Error) \
    X(fmi2Status, fmi2SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]), (c, vr, n, o, v), fmi2Error) \
    X(fmi2Status, fmi2GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]), (c, vr, n, o, v), fmi2Error) \
    X(fmi2Status, fmi2CancelStep, (fmi2Component c), (c), fmi2Error) \
    X(fmi2Status, fmi2GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status* v), (c, k, v), fmi2Error) \
    X(fmi2Status, fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer* v), (c, k, v), fmi2Error) \
    X(fmi2Status, fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String* v), (c, k, v), fmi2Error)
/* written out below: served directly (pyslave.h) or followed, when the slave is ours */
#define QFMU_SERVED(X) \
    X(fmi2Status, fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]), (c, on, n, cat), fmi2Error) \
    X(fmi2Status, fmi2Reset, (fmi2Component c), (c), fmi2Error) \
    X(fmi2Status, fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]), (c, vr, n, v), fmi2Error) \
    X(fmi2Status, fmi2SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]), (c, vr, n, v), fmi2Error) \
    X(fmi2Status, fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior), (c, t, h, noPrior), fmi2Error) \
    X(fmi2Status, fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Real* v), (c, k, v), fmi2Error) \
    X(fmi2Status, fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Boolean* v), (c, k, v), fmi2Error)
#define QFMU_FUNCTIONS(X) QFMU_PLAIN(X) QFMU_SERVED(X)

typedef fmi2Component (*fmi2Instantiate_t)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                           const fmi2CallbackFunctions*, fmi2Boolean, fmi2Boolean);

static struct {
#define QFMU_FIELD(ret, name, params, args, err) ret(*name) params;
    QFMU_FUNCTIONS(QFMU_FIELD)
#undef QFMU_FIELD
    fmi2Instantiate_t fmi2Instantiate;
    void (*fmi2FreeInstance)(fmi2Component);
    void (*finalizePythonInterpreter)(void);
} R; /* PythonFMU's functions, set once the real binary is loaded */

#include "instances.h" /* the live components and states; every call's checks (issue 17) */

static int state = 0;          /* 0: not tried, 1: ready, -1: failed (message in failure) */
static char failure[4096];

/* ---- helpers ----------------------------------------------------------------------------- */
static void fail(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
static void fail(const char* fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(failure, sizeof failure, fmt, ap);
    va_end(ap);
    state = -1;
}

static void log_to_host(const fmi2CallbackFunctions* f, fmi2String instance, fmi2Status s,
                        const char* category, const char* msg)
{
    /* The logger's message is a printf format: double every '%'. */
    char buf[2 * sizeof failure];
    size_t j = 0;
    for (const char* p = msg; *p && j + 2 < sizeof buf; ++p) {
        buf[j++] = *p;
        if (*p == '%') buf[j++] = '%';
    }
    buf[j] = '\0';
    if (f != NULL && f->logger != NULL)
        f->logger(f->componentEnvironment, instance ? instance : "", s, category, buf);
    else
        fprintf(stderr, "[%s] %s\n", instance ? instance : "", msg);
}

/* ---- loading PythonFMU's binary (Python started first, by pystart.c), once ---------------- */
static void load(void)
{
#ifdef QFMU_CONTAINER
    if (!qfmu_probe_inner(QFMU_PLATFORM, failure, sizeof failure)) {
        state = -1;
        return;
    }
    void* h = qfmu_open_here(QFMU_REAL_BINARY, QFMU_REAL_WHAT, failure, sizeof failure);
#else
    void* h = qfmu_open_beside(QFMU_REAL_BINARY, QFMU_REAL_WHAT, failure, sizeof failure);
#endif
    if (!h) {
        state = -1;
        return;
    }
#define QFMU_BIND(ret, name, params, args, err) R.name = (ret(*) params)qfmu_lib_symbol(h, #name);
    QFMU_FUNCTIONS(QFMU_BIND)
#undef QFMU_BIND
    R.fmi2FreeInstance = (void (*)(fmi2Component))qfmu_lib_symbol(h, "fmi2FreeInstance");
    R.finalizePythonInterpreter = (void (*)(void))qfmu_lib_symbol(h, "finalizePythonInterpreter");
    qfmu_finalize_at_exit(R.finalizePythonInterpreter); /* before its static destructor (qfmu_platform.c) */
    fmi2Instantiate_t inst = (fmi2Instantiate_t)qfmu_lib_symbol(h, "fmi2Instantiate");
    if (!inst || !R.fmi2FreeInstance) {
        fail("%s %s does not export fmi2Instantiate/fmi2FreeInstance", QFMU_REAL_WHAT, QFMU_REAL_BINARY);
        return;
    }
#ifndef QFMU_CONTAINER
    qfmu_slave_bind(); /* the direct calls (pyslave.h); without them every call is forwarded */
#endif
    __atomic_store_n(&R.fmi2Instantiate, inst, __ATOMIC_RELEASE);
    state = 1;
}

/* ---- the loader's record of an instance --------------------------------------------------- */
/* What the direct calls need to answer as PythonFMU would: its logger's settings (loggingOn,
 * the categories of fmi2SetDebugLogging) and its record of the last step (lastSuccessfulTime,
 * wantsToTerminate, read by fmi2GetRealStatus and fmi2GetBooleanStatus). */
typedef struct {
    qfmu_slave* slave; /* the direct calls, or NULL: every call is forwarded */
    fmi2CallbackFunctions f;
    char* name;
    int logging;
    char** categories;
    size_t n_categories;
    int stepped; /* a step was served directly: the two status values are ours from then on */
    double last_time;
    int terminated;
} qfmu_instance;

static void free_categories(qfmu_instance* in)
{
    for (size_t i = 0; i < in->n_categories; ++i) free(in->categories[i]);
    free(in->categories);
    in->categories = NULL;
    in->n_categories = 0;
}

static void free_instance(qfmu_instance* in)
{
    if (!in) return;
    qfmu_slave_free(in->slave);
    free_categories(in);
    free(in->name);
    free(in);
}

#ifndef QFMU_CONTAINER
/* PythonFMU's logger: only when logging is on, and then only the categories asked for. */
static void instance_log(void* context, int status, const char* category, const char* message, int debug)
{
    (void)debug; /* PythonFMU 0.7.0's messages have no debug flag */
    qfmu_instance* in = (qfmu_instance*)context;
    if (!in->logging) return;
    if (in->n_categories) {
        size_t i = 0;
        while (i < in->n_categories && strcmp(in->categories[i], category ? category : "") != 0) ++i;
        if (i == in->n_categories) return;
    }
    log_to_host(&in->f, in->name, (fmi2Status)status, category, message);
}

static const qfmu_slave_names NAMES = {"set_real", "get_real", "do_step", "[setReal] PyObject_CallMethod",
                                       "[getReal] PyObject_CallMethod", "[doStep] PyObject_CallMethod", 0};
#endif

static qfmu_instance* new_instance(fmi2String name, const fmi2CallbackFunctions* functions, fmi2Boolean loggingOn)
{
    qfmu_instance* in = (qfmu_instance*)calloc(1, sizeof *in);
    size_t len = strlen(name ? name : "") + 1;
    if (in) in->name = (char*)malloc(len);
    if (!in || !in->name) {
        free(in);
        return NULL;
    }
    memcpy(in->name, name ? name : "", len);
    if (functions) in->f = *functions;
    in->logging = loggingOn != 0;
    in->last_time = NAN; /* PythonFMU's start */
#ifndef QFMU_CONTAINER
    in->slave = qfmu_slave_take(&NAMES, instance_log, in);
#endif
    return in;
}

/* ---- the exported FMI functions ---------------------------------------------------------- */
EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    qfmu_lock();
    if (state == 0) load();
    int ok = state == 1;
    qfmu_unlock();
    if (!ok) {
        log_to_host(functions, instanceName, fmi2Error, "logStatusError", failure);
        return NULL;
    }
#ifndef QFMU_CONTAINER /* the container variant starts no Python itself */
    if (loggingOn) {
        log_to_host(functions, instanceName, fmi2OK, "logAll", qfmu_python_info());
        char searched[sizeof failure];
        snprintf(searched, sizeof searched, "Python search: %s", qfmu_python_trace());
        log_to_host(functions, instanceName, fmi2OK, "logAll", searched);
    }
#endif
    char why[512];
    if (!qfmu_instantiate_ok(fmuType, fmuGUID, why, sizeof why)) {
        log_to_host(functions, instanceName, fmi2Error, "logStatusError", why);
        return NULL;
    }
    fmi2Component c = R.fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible, loggingOn);
    if (c && !qfmu_reg_add(c, NULL)) { R.fmi2FreeInstance(c); return NULL; }
    if (c) qfmu_reg_set_data(c, new_instance(instanceName, functions, loggingOn)); /* NULL: all forwarded */
    return c;
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    void* in;
    if (!qfmu_reg_get(c, &in)) return; /* unknown, or freed already: nothing to do */
    qfmu_reg_remove(c, NULL);
    free_instance((qfmu_instance*)in);
    if (c && R.fmi2FreeInstance) R.fmi2FreeInstance(c);
}

/* For a container in front of this FMU (qfmu_probe_inner): can it start?  1, or 0 with the
 * message fmi2Instantiate would log. */
EXPORT int qfmuProbe(char* err, size_t n)
{
    qfmu_lock();
    if (state == 0) load();
    int ok = state == 1;
    if (!ok && err && n) snprintf(err, n, "%s", failure);
    qfmu_unlock();
    return ok;
}

EXPORT void finalizePythonInterpreter(void)
{
    if (R.finalizePythonInterpreter) R.finalizePythonInterpreter();
}

/* With QFMU_ERROR_STATUSES (quadfmu's build sets it), the statuses PythonFMU 0.7.0 gives a slave
 * no way to choose are mapped to the one FMI 2.0 names for them.  PythonFMU answers fmi2Fatal
 * for any Python exception and fmi2Discard when do_step returns False.  quadfmu's slaves
 * (quadfmu/models/slave.py) raise only for errors an instance recovers from -- a call in the
 * wrong state, refused with nothing changed, or an out-of-domain value, which puts the slave
 * in its error state until fmi2Reset -- and return False only to refuse a step, with nothing
 * changed.  Both are fmi2Error in the standard (section 2.1.3); fmi2Fatal would tell the host
 * that every instance of the FMU is lost.  Without the macro the statuses pass unchanged, as a
 * generic PythonFMU slave may mean fmi2Discard. */
#ifdef QFMU_ERROR_STATUSES
static fmi2Status qfmu_status(fmi2Status s) { return (s == fmi2Fatal || s == fmi2Discard) ? fmi2Error : s; }
#else
static fmi2Status qfmu_status(fmi2Status s) { return s; }
#endif

#define QFMU_FORWARD(ret, name, params, args, err) \
    EXPORT ret name params { ret g_ = qfmu_guard_##name args; if (g_ != QFMU_GO_ON) return qfmu_status(g_); \
                             return R.name ? qfmu_status(R.name args) : (err); }
QFMU_PLAIN(QFMU_FORWARD)
#undef QFMU_FORWARD

/* ---- the calls served directly when the slave is ours (pyslave.h) ------------------------- */
#define QFMU_RECORD(c, in) qfmu_instance* in; do { void* d_; if (!qfmu_reg_get((c), &d_)) return fmi2Error; \
                                                      in = (qfmu_instance*)d_; } while (0)

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
{
    QFMU_RECORD(c, in);
    if (!QFMU_ARRAY(vr, n) || !QFMU_ARRAY(v, n)) return fmi2Error;
    if (in && in->slave) return qfmu_status((fmi2Status)qfmu_slave_set_real(in->slave, vr, n, v, n));
    return R.fmi2SetReal ? qfmu_status(R.fmi2SetReal(c, vr, n, v)) : fmi2Error;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    QFMU_RECORD(c, in);
    if (!QFMU_ARRAY(vr, n) || !QFMU_ARRAY(v, n)) return fmi2Error;
    if (in && in->slave) return qfmu_status((fmi2Status)qfmu_slave_get_real(in->slave, vr, n, v, n));
    return R.fmi2GetReal ? qfmu_status(R.fmi2GetReal(c, vr, n, v)) : fmi2Error;
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior)
{
    QFMU_RECORD(c, in);
    if (in && in->slave) {
        int terminate = 0; /* PythonFMU 0.7.0: not asked */
        int r = qfmu_slave_do_step(in->slave, t, h, &terminate);
        in->stepped = 1;
        if (r == fmi2OK) {
            in->last_time = t + h;
        } else if (r == fmi2Discard) { /* PythonFMU: the step refused, the slave wants to end */
            in->last_time = t;
            in->terminated = 1;
        }
        return qfmu_status((fmi2Status)r);
    }
    return R.fmi2DoStep ? qfmu_status(R.fmi2DoStep(c, t, h, noPrior)) : fmi2Error;
}

/* PythonFMU's reset makes a new Python slave: the direct calls follow it. */
EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    QFMU_RECORD(c, in);
    if (!R.fmi2Reset) return fmi2Error;
    fmi2Status r = R.fmi2Reset(c);
    if (in && in->slave && !qfmu_slave_retake(in->slave)) in->slave = NULL;
    return qfmu_status(r);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[])
{
    fmi2Status g = qfmu_guard_fmi2SetDebugLogging(c, on, n, cat);
    if (g != QFMU_GO_ON) return qfmu_status(g);
    QFMU_RECORD(c, in);
    if (!R.fmi2SetDebugLogging) return fmi2Error;
    fmi2Status r = R.fmi2SetDebugLogging(c, on, n, cat);
    if (in && r == fmi2OK) { /* PythonFMU's logger takes both, whatever they are */
        free_categories(in);
        in->logging = on != 0;
        in->categories = n ? (char**)calloc(n, sizeof *in->categories) : NULL;
        for (size_t i = 0; in->categories && i < n; ++i) {
            size_t len = strlen(cat[i]) + 1;
            in->categories[i] = (char*)malloc(len);
            if (!in->categories[i]) break;
            memcpy(in->categories[i], cat[i], len);
            in->n_categories = i + 1;
        }
    }
    return qfmu_status(r);
}

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real* v)
{
    QFMU_RECORD(c, in);
    if (!v) return fmi2Error;
    if (in && in->stepped && k == fmi2LastSuccessfulTime) {
        *v = in->last_time;
        return fmi2OK;
    }
    return R.fmi2GetRealStatus ? qfmu_status(R.fmi2GetRealStatus(c, k, v)) : fmi2Error;
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean* v)
{
    QFMU_RECORD(c, in);
    if (!v) return fmi2Error;
    if (in && in->stepped && k == fmi2Terminated) {
        *v = in->terminated;
        return fmi2OK;
    }
    return R.fmi2GetBooleanStatus ? qfmu_status(R.fmi2GetBooleanStatus(c, k, v)) : fmi2Error;
}

/* 1 if the instance's set/get/step calls are served directly (pyslave.h), else 0: a host that
 * holds Python's GIL may then call them without releasing it (quadfmu's master does). */
EXPORT int qfmuDirectCalls(fmi2Component c)
{
    void* in;
    return qfmu_reg_get(c, &in) && in && ((qfmu_instance*)in)->slave != NULL;
}
#undef QFMU_RECORD
