/*
 * registry.h -- the native loader's registry of live instances and their FMU states, under the
 * registry lock (qfmu_platform.h): what both front ends check every call against (instances.h
 * for FMI 2.0, pyfmu_loader3.c for FMI 3.0).  Nothing here knows FMI's types.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef QFMU_REGISTRY_H
#define QFMU_REGISTRY_H

#include "qfmu_platform.h"
#include <stdlib.h>

/* ---- the registry ------------------------------------------------------------------------ */
typedef struct {
    void* p;     /* a component, or a state */
    void* owner; /* NULL for a component; its component for a state */
    void* data;  /* a component's: the front end's record of it (qfmu_reg_set_data) */
} qfmu_entry;

static qfmu_entry* qfmu_reg = NULL;
static size_t qfmu_reg_n = 0, qfmu_reg_cap = 0;

static long qfmu_reg_find(void* p, void* owner)
{
    for (size_t i = 0; i < qfmu_reg_n; ++i)
        if (qfmu_reg[i].p == p && qfmu_reg[i].owner == owner) return (long)i;
    return -1;
}

static int qfmu_reg_add(void* p, void* owner)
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
        if (ok) qfmu_reg[qfmu_reg_n++] = (qfmu_entry){p, owner, NULL};
    }
    qfmu_registry_unlock();
    return ok;
}

/* Removes (p, owner); 1 if it was there.  Removing a component removes its states too. */
static int qfmu_reg_remove(void* p, void* owner)
{
    qfmu_registry_lock();
    long i = qfmu_reg_find(p, owner);
    if (i >= 0) qfmu_reg[i] = qfmu_reg[--qfmu_reg_n];
    if (i >= 0 && owner == NULL) {
        for (size_t j = 0; j < qfmu_reg_n;) {
            if (qfmu_reg[j].owner == p) qfmu_reg[j] = qfmu_reg[--qfmu_reg_n];
            else ++j;
        }
    }
    qfmu_registry_unlock();
    return i >= 0;
}

static int qfmu_reg_has(void* p, void* owner)
{
    qfmu_registry_lock();
    int found = p != NULL && qfmu_reg_find(p, owner) >= 0;
    qfmu_registry_unlock();
    return found;
}

/* A live component's record (*data, NULL if none was set); 0 if c is not live. */
static int qfmu_reg_get(void* c, void** data)
{
    qfmu_registry_lock();
    long i = c != NULL ? qfmu_reg_find(c, NULL) : -1;
    *data = i >= 0 ? qfmu_reg[i].data : NULL;
    qfmu_registry_unlock();
    return i >= 0;
}

static void qfmu_reg_set_data(void* c, void* data)
{
    qfmu_registry_lock();
    long i = qfmu_reg_find(c, NULL);
    if (i >= 0) qfmu_reg[i].data = data;
    qfmu_registry_unlock();
}

#define QFMU_LIVE(c) qfmu_reg_has((c), NULL)
#define QFMU_STATE(c, s) qfmu_reg_has((s), (c))
#define QFMU_ARRAY(a, n) ((n) == 0 || (a) != NULL) /* an array a call reads or writes n values of */

#endif
