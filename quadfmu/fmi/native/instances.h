/*
 * instances.h -- the native loader's registry of live components and FMU states, and the
 * checks every forwarded FMI call passes first (included once by pyfmu_loader.c, after its
 * FMI types and its table R of PythonFMU's functions).
 *
 * PythonFMU 0.7.0 trusts every pointer a host gives it: fmi2FreeInstance twice is a double
 * free (the host aborts), a call on a freed instance or a NULL/unknown FMU state dereferences
 * garbage (SIGSEGV).  Here the loader keeps the components fmi2Instantiate returned and the
 * states fmi2GetFMUstate/fmi2DeSerializeFMUstate made, under a mutex (hosts may run instances
 * on several threads), and refuses, with fmi2Error and nothing changed:
 *   - any call on a component it did not hand out, or has freed (a second fmi2FreeInstance
 *     does nothing);
 *   - a NULL state pointer, or a state this instance does not own, in Get/Set/Free/
 *     SerializedSize/Serialize/DeSerialize (fmi2FreeFMUstate of *state == NULL does nothing, as
 *     the standard says);
 *   - a NULL value-reference, value or category array with n > 0, a NULL string among the
 *     values of fmi2SetString, a NULL output pointer;
 * and fmi2Instantiate refuses (NULL and a message) a GUID other than the one in the FMU's
 * modelDescription.xml (read from the loader's own folder, ../../modelDescription.xml, so
 * nothing per FMU is compiled in and one build serves every FMU byte for byte), and a Model
 * Exchange request when the description offers only co-simulation.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef QFMU_INSTANCES_H
#define QFMU_INSTANCES_H

#include "qfmu_platform.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define QFMU_GO_ON ((fmi2Status)-1) /* a guard's "nothing to refuse: forward the call" */

#include "registry.h" /* the live components and states, shared with the FMI 3.0 front end */

/* ---- fmi2Instantiate's checks: the GUID and the kind of FMU ------------------------------- */
/* The FMU's modelDescription.xml as text (malloc'd), found from this binary's own path
 * (binaries/<platform>/<id>.so), or NULL. */
static char* qfmu_read_model_description(void)
{
    char path[4096];
    if (!qfmu_own_directory(path, sizeof path)) return NULL;
    for (int up = 0; up < 2; ++up) { /* strip <platform>, binaries */
        char* slash = strrchr(path, '/');
#ifdef _WIN32
        char* back = strrchr(path, '\\');
        if (!slash || (back && back > slash)) slash = back;
#endif
        if (!slash) return NULL;
        *slash = '\0';
    }
    if (strlen(path) + sizeof "/modelDescription.xml" > sizeof path) return NULL;
    strcat(path, "/modelDescription.xml");
    FILE* f = qfmu_fopen(path, "rb");
    if (!f) return NULL;
    char* text = NULL;
    if (fseek(f, 0, SEEK_END) == 0) {
        long n = ftell(f);
        if (n > 0 && n < (64L << 20) && fseek(f, 0, SEEK_SET) == 0 && (text = (char*)malloc((size_t)n + 1))) {
            size_t got = fread(text, 1, (size_t)n, f);
            text[got] = '\0';
        }
    }
    fclose(f);
    return text;
}

static char qfmu_own_guid[256];
static int qfmu_has_guid = 0, qfmu_cosim_only = 0;

static void qfmu_md_facts(void)
{
    char* md = qfmu_read_model_description();
    if (!md) return; /* no description at hand: PythonFMU's own checks only */
    const char* root = strstr(md, "<fmiModelDescription");
    const char* end = root ? strchr(root, '>') : NULL;
    const char* g = root ? strstr(root, " guid=\"") : NULL;
    if (!g || g > end) g = root ? strstr(root, "\tguid=\"") : NULL;
    if (!g || g > end) g = root ? strstr(root, "\nguid=\"") : NULL;
    if (g && g < end) {
        g += 7;
        const char* q = strchr(g, '"');
        if (q && (size_t)(q - g) < sizeof qfmu_own_guid) {
            memcpy(qfmu_own_guid, g, (size_t)(q - g));
            qfmu_own_guid[q - g] = '\0';
            qfmu_has_guid = 1;
        }
    }
    qfmu_cosim_only = strstr(md, "<CoSimulation") != NULL && strstr(md, "<ModelExchange") == NULL;
    free(md);
}

