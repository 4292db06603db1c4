/*
 * pyslave.c -- direct calls into a quadfmu Python slave (see pyslave.h).
 *
 * No Python header is used: the few stable-ABI functions needed are looked up in the Python
 * library pystart.c started (or found running), once, by qfmu_slave_bind; nothing of a PyObject
 * is touched but through them, so one binary serves CPython 3.8 to 3.13 alike.
 *
 * What each call does mirrors PythonFMU 0.7.0's PySlaveInstance (SetReal, GetReal, Step and
 * clearLogBuffer, handle_py_exception): the same method with the same arguments (value
 * references as Python ints of their C int value, values as Python floats), the same reading
 * of the result, the queued log messages forwarded after each call with their status and
 * category, and on an exception the same fatal message ("Fatal py exception encountered:
 * [setReal] PyObject_CallMethod" and the exception's repr) and the same reference drops.
 *
 * SPDX-License-Identifier: MIT
 */
#include "pyslave.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pystart.h"
#include "qfmu_platform.h"

typedef struct qfmu_pyobject PyObject; /* opaque: only ever handled through the functions below */
typedef ptrdiff_t Py_ssize_t;

static struct {
    int (*gil_ensure)(void); /* PyGILState_STATE is an int-sized enum */
    void (*gil_release)(int);
    PyObject* (*import)(const char*);
    PyObject* (*getattr)(PyObject*, const char*);
    PyObject* (*call)(PyObject*, ...); /* PyObject_CallFunctionObjArgs, NULL-terminated */
    PyObject* (*list_new)(Py_ssize_t);
    int (*list_set)(PyObject*, Py_ssize_t, PyObject*);
    PyObject* (*list_get)(PyObject*, Py_ssize_t);
    Py_ssize_t (*list_size)(PyObject*);
    int (*list_set_slice)(PyObject*, Py_ssize_t, Py_ssize_t, PyObject*);
    PyObject* (*long_from)(long);
    long (*long_as)(PyObject*);
    PyObject* (*float_from)(double);
    double (*float_as)(PyObject*);
    int (*is_true)(PyObject*);
    int (*has_attr)(PyObject*, const char*);
    PyObject* (*err_occurred)(void);
    void (*err_fetch)(PyObject**, PyObject**, PyObject**);
    void (*err_clear)(void);
    PyObject* (*repr)(PyObject*);
    PyObject* (*encode)(PyObject*, const char*, const char*);
    char* (*bytes_as)(PyObject*);
    void (*incref)(PyObject*);
    void (*decref)(PyObject*);
    PyObject* (*type)(PyObject*);
    PyObject* none;
} P;
static int bound = 0; /* 1: every function found; -1: not (no direct calls) */

int qfmu_slave_bind(void)
{
    if (bound) return bound == 1;
#define QFMU_PY(field, name) *(void**)(&P.field) = qfmu_python_symbol(name), ok = ok && P.field != NULL
    int ok = 1;
    QFMU_PY(gil_ensure, "PyGILState_Ensure");
    QFMU_PY(gil_release, "PyGILState_Release");
    QFMU_PY(import, "PyImport_ImportModule");
    QFMU_PY(getattr, "PyObject_GetAttrString");
    QFMU_PY(call, "PyObject_CallFunctionObjArgs");
    QFMU_PY(list_new, "PyList_New");
    QFMU_PY(list_set, "PyList_SetItem");
    QFMU_PY(list_get, "PyList_GetItem");
    QFMU_PY(list_size, "PyList_Size");
    QFMU_PY(list_set_slice, "PyList_SetSlice");
    QFMU_PY(long_from, "PyLong_FromLong");
    QFMU_PY(long_as, "PyLong_AsLong");
    QFMU_PY(float_from, "PyFloat_FromDouble");
    QFMU_PY(float_as, "PyFloat_AsDouble");
    QFMU_PY(is_true, "PyObject_IsTrue");
    QFMU_PY(has_attr, "PyObject_HasAttrString");
    QFMU_PY(err_occurred, "PyErr_Occurred");
    QFMU_PY(err_fetch, "PyErr_Fetch");
    QFMU_PY(err_clear, "PyErr_Clear");
    QFMU_PY(repr, "PyObject_Repr");
    QFMU_PY(encode, "PyUnicode_AsEncodedString");
    QFMU_PY(bytes_as, "PyBytes_AsString");
    QFMU_PY(incref, "Py_IncRef");
    QFMU_PY(decref, "Py_DecRef");
    QFMU_PY(type, "PyObject_Type");
    QFMU_PY(none, "_Py_NoneStruct");
#undef QFMU_PY
    bound = ok ? 1 : -1;
    return ok;
}

