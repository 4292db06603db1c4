/*
 * registry.h -- the native loader's core, shared by both front ends (pyfmu_loader.c, FMI 2.0;
 * pyfmu_loader3.c, FMI 3.0), which include it after their types: the registry of live
 * instances and their FMU states, the atomic take that holds an instance for the length of a
 * call (TAKE, DONE), the phases every call is checked against, the record of an instance (its
 * Python slave, its logger's settings, the last step), its FMU states made and dropped, the
 * start done once (qfmu_loaded over each front end's load()), the instantiation once a front
 * end's own checks are done (qfmu_instantiate, over the front end's logger and names), the
 * exports beside FMI that both have, and the containers' runtime opened, bound and its
 * instances registered, with what both container front ends do alike (QFMU_CONTAINER_FRONT,
 * QFMU_STATE_ROWS).  Nothing here knows FMI's types.
 *
 * Every exported call on an instance is:  if (!qfmu_take(c)) refuse; ...; qfmu_give(c).
 * qfmu_take answers NULL for an instance the loader did not hand out or has freed, and for one
 * being freed; a free (qfmu_take_to_free) marks the instance dying under the registry lock --
 * from then on every take refuses it -- and waits until the calls in flight on it returned,
 * so that it never frees what another thread is using (two threads freeing one instance: one
 * frees it, the other finds it dying or gone and does nothing).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef QFMU_REGISTRY_H
#define QFMU_REGISTRY_H

#include "binaries.h"
#include "probe.h"
#include "pyslave.h"
#include "pystart.h"
#include "qfmu_platform.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The phases the loader tracks itself (the Python slave enforces the full state machine; these
 * guard what never reaches it, and the calls after a free). */
typedef enum { QFMU_INSTANTIATED, QFMU_INITIALIZING, QFMU_STEPPING, QFMU_TERMINATED } qfmu_phase;

/* A component's record (the component pointer the host holds is the record itself). */
typedef struct {
    qfmu_slave* slave;
    char* name;
    int logging;       /* the library's logger: on/off (FMI 2.0: everything; FMI 3.0: debug messages) */
    char** categories; /* and the categories asked for (none: all) */
    size_t n_categories;
    qfmu_phase phase;
    double last_time;  /* FMI 2.0's fmi2LastSuccessfulTime, fmi2Terminated */
    int terminated;
    void* host;        /* the front end's copy of the host's callbacks */
} qfmu_record;

typedef struct {
    void* p;       /* an instance (a record, or the container runtime's), or a state */
    void* owner;   /* NULL for an instance; its instance for a state */
    unsigned busy; /* an instance's calls in flight */
    unsigned long caller; /* the thread that made the last of them (qfmu_thread_id) */
    int dying;     /* an instance being freed: every take refuses it */
} qfmu_entry;

static qfmu_entry* qfmu_reg = NULL;
static size_t qfmu_reg_n = 0, qfmu_reg_cap = 0;
static size_t qfmu_live = 0; /* records registered */

static inline long qfmu_reg_find(const void* p, const void* owner)
{
    for (size_t i = 0; i < qfmu_reg_n; ++i)
        if (qfmu_reg[i].p == p && qfmu_reg[i].owner == owner) return (long)i;
    return -1;
}

/* Registers (p, owner); 0 when out of memory. */
static inline int qfmu_reg_add(void* p, void* owner)
{
    int ok = 1;
    qfmu_registry_lock();
    if (qfmu_reg_find(p, owner) < 0) {
        if (qfmu_reg_n == qfmu_reg_cap) {
            size_t cap = qfmu_reg_cap ? 2 * qfmu_reg_cap : 16;
            qfmu_entry* grown = (qfmu_entry*)realloc(qfmu_reg, cap * sizeof *grown);
            if (!grown) ok = 0;
            else {
                qfmu_reg = grown;
                qfmu_reg_cap = cap;
            }
        }
        if (ok) {
            qfmu_reg[qfmu_reg_n++] = (qfmu_entry){p, owner, 0, 0, 0};
            if (!owner) ++qfmu_live;
        }
    }
    qfmu_registry_unlock();
    return ok;
}