/* 1 if the request may go on; else 0 with the reason in why. */
static int qfmu_instantiate_ok(fmi2Type type, fmi2String guid, char* why, size_t n)
{
    static int read = 0;
    qfmu_registry_lock();
    if (!read) {
        qfmu_md_facts();
        read = 1;
    }
    qfmu_registry_unlock();
    if (type != fmi2CoSimulation && (type != fmi2ModelExchange || qfmu_cosim_only)) {
        snprintf(why, n, "fmi2Instantiate refused: %s requested, but this FMU offers co-simulation only "
                 "(fmi2CoSimulation)", type == fmi2ModelExchange ? "Model Exchange" : "an unknown FMU type");
        return 0;
    }
    if (qfmu_has_guid && (guid == NULL || strcmp(guid, qfmu_own_guid) != 0)) {
        snprintf(why, n, "fmi2Instantiate refused: fmuGUID %.100s is not this FMU's %s (the GUID of another "
                 "FMU, or of another build of it?)", guid ? guid : "(NULL)", qfmu_own_guid);
        return 0;
    }
    return 1;
}

/* ---- the guards of the forwarded calls (QFMU_GO_ON: forward; else the status to answer) ---
 * fmi2SetReal, fmi2GetReal, fmi2DoStep, fmi2Reset, fmi2GetRealStatus and fmi2GetBooleanStatus
 * make the same checks in the front end, with one look-up that also finds the instance's record
 * (qfmu_reg_get: they may be served directly, pyslave.h). */
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#define QFMU_NEED(cond) do { if (!(cond)) return fmi2Error; } while (0)

static fmi2Status qfmu_guard_fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[])
{ QFMU_NEED(QFMU_LIVE(c) && QFMU_ARRAY(cat, n)); for (size_t i = 0; i < n; ++i) QFMU_NEED(cat[i]); return QFMU_GO_ON; }
static fmi2Status qfmu_guard_fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real t1)
{ QFMU_NEED(QFMU_LIVE(c)); return QFMU_GO_ON; }
static fmi2Status qfmu_guard_fmi2EnterInitializationMode(fmi2Component c) { QFMU_NEED(QFMU_LIVE(c)); return QFMU_GO_ON; }
static fmi2Status qfmu_guard_fmi2ExitInitializationMode(fmi2Component c) { QFMU_NEED(QFMU_LIVE(c)); return QFMU_GO_ON; }
static fmi2Status qfmu_guard_fmi2Terminate(fmi2Component c) { QFMU_NEED(QFMU_LIVE(c)); return QFMU_GO_ON; }
#define QFMU_GET_SET(kind, T)                                                                       \
    static fmi2Status qfmu_guard_fmi2Get##kind(fmi2Component c, const fmi2ValueReference vr[], size_t n, T v[]) \
    { QFMU_NEED(QFMU_LIVE(c) && QFMU_ARRAY(vr, n) && QFMU_ARRAY(v, n)); return QFMU_GO_ON; }        \
    static fmi2Status qfmu_guard_fmi2Set##kind(fmi2Component c, const fmi2ValueReference vr[], size_t n, const T v[]) \
    { QFMU_NEED(QFMU_LIVE(c) && QFMU_ARRAY(vr, n) && QFMU_ARRAY(v, n)); return QFMU_GO_ON; }
QFMU_GET_SET(Integer, fmi2Integer)
QFMU_GET_SET(Boolean, fmi2Boolean)
#undef QFMU_GET_SET
static fmi2Status qfmu_guard_fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
{ QFMU_NEED(QFMU_LIVE(c) && QFMU_ARRAY(vr, n) && QFMU_ARRAY(v, n)); return QFMU_GO_ON; }
static fmi2Status qfmu_guard_fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[])
{ QFMU_NEED(QFMU_LIVE(c) && QFMU_ARRAY(vr, n) && QFMU_ARRAY(v, n)); for (size_t i = 0; i < n; ++i) QFMU_NEED(v[i]); return QFMU_GO_ON; }