typedef struct {
    unsigned int* vr; /* a copy of the last value references, and their Python list */
    size_t n;
    PyObject* list;
} vr_cache;

struct qfmu_slave {
    const qfmu_slave_names* names;
    qfmu_slave_logger log;
    void* context;
    PyObject* slave; /* our own references, all of them */
    PyObject* queue;
    PyObject* set;
    PyObject* get;
    PyObject* step;
    vr_cache vrs[2]; /* set_real's, get_real's */
};

static void clear_refs(qfmu_slave* s)
{
    PyObject** refs[] = {&s->slave, &s->queue, &s->set, &s->get, &s->step, &s->vrs[0].list, &s->vrs[1].list};
    for (size_t i = 0; i < sizeof refs / sizeof *refs; ++i) {
        if (*refs[i]) P.decref(*refs[i]);
        *refs[i] = NULL;
    }
    for (int i = 0; i < 2; ++i) {
        free(s->vrs[i].vr);
        s->vrs[i].vr = NULL;
        s->vrs[i].n = 0;
    }
}

/* The slave this thread created last, its methods and its log queue, into s (GIL held).  1, or 0
 * with s's references cleared. */
static int attach(qfmu_slave* s)
{
    clear_refs(s);
    PyObject* module = P.import("quadfmu.models.adapter");
    PyObject* take = module ? P.getattr(module, "_take_created") : NULL;
    PyObject* slave = take ? P.call(take, NULL) : NULL;
    if (module) P.decref(module);
    if (take) P.decref(take);
    if (slave == P.none) {
        P.decref(slave);
        slave = NULL;
    }
    const char* off = qfmu_getenv("QUADFMU_DIRECT_CALLS");
    if (slave && !(off && strcmp(off, "0") == 0)) {
        s->slave = slave;
        slave = NULL;
        PyObject* get_queue = P.getattr(s->slave, "_get_log_queue");
        s->queue = get_queue ? P.call(get_queue, NULL) : NULL;
        if (get_queue) P.decref(get_queue);
        s->set = P.getattr(s->slave, s->names->set_real);
        s->get = P.getattr(s->slave, s->names->get_real);
        s->step = P.getattr(s->slave, s->names->do_step);
    }
    if (slave) P.decref(slave);
    if (P.err_occurred()) P.err_clear();
    int ok = s->slave && s->queue && P.list_size(s->queue) >= 0 && s->set && s->get && s->step;
    if (P.err_occurred()) P.err_clear();
    if (!ok) clear_refs(s);
    return ok;
}

qfmu_slave* qfmu_slave_take(const qfmu_slave_names* names, qfmu_slave_logger log, void* context)
{
    if (bound != 1) return NULL;
    qfmu_slave* s = (qfmu_slave*)calloc(1, sizeof *s);
    if (!s) return NULL;
    s->names = names;
    s->log = log;
    s->context = context;
    int gil = P.gil_ensure();
    int ok = attach(s);
    P.gil_release(gil);
    if (!ok) {
        free(s);
        return NULL;
    }
    return s;
}

int qfmu_slave_retake(qfmu_slave* s)
{
    int gil = P.gil_ensure();
    int ok = attach(s);
    P.gil_release(gil);
    if (!ok) free(s);
    return ok;
}

void qfmu_slave_free(qfmu_slave* s)
{
    if (!s) return;
    int gil = P.gil_ensure();
    clear_refs(s);
    P.gil_release(gil);
    free(s);
}

/* ---- logging, as PythonFMU's clearLogBuffer ----------------------------------------------- */
/* The UTF-8 bytes of a str (a new reference, or NULL with no error left). */
static PyObject* utf8(PyObject* text)
{
    PyObject* b = text ? P.encode(text, "utf-8", NULL) : NULL;
    if (!b && P.err_occurred()) P.err_clear();
    return b;
}