/* Removes a state of its record; 1 if it was there. */
static inline int qfmu_reg_remove_state(void* state, void* owner)
{
    qfmu_registry_lock();
    long i = state ? qfmu_reg_find(state, owner) : -1;
    if (i >= 0) qfmu_reg[i] = qfmu_reg[--qfmu_reg_n];
    qfmu_registry_unlock();
    return i >= 0;
}

static inline int qfmu_reg_has_state(void* state, void* owner)
{
    qfmu_registry_lock();
    int found = state != NULL && qfmu_reg_find(state, owner) >= 0;
    qfmu_registry_unlock();
    return found;
}

/* The instance c, held for one call (its record for the front ends); NULL if c is not a live
 * instance, or is being freed. */
static inline void* qfmu_take(void* c)
{
    qfmu_registry_lock();
    long i = c ? qfmu_reg_find(c, NULL) : -1;
    if (i >= 0 && qfmu_reg[i].dying) i = -1;
    if (i >= 0) ++qfmu_reg[i].busy, qfmu_reg[i].caller = qfmu_thread_id();
    qfmu_registry_unlock();
    return i >= 0 ? c : NULL;
}

static inline void qfmu_give(void* c)
{
    qfmu_registry_lock();
    long i = qfmu_reg_find(c, NULL);
    if (i >= 0 && qfmu_reg[i].busy) --qfmu_reg[i].busy;
    qfmu_registry_unlock();
}

/* For a free: the instance c, taken out of the registry once no call is in flight on it (its
 * states stay, for qfmu_pop_state); NULL if c is not live, another thread is freeing it, or the
 * free comes from inside a call on this thread (a host's logger callback freeing the instance
 * that logs: it stays live, and a later free from outside frees it). */
static inline void* qfmu_take_to_free(void* c)
{
    qfmu_registry_lock();
    long i = c ? qfmu_reg_find(c, NULL) : -1;
    if (i >= 0 && qfmu_reg[i].dying) i = -1;
    /* a free from inside a call on this thread (a logger's callback) would wait for itself: refused */
    if (i >= 0 && qfmu_reg[i].busy && qfmu_reg[i].caller == qfmu_thread_id()) i = -1;
    if (i >= 0) qfmu_reg[i].dying = 1;
    qfmu_registry_unlock();
    if (i < 0) return NULL;
    for (;;) { /* wait for the calls in flight (another thread's: FMI forbids it, hosts do it) */
        qfmu_registry_lock();
        i = qfmu_reg_find(c, NULL);
        if (qfmu_reg[i].busy == 0) break;
        qfmu_registry_unlock();
        qfmu_yield();
    }
    qfmu_reg[i] = qfmu_reg[--qfmu_reg_n];
    --qfmu_live;
    qfmu_registry_unlock();
    return c;
}

/* One state of owner taken out of the registry, or NULL when it has none left. */
static inline void* qfmu_pop_state(void* owner)
{
    void* state = NULL;
    qfmu_registry_lock();
    for (size_t j = 0; j < qfmu_reg_n && !state; ++j)
        if (qfmu_reg[j].owner == owner) {
            state = qfmu_reg[j].p;
            qfmu_reg[j] = qfmu_reg[--qfmu_reg_n];
        }
    qfmu_registry_unlock();
    return state;
}

/* No instance left: a foreign thread may drop its kept Python thread state (pyslave.h). */
static inline int qfmu_none_live(void)
{
    qfmu_registry_lock();
    int none = qfmu_live == 0;
    qfmu_registry_unlock();
    return none;
}

