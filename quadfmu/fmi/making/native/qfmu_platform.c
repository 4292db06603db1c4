/*
 * qfmu_platform.c -- the operating-system calls of the native loader (qfmu_platform.h).
 *
 * POSIX (Linux, macOS) below; win32 in qfmu_platform_win32.c, included here under #ifdef _WIN32;
 * macOS's Python locations in qfmu_platform_macos.c, included under __APPLE__.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef _WIN32
#define _GNU_SOURCE
#endif
#include "qfmu_platform.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include "qfmu_platform_win32.c" /* LoadLibrary, GetProcAddress, the registry, ... */
#else
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <pthread.h>
#include <sched.h>
#include <pwd.h>
#include <sys/stat.h>
#include <unistd.h>

void* qfmu_lib_open(const char* path, int global)
{
    return dlopen(path, RTLD_NOW | (global ? RTLD_GLOBAL : RTLD_LOCAL));
}

void* qfmu_lib_open_loaded(const char* path, int global)
{
    return dlopen(path, RTLD_NOW | RTLD_NOLOAD | (global ? RTLD_GLOBAL : RTLD_LOCAL));
}

void qfmu_lib_close(void* lib)
{
    if (lib) dlclose(lib);
}

void* qfmu_lib_symbol(void* lib, const char* name)
{
    if (lib == NULL) return NULL;
    return dlsym(lib == QFMU_PROCESS_SCOPE ? RTLD_DEFAULT : lib, name);
}

const char* qfmu_lib_error(void)
{
    const char* e = dlerror();
    return e ? e : "dlopen failed";
}

int qfmu_lib_path_of(const void* addr, int resolve, char* out, size_t size)
{
    Dl_info dli;
    if (dladdr(addr, &dli) == 0 || dli.dli_fname == NULL || dli.dli_fname[0] == '\0') return 0;
    char resolved[PATH_MAX];
    const char* path = resolve && realpath(dli.dli_fname, resolved) ? resolved : dli.dli_fname;
    if (strlen(path) + 1 > size) return 0;
    memcpy(out, path, strlen(path) + 1);
    return 1;
}

int qfmu_is_file(const char* path)
{
    struct stat st;
    return path && path[0] != '\0' && stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

int qfmu_is_dir(const char* path)
{
    struct stat st;
    return path && path[0] != '\0' && stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

int qfmu_same_file(const char* a, const char* b)
{
    struct stat sa, sb;
    return a && b && stat(a, &sa) == 0 && stat(b, &sb) == 0 && sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

int qfmu_path_entry(int i, char* out, size_t size)
{
    const char* p = getenv("PATH");
    if (!p) return 0;
    for (int k = 0; k < i; ++k) {
        p = strchr(p, ':');
        if (!p) return 0;
        ++p;
    }
    const char* end = strchr(p, ':');
    size_t n = end ? (size_t)(end - p) : strlen(p);
    if (n + 1 > size) n = size - 1;
    memcpy(out, p, n);
    out[n] = '\0';
    return 1;
}

int qfmu_real_path(const char* path, char* out, size_t size)
{
    char resolved[PATH_MAX];
    if (!realpath(path, resolved) || strlen(resolved) + 1 > size) return 0;
    memcpy(out, resolved, strlen(resolved) + 1);
    return 1;
}

FILE* qfmu_fopen(const char* path, const char* mode) { return fopen(path, mode); }

const char* qfmu_getenv(const char* name) { return getenv(name); }
int qfmu_setenv(const char* name, const char* value) { return setenv(name, value, 1); }
int qfmu_unsetenv(const char* name) { return unsetenv(name); }

/* a lock, for the loader's locks (below) */
typedef pthread_mutex_t qfmu_mutex;
#define QFMU_MUTEX_INIT PTHREAD_MUTEX_INITIALIZER
#define qfmu_mutex_acquire pthread_mutex_lock
#define qfmu_mutex_release pthread_mutex_unlock
#ifdef __APPLE__
#include "qfmu_platform_macos.c" /* where macOS keeps its Pythons */
#endif
#endif

/* ---- every platform ------------------------------------------------------------------ */
/* The loader's two locks, over the platform's lock (qfmu_mutex): its one-time work, and the
 * instance registry's look-ups and updates (registry.h). */
static qfmu_mutex qfmu_once_mutex = QFMU_MUTEX_INIT, qfmu_reg_mutex = QFMU_MUTEX_INIT;
void qfmu_lock(void) { qfmu_mutex_acquire(&qfmu_once_mutex); }
void qfmu_unlock(void) { qfmu_mutex_release(&qfmu_once_mutex); }
void qfmu_registry_lock(void) { qfmu_mutex_acquire(&qfmu_reg_mutex); }
void qfmu_registry_unlock(void) { qfmu_mutex_release(&qfmu_reg_mutex); }

int qfmu_own_directory(char* out, size_t size)
{
    if (!qfmu_lib_path_of((const void*)&qfmu_own_directory, 1, out, size)) return 0;
    char* slash = strrchr(out, QFMU_SEP);
    if (slash == NULL) return 0;
    *slash = '\0';
    return 1;
}

/* ---- per-thread slots, yielding ------------------------------------------------------ */
#ifndef _WIN32
static pthread_key_t qfmu_slot_key;
static pthread_once_t qfmu_slot_once = PTHREAD_ONCE_INIT;
static void (*qfmu_slot_exit)(void*);
static int qfmu_slot_ok = 0;

static void qfmu_slot_destructor(void* value)
{
    if (value && qfmu_slot_exit) qfmu_slot_exit(value);
}

static void qfmu_slot_make(void) { qfmu_slot_ok = pthread_key_create(&qfmu_slot_key, qfmu_slot_destructor) == 0; }

int qfmu_thread_slot_set(void (*at_thread_exit)(void*), void* value)
{
    qfmu_slot_exit = at_thread_exit;
    pthread_once(&qfmu_slot_once, qfmu_slot_make);
    return qfmu_slot_ok && pthread_setspecific(qfmu_slot_key, value) == 0;
}

void* qfmu_thread_slot_get(void)
{
    pthread_once(&qfmu_slot_once, qfmu_slot_make);
    return qfmu_slot_ok ? pthread_getspecific(qfmu_slot_key) : NULL;
}

void qfmu_yield(void) { sched_yield(); }

unsigned long qfmu_thread_id(void) { return (unsigned long)pthread_self(); }

void qfmu_pin_self(void)
{
    Dl_info dli;
    if (dladdr((void*)qfmu_pin_self, &dli) && dli.dli_fname) dlopen(dli.dli_fname, RTLD_NOW | RTLD_NODELETE);
}
#endif