/* Forward the messages the slave queued, then empty the queue (GIL held). */
static void flush_log(qfmu_slave* s)
{
    Py_ssize_t k = P.list_size(s->queue);
    if (k == 0) return;
    if (k < 0) {
        P.err_clear();
        return;
    }
    for (Py_ssize_t i = 0; i < k; ++i) {
        PyObject* m = P.list_get(s->queue, i); /* borrowed */
        PyObject* status = m ? P.getattr(m, "status") : NULL;
        PyObject* text = m ? P.getattr(m, "msg") : NULL;
        PyObject* category = m ? P.getattr(m, "category") : NULL;
        PyObject* debug = m && s->names->fmi3 ? P.getattr(m, "debug") : NULL;
        int is_debug = debug ? P.is_true(debug) > 0 : 0;
        long st = status ? P.long_as(status) : 4;
        PyObject* text8 = utf8(text);
        PyObject* cat8 = category && category != P.none ? utf8(category) : NULL;
        const char* c = cat8 ? P.bytes_as(cat8) : NULL;
        if (P.err_occurred()) P.err_clear();
        s->log(s->context, (int)st, c && c[0] ? c : NULL, text8 ? P.bytes_as(text8) : "(a message that is not text)",
               is_debug);
        PyObject* refs[] = {status, text, category, text8, cat8, debug};
        for (size_t j = 0; j < sizeof refs / sizeof *refs; ++j)
            if (refs[j]) P.decref(refs[j]);
    }
    if (P.list_set_slice(s->queue, 0, k, NULL) != 0) P.err_clear();
}

/* A fatal answer, as PythonFMU's handle_py_exception gives it, in its order: the messages the
 * slave queued, then "Fatal py exception encountered: <tag>" and the exception's repr (or
 * what, for a failure of our own).  raised: the slave's method raised, so the references
 * PythonFMU drops there are dropped too (PythonFMU releases the class, the slave and the log
 * queue there and again in fmi2FreeInstance; the adapter took one more of each before
 * raising); not when our own part failed (no memory, a result that is not a list of floats). */
static int fatal(qfmu_slave* s, const char* tag, const char* what, int raised)
{
    PyObject *type = NULL, *value = NULL, *tb = NULL;
    P.err_fetch(&type, &value, &tb); /* kept aside while the queue is read */
    flush_log(s);
    if (raised) {
        PyObject* cls = P.type(s->slave);
        if (cls) {
            P.decref(cls);
            P.decref(cls);
        }
        P.decref(s->slave);
        P.decref(s->queue);
    }
    PyObject* r = value ? P.repr(value) : NULL;
    PyObject* r8 = utf8(r);
    const char* detail = r8 ? P.bytes_as(r8) : NULL;
    if (P.err_occurred()) P.err_clear();
    size_t len = strlen(tag) + (detail ? strlen(detail) : 0) + (what ? strlen(what) : 0) + 64;
    char* text = (char*)malloc(len);
    if (text) {
        snprintf(text, len, "Fatal py exception encountered: %s\n%s", tag,
                 what ? what : detail ? detail : "unknown error");
        s->log(s->context, 4, NULL, text, 0);
        free(text);
    }
    PyObject* refs[] = {type, value, tb, r, r8};
    for (size_t j = 0; j < sizeof refs / sizeof *refs; ++j)
        if (refs[j]) P.decref(refs[j]);
    return 4;
}

/* ---- the calls ----------------------------------------------------------------------------- */
/* The Python list of vr (borrowed from the cache), or NULL with an error set. */
static PyObject* vr_list(qfmu_slave* s, int which, const unsigned int* vr, size_t n)
{
    vr_cache* c = &s->vrs[which];
    if (c->list && c->n == n && (n == 0 || memcmp(c->vr, vr, n * sizeof *vr) == 0)) return c->list;
    PyObject* list = P.list_new((Py_ssize_t)n);
    unsigned int* copy = (unsigned int*)malloc(n ? n * sizeof *vr : 1);
    if (!list || !copy) {
        if (list) P.decref(list);
        free(copy);
        return NULL;
    }
    for (size_t i = 0; i < n; ++i) {
        PyObject* x = P.long_from((long)(int)vr[i]); /* PythonFMU: Py_BuildValue("i", vr[i]) */
        if (!x || P.list_set(list, (Py_ssize_t)i, x) != 0) {
            P.decref(list);
            free(copy);
            return NULL;
        }
    }
    if (n) memcpy(copy, vr, n * sizeof *vr);
    if (c->list) P.decref(c->list);
    free(c->vr);
    c->list = list;
    c->vr = copy;
    c->n = n;
    return list;
}