/* Frees a record once taken out (its slave, its strings); states first, by the caller. */
static inline void qfmu_record_free(qfmu_record* rec)
{
    qfmu_slave_free(rec->slave);
    for (size_t i = 0; i < rec->n_categories; ++i) free(rec->categories[i]);
    free(rec->categories);
    free(rec->name);
    free(rec->host);
    free(rec);
}

/* A new record: the instance's name, a copy of host_size bytes of the host's callbacks (host
 * may be NULL: zeros), the logger on or off; NULL when out of memory. */
static inline qfmu_record* qfmu_record_new(const char* name, const void* host, size_t host_size, int logging)
{
    qfmu_record* rec = (qfmu_record*)calloc(1, sizeof *rec);
    size_t len = strlen(name) + 1;
    if (rec) rec->name = (char*)malloc(len);
    if (rec) rec->host = calloc(1, host_size);
    if (!rec || !rec->name || !rec->host) {
        if (rec) {
            free(rec->name);
            free(rec->host);
            free(rec);
        }
        return NULL;
    }
    memcpy(rec->name, name, len);
    if (host) memcpy(rec->host, host, host_size);
    rec->logging = logging != 0;
    return rec;
}

/* The record's Python slave made (pyslave.h) and the record registered: rec, or NULL with rec
 * freed (*out_of_memory set when the slave was made but the registry could not grow; a failed
 * slave logged its reason already). */
static inline qfmu_record* qfmu_record_serve(qfmu_record* rec, const qfmu_slave_names* names, const char* resources,
                                             int visible, qfmu_slave_logger log, int* out_of_memory)
{
    rec->slave = qfmu_slave_new(names, resources, rec->name, visible != 0, log, rec);
    *out_of_memory = rec->slave != NULL;
    if (rec->slave && qfmu_reg_add(rec, NULL)) return rec;
    qfmu_record_free(rec);
    return NULL;
}

/* The loader's own exports (not FMI), the same in both front ends: whether an instance is live
 * and served here (quadfmu's master then calls its set/get/step functions without releasing
 * Python's GIL), and how many Python thread states the loader made for threads Python did not
 * know (one per such thread, kept while it lives: pyslave.h; for tests and benchmarks). */
#define QFMU_OWN_EXPORTS                                                                            \
    QFMU_EXPORT int qfmuDirectCalls(void* c)                                                        \
    {                                                                                               \
        if (!qfmu_take(c)) return 0;                                                                \
        qfmu_give(c);                                                                               \
        return 1;                                                                                   \
    }                                                                                               \
    QFMU_EXPORT unsigned long qfmuThreadStates(void) { return qfmu_slave_thread_states(); }

/* Both versions' free: the instance taken out once no call is in flight, its states and its
 * slave dropped; nothing for an instance that is not live or is being freed by another thread. */
static inline void qfmu_free_instance(void* c)
{
    qfmu_record* rec = (qfmu_record*)qfmu_take_to_free(c);
    if (!rec) return;
    for (void* s; (s = qfmu_pop_state(rec)) != NULL;) qfmu_slave_state_free(s);
    qfmu_record_free(rec);
    if (qfmu_none_live()) qfmu_slave_thread_done();
}

/* After a get or deserialize of an FMU state that answered r: the new state made registered to
 * rec and put in *slot (the state it replaces freed).  Returns r, or 3 (Error) when out of
 * memory (then made is dropped and *slot is left alone). */
static inline int qfmu_state_made(qfmu_record* rec, int r, void* made, void** slot)
{
    if (r != 0) return r;
    if (!qfmu_reg_add(made, rec)) {
        qfmu_slave_state_free(made);
        return 3;
    }
    if (*slot && qfmu_reg_remove_state(*slot, rec)) qfmu_slave_state_free(*slot);
    *slot = made;
    return 0;
}

/* fmiXGetFMUState and fmiXDeserializeFMUState, once the front end checked their arguments (*slot
 * NULL or a state of rec): the slave's state, or the one of the size bytes, made and put in
 * *slot as qfmu_state_made puts it; the status. */