/* The states: made here (the call forwarded by the guard itself, to register what it made),
 * used and freed only by their own instance. */
static fmi2Status qfmu_guard_fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s)
{
    QFMU_NEED(QFMU_LIVE(c) && s && R.fmi2GetFMUstate);
    QFMU_NEED(*s == NULL || QFMU_STATE(c, *s)); /* an existing state is updated (or replaced) */
    fmi2FMUstate old = *s;
    fmi2Status r = R.fmi2GetFMUstate(c, s);
    if ((r == fmi2OK || r == fmi2Warning) && *s) {
        if (old && old != *s) qfmu_reg_remove(old, c);
        if (!qfmu_reg_add(*s, c)) return fmi2Error;
    }
    return r;
}
static fmi2Status qfmu_guard_fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s)
{ QFMU_NEED(QFMU_LIVE(c) && QFMU_STATE(c, s)); return QFMU_GO_ON; }
static fmi2Status qfmu_guard_fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s)
{
    QFMU_NEED(QFMU_LIVE(c) && s);
    if (*s == NULL) return fmi2OK; /* nothing to free */
    QFMU_NEED(QFMU_STATE(c, *s) && R.fmi2FreeFMUstate);
    fmi2FMUstate was = *s;
    fmi2Status r = R.fmi2FreeFMUstate(c, s);
    if (r == fmi2OK || r == fmi2Warning) qfmu_reg_remove(was, c);
    return r;
}
static fmi2Status qfmu_guard_fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* n)
{ QFMU_NEED(QFMU_LIVE(c) && QFMU_STATE(c, s) && n); return QFMU_GO_ON; }
static fmi2Status qfmu_guard_fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{ QFMU_NEED(QFMU_LIVE(c) && QFMU_STATE(c, s) && QFMU_ARRAY(b, n)); return QFMU_GO_ON; }
static fmi2Status qfmu_guard_fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate* s)
{
    QFMU_NEED(QFMU_LIVE(c) && QFMU_ARRAY(b, n) && s && R.fmi2DeSerializeFMUstate);
    QFMU_NEED(*s == NULL || QFMU_STATE(c, *s));
    fmi2FMUstate old = *s;
    fmi2Status r = R.fmi2DeSerializeFMUstate(c, b, n, s);
    if ((r == fmi2OK || r == fmi2Warning) && *s) {
        if (old && old != *s) qfmu_reg_remove(old, c);
        if (!qfmu_reg_add(*s, c)) return fmi2Error;
    }
    return r;
}

static fmi2Status qfmu_guard_fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                                          const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[])
{ QFMU_NEED(QFMU_LIVE(c) && QFMU_ARRAY(u, nu) && QFMU_ARRAY(du, nu) && QFMU_ARRAY(k, nk) && QFMU_ARRAY(dk, nk)); return QFMU_GO_ON; }
static fmi2Status qfmu_guard_fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                                         const fmi2Integer o[], const fmi2Real v[])
{ QFMU_NEED(QFMU_LIVE(c) && QFMU_ARRAY(vr, n) && QFMU_ARRAY(o, n) && QFMU_ARRAY(v, n)); return QFMU_GO_ON; }
static fmi2Status qfmu_guard_fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                                          const fmi2Integer o[], fmi2Real v[])
{ QFMU_NEED(QFMU_LIVE(c) && QFMU_ARRAY(vr, n) && QFMU_ARRAY(o, n) && QFMU_ARRAY(v, n)); return QFMU_GO_ON; }
static fmi2Status qfmu_guard_fmi2CancelStep(fmi2Component c) { QFMU_NEED(QFMU_LIVE(c)); return QFMU_GO_ON; }
#define QFMU_STATUS_GUARD(kind, T)                                                                  \
    static fmi2Status qfmu_guard_fmi2Get##kind##Status(fmi2Component c, const fmi2StatusKind k, T* v) \
    { QFMU_NEED(QFMU_LIVE(c) && v); return QFMU_GO_ON; }
QFMU_STATUS_GUARD(, fmi2Status)
QFMU_STATUS_GUARD(Integer, fmi2Integer)
QFMU_STATUS_GUARD(String, fmi2String)
#undef QFMU_STATUS_GUARD
#pragma GCC diagnostic pop

#endif