int qfmu_slave_set_real(qfmu_slave* s, const unsigned int* vr, size_t n, const double* values, size_t n_values)
{
    int gil = P.gil_ensure();
    int r = 0;
    PyObject* vrs = vr_list(s, 0, vr, n);
    PyObject* vals = vrs ? P.list_new((Py_ssize_t)n_values) : NULL;
    for (size_t i = 0; vals && i < n_values; ++i) {
        PyObject* x = P.float_from(values[i]);
        if (!x || P.list_set(vals, (Py_ssize_t)i, x) != 0) {
            P.decref(vals);
            vals = NULL;
        }
    }
    if (!vals) {
        r = fatal(s, s->names->set_tag, NULL, 0);
    } else {
        PyObject* res = P.call(s->set, vrs, vals, NULL);
        P.decref(vals);
        if (!res) {
            r = fatal(s, s->names->set_tag, NULL, 1);
        } else {
            P.decref(res);
            flush_log(s);
        }
    }
    P.gil_release(gil);
    return r;
}

int qfmu_slave_get_real(qfmu_slave* s, const unsigned int* vr, size_t n, double* values, size_t n_values)
{
    int gil = P.gil_ensure();
    int r = 0;
    PyObject* vrs = vr_list(s, 1, vr, n);
    PyObject* res = vrs ? P.call(s->get, vrs, NULL) : NULL;
    if (!vrs) {
        r = fatal(s, s->names->get_tag, NULL, 0);
    } else if (!res) {
        r = fatal(s, s->names->get_tag, NULL, 1);
    } else {
        Py_ssize_t k = P.list_size(res);
        if (k < (Py_ssize_t)n_values) {
            if (P.err_occurred()) P.err_clear();
            r = fatal(s, s->names->get_tag, "the slave's values are not a list of one float per value asked for", 0);
        }
        for (size_t i = 0; r == 0 && i < n_values; ++i) {
            double x = P.float_as(P.list_get(res, (Py_ssize_t)i));
            if (x == -1.0 && P.err_occurred()) {
                P.err_clear();
                r = fatal(s, s->names->get_tag, "a value the slave answered is not a float", 0);
            }
            values[i] = x;
        }
        P.decref(res);
        if (r == 0) flush_log(s);
    }
    P.gil_release(gil);
    return r;
}

int qfmu_slave_do_step(qfmu_slave* s, double t, double h, int* terminate)
{
    int gil = P.gil_ensure();
    int r;
    PyObject* pt = P.float_from(t);
    PyObject* ph = pt ? P.float_from(h) : NULL;
    PyObject* res = ph ? P.call(s->step, pt, ph, NULL) : NULL;
    if (pt) P.decref(pt);
    if (ph) P.decref(ph);
    if (!ph) {
        r = fatal(s, s->names->step_tag, NULL, 0);
    } else if (!res) {
        r = fatal(s, s->names->step_tag, NULL, 1);
    } else if (s->names->fmi3) {
        /* pythonfmu3: the result's status if it has one, else its truth; terminateSimulation */
        r = 0;
        if (P.has_attr(res, "status")) {
            PyObject* st = P.getattr(res, "status");
            if (st) {
                r = (int)P.long_as(st);
                P.decref(st);
            }
        } else if (!P.is_true(res)) {
            r = 2;
        }
        if (P.has_attr(res, "terminateSimulation")) {
            PyObject* ts = P.getattr(res, "terminateSimulation");
            if (ts) {
                *terminate = P.is_true(ts) != 0;
                P.decref(ts);
            }
        }
        if (P.err_occurred()) P.err_clear();
        P.decref(res);
        flush_log(s);
    } else {
        int ok = P.is_true(res); /* PythonFMU: static_cast<bool>(PyObject_IsTrue(f)), -1 is true */
        if (ok < 0) P.err_clear();
        P.decref(res);
        flush_log(s);
        r = ok ? 0 : 2;
    }
    P.gil_release(gil);
    return r;
}