static inline int qfmu_state_get(qfmu_record* rec, void** slot)
{
    void* made = NULL;
    int r = qfmu_slave_get_state(rec->slave, &made);
    return qfmu_state_made(rec, r, made, slot);
}

static inline int qfmu_state_deserialize(qfmu_record* rec, const char* bytes, size_t size, void** slot)
{
    void* made = NULL;
    int r = qfmu_slave_deserialize(rec->slave, bytes, size, &made);
    return qfmu_state_made(rec, r, made, slot);
}

/* fmiXFreeFMUState of a state *slot (not NULL): 1 when it was rec's (then it is freed and *slot
 * NULL), 0 when it is freed already or not a state of rec. */
static inline int qfmu_state_drop(qfmu_record* rec, void** slot)
{
    if (!qfmu_reg_remove_state(*slot, rec)) return 0;
    qfmu_slave_state_free(*slot);
    *slot = NULL;
    return 1;
}

/* The library logger's settings, as fmiXSetDebugLogging gives them; 0 when out of memory (then
 * nothing is changed: the filter stays what it was). */
static inline int qfmu_set_categories(qfmu_record* rec, int on, size_t n, const char* const* cat)
{
    char** copy = n ? (char**)calloc(n, sizeof *copy) : NULL;
    if (n && !copy) return 0;
    for (size_t i = 0; i < n; ++i) {
        size_t len = strlen(cat[i]) + 1;
        copy[i] = (char*)malloc(len);
        if (!copy[i]) {
            for (size_t j = 0; j < i; ++j) free(copy[j]);
            free(copy);
            return 0;
        }
        memcpy(copy[i], cat[i], len);
    }
    for (size_t i = 0; i < rec->n_categories; ++i) free(rec->categories[i]);
    free(rec->categories);
    rec->categories = copy;
    rec->n_categories = n;
    rec->logging = on != 0;
    return 1;
}

/* Whether the library's logger lets a message of this category through (the filter only). */
static inline int qfmu_category_passes(const qfmu_record* rec, const char* category)
{
    if (!rec->n_categories) return 1;
    for (size_t i = 0; i < rec->n_categories; ++i)
        if (strcmp(rec->categories[i], category ? category : "") == 0) return 1;
    return 0;
}

/* A plain-text path from a file URI (file:///a%20b/ -> /a b/; file://localhost/ too; on
 * Windows file:///C:/x -> C:/x), every %XX decoded; or the text itself when it is no URI.
 * 0 if it does not fit or a %XX is malformed. */
static inline int qfmu_path_from_uri(const char* uri, char* out, size_t size)
{
    const char* p = uri;
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
        else if (*p != '/') return 0; /* another host */
#ifdef _WIN32
        if (p[0] == '/' && p[1] && p[2] == ':') ++p;
#endif
    } else if (strncmp(p, "file:/", 6) == 0) {
        p += 5;
    }
    size_t j = 0;
    for (; *p; ++p) {
        char ch = *p;
        if (ch == '%') {
            int hi, lo;
            char h = p[1], l = h ? p[2] : 0;
            hi = h >= '0' && h <= '9' ? h - '0' : h >= 'a' && h <= 'f' ? h - 'a' + 10 : h >= 'A' && h <= 'F' ? h - 'A' + 10 : -1;
            lo = l >= '0' && l <= '9' ? l - '0' : l >= 'a' && l <= 'f' ? l - 'a' + 10 : l >= 'A' && l <= 'F' ? l - 'A' + 10 : -1;
            if (hi < 0 || lo < 0) return 0;
            ch = (char)(hi * 16 + lo);
            p += 2;
        }
        if (j + 1 >= size) return 0;
        out[j++] = ch;
    }
    out[j] = '\0';
    return 1;
}

/* The FMU's resources folder: the host's (decoded) when it holds slavemodule.txt, else the one
 * beside this binary (<fmu>/binaries/<platform>/../../resources), which is this FMU's whatever
 * the host passed.  0 if neither holds it. */
static inline int qfmu_resources(const char* given, int is_uri, char* out, size_t size)
{
    char probe[QFMU_PATH_MAX + 32];
    if (given && given[0] && (is_uri ? qfmu_path_from_uri(given, out, size) : (snprintf(out, size, "%s", given), 1))) {
        size_t len = strlen(out);
        while (len > 1 && (out[len - 1] == '/' || out[len - 1] == QFMU_SEP)) out[--len] = '\0';
        snprintf(probe, sizeof probe, "%s%cslavemodule.txt", out, QFMU_SEP);
        if (qfmu_is_file(probe)) return 1;
    }
    if (!qfmu_own_directory(out, size)) return 0;
    for (int up = 0; up < 2; ++up) {
        char* slash = strrchr(out, QFMU_SEP);
#ifdef _WIN32
        char* fwd = strrchr(out, '/');
        if (!slash || (fwd && fwd > slash)) slash = fwd;
#endif
        if (!slash) return 0;
        *slash = '\0';
    }
    if (strlen(out) + sizeof "/resources" > size) return 0;
    size_t len = strlen(out);
    out[len] = QFMU_SEP;
    memcpy(out + len + 1, "resources", sizeof "resources");
    snprintf(probe, sizeof probe, "%s%cslavemodule.txt", out, QFMU_SEP);
    return qfmu_is_file(probe);
}

#define QFMU_ARRAY(a, n) ((n) == 0 || (a) != NULL) /* an array a call reads or writes n values of */

/* For the tables of functions a front end refuses: their unused arguments, used.
 * qfmu_unused(0, QFMU_UNPACK (a, b, c)) */
static inline void qfmu_unused(int n, ...) { (void)n; }
#define QFMU_UNPACK(...) __VA_ARGS__

/* ---- the front end's start, the same in both: done once, whoever calls first -------------------
 * Each front end defines load(): its Python found and started (or, for a container, its inner
 * FMUs checked and FMPy's runtime bound); 1 when ready, -1 when it failed, the reason written
 * in qfmu_failure.  qfmu_loaded() runs it once under the loader's lock and answers whether it
 * is ready; the failure text is written once, before the state is set, and never again, so it
 * may be read after the lock. */
static int qfmu_load_state = 0; /* 0: not tried, 1: ready, -1: failed (the reason in qfmu_failure) */
static char qfmu_failure[4096];
static int load(void);

static inline int qfmu_loaded(void)
{
    qfmu_lock();
    if (qfmu_load_state == 0) qfmu_load_state = load();
    int ok = qfmu_load_state == 1;
    qfmu_unlock();
    return ok;
}

/* ---- the instantiation, the same in both front ends -------------------------------------------
 * A front end writes to its host's logger through its qfmu_host_log: host is what it keeps of
 * the host's callbacks (a record's host, or the host's own before there is a record), status an
 * FMI status (QFMU_OK, QFMU_ERROR: the same numbers in FMI 2.0 and 3.0), message plain text. */
#define QFMU_OK 0
#define QFMU_ERROR 3
typedef void (*qfmu_host_log)(const void* host, const char* instance, int status, const char* category,
                              const char* message);

/* The front end started (qfmu_loaded), or 0 with the reason logged to the host's logger. */
static inline int qfmu_started(qfmu_host_log log, const void* host, const char* instance)
{
    if (qfmu_loaded()) return 1;
    log(host, instance, QFMU_ERROR, "logStatusError", qfmu_failure);
    return 0;
}

/* What a front end's instantiation serves its instances with: the call's name for its messages
 * ("fmi2Instantiate"), its logger, its library's names (pyslave.h) and the slave's logger. */
typedef struct {
    const char* call;
    qfmu_host_log log;
    const qfmu_slave_names* names;
    qfmu_slave_logger slave_log;
} qfmu_front;

/* An instantiation the front end's own checks passed (why NULL) or refused (why: the message):
 * with logging on, which Python is used and how it was found, logged first (logAll; a refusal
 * comes after them); then the record of the instance, keeping host_size bytes of host (host
 * may be NULL: zeros), its Python slave made from resources and registered.  The record, or
 * NULL after one message (the refusal, out of memory, or the slave's own reason). */
static inline qfmu_record* qfmu_instantiate(const qfmu_front* front, const char* why, const void* host,
                                            size_t host_size, const char* name, int logging,
                                            const char* resources, int visible)
{
    if (logging) {
        char searched[sizeof qfmu_failure];
        snprintf(searched, sizeof searched, "Python search: %s", qfmu_python_trace());
        front->log(host, name, QFMU_OK, "logAll", qfmu_python_info());
        front->log(host, name, QFMU_OK, "logAll", searched);
    }
    if (why) {
        front->log(host, name, QFMU_ERROR, "logStatusError", why);
        return NULL;
    }
    char out_of_memory_text[128];
    snprintf(out_of_memory_text, sizeof out_of_memory_text, "%s: out of memory", front->call);
    qfmu_record* rec = qfmu_record_new(name, host, host_size, logging);
    int out_of_memory = 1;
    if (rec && qfmu_record_serve(rec, front->names, resources, visible, front->slave_log, &out_of_memory))
        return rec;
    if (out_of_memory) front->log(host, name, QFMU_ERROR, "logStatusError", out_of_memory_text);
    return NULL;
}

/* The front ends' frame of a call on an instance (the component FMUs'): TAKE holds c for the
 * call as rec (an instance not live is refused with Error), DONE gives it back and returns r as
 * the front end's status (its qfmu_status). */
#define TAKE(c, rec) qfmu_record* rec = (qfmu_record*)qfmu_take(c); if (!rec) return qfmu_status(QFMU_ERROR)
#define DONE(rec, r) do { int r_ = (r); qfmu_give(rec); return qfmu_status(r_); } while (0)

/* What both front ends export beside FMI: qfmuProbe, for a container in front of this FMU (or
 * of this container) (qfmu_probe_inner): can it start?  1, or 0 with the message its
 * instantiation would log.  And finalizePythonInterpreter: PythonFMU's and pythonfmu3's
 * binaries exported it and quadfmu's hosts used to call it: nothing to finalize now (Python
 * started here lives until the process exits); kept so that old hosts still link. */
#define QFMU_START_EXPORTS                                                                          \
    QFMU_EXPORT int qfmuProbe(char* err, size_t n)                                                  \
    {                                                                                               \
        int ok = qfmu_loaded();                                                                     \
        if (!ok && err && n) snprintf(err, n, "%s", qfmu_failure);                                  \
        return ok;                                                                                  \
    }                                                                                               \
    QFMU_EXPORT void finalizePythonInterpreter(void) {}

#ifdef QFMU_CONTAINER
/* ---- the containers: FMPy's container runtime behind the front end ------------------------------
 * The runtime opened once the inner FMUs passed their check (platform: the inner FMUs' binaries
 * folder and suffix, binaries.h), or NULL with the reason in qfmu_failure. */
static inline void* qfmu_container_runtime(const char* folder, const char* suffix)
{
    if (!qfmu_probe_inner(folder, suffix, qfmu_failure, sizeof qfmu_failure)) return NULL;
    return qfmu_open_here(QFMU_CONTAINER_RUNTIME, "FMPy's container runtime", qfmu_failure, sizeof qfmu_failure);
}

/* The runtime's instantiate and free: the instantiate called as the front end's type
 * (fmi2InstantiateTYPE, fmi3InstantiateCoSimulationTYPE), the free as it is. */
static void* qfmu_runtime_instantiate = NULL;
static void (*qfmu_runtime_free)(void*) = NULL;

/* The runtime's instantiate and free bound: 1, or -1 with the reason in qfmu_failure when it
 * lacks either. */
static inline int qfmu_container_bind(void* h, const char* instantiate, const char* free_name)
{
    qfmu_runtime_instantiate = qfmu_lib_symbol(h, instantiate);
    *(void**)&qfmu_runtime_free = qfmu_lib_symbol(h, free_name);
    if (qfmu_runtime_instantiate && qfmu_runtime_free) return 1;
    snprintf(qfmu_failure, sizeof qfmu_failure, "FMPy's container runtime %s does not export %s/%s",
             QFMU_CONTAINER_RUNTIME, instantiate, free_name);
    return -1;
}

/* The runtime's new instance c registered (freed again with its free when the registry cannot
 * grow): c, or NULL. */
static inline void* qfmu_container_adopt(void* c)
{
    if (c && !qfmu_reg_add(c, NULL)) {
        qfmu_runtime_free(c);
        return NULL;
    }
    return c;
}

/* 0: a container's calls are not served here (its runtime may step the inner FMUs in threads of
 * its own, which need the GIL a host that keeps it would hold); how many thread states: none. */
#define QFMU_CONTAINER_OWN_EXPORTS                                                                  \
    QFMU_EXPORT int qfmuDirectCalls(void* c) { (void)c; return 0; }                                 \
    QFMU_EXPORT unsigned long qfmuThreadStates(void) { return 0; }

/* The six FMU state functions, the one family of calls both standards have with the same
 * parameters, as rows X(name, params, args) of a container front end's table of calls forwarded:
 * their names in the front end's standard (get, set, free, serialized size, serialize,
 * deserialize), the instance parameter's name (the one the front end's forwarder takes) and the
 * instance's, the state's and a byte's types. */
#define QFMU_STATE_ROWS(X, get, set, free_state, size, serialize, deserialize, c, I, S, B)          \
    X(get, (I c, S* state), (c, state))                                                             \
    X(set, (I c, S state), (c, state))                                                              \
    X(free_state, (I c, S* state), (c, state))                                                      \
    X(size, (I c, S state, size_t* n), (c, state, n))                                               \
    X(serialize, (I c, S state, B bytes[], size_t n), (c, state, bytes, n))                         \
    X(deserialize, (I c, const B bytes[], size_t n, S* state), (c, bytes, n, state))

/* A container front end's runtime and what it does the same in both: R, the runtime's functions
 * of each row X(name, params, args) of the front end's table of calls forwarded (each called as
 * its own type, status (*) params), bound by load() -- the runtime of platform opened once the
 * inner FMUs passed their check (qfmu_container_runtime), the table's functions looked up (one
 * it lacks stays NULL), its instantiate and free, which it must have (qfmu_container_bind) --
 * and the exports free_instance (the instance taken out of the registry once no call is in
 * flight, then freed by the runtime) and the container's own (QFMU_CONTAINER_OWN_EXPORTS). */
#define QFMU_RUNTIME_FIELD(name, params, args) void* name;
#define QFMU_RUNTIME_BIND(name, params, args) R.name = qfmu_lib_symbol(h, #name);
#define QFMU_CONTAINER_FRONT(TABLE, platform, instantiate, free_instance)                          \
    static struct { TABLE(QFMU_RUNTIME_FIELD) } R;                                                  \
    static int load(void)                                                                           \
    {                                                                                               \
        void* h = qfmu_container_runtime(platform);                                                 \
        if (!h) return -1;                                                                          \
        TABLE(QFMU_RUNTIME_BIND)                                                                    \
        return qfmu_container_bind(h, #instantiate, #free_instance);                                \
    }                                                                                               \
    QFMU_EXPORT void free_instance(void* c)                                                         \
    {                                                                                               \
        if (qfmu_take_to_free(c)) qfmu_runtime_free(c);                                             \
    }                                                                                               \
    QFMU_CONTAINER_OWN_EXPORTS

#endif

#endif
