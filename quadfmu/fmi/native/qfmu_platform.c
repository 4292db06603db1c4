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

int qfmu_own_directory(char* out, size_t size)
{
    if (!qfmu_lib_path_of((const void*)&qfmu_own_directory, 1, out, size)) return 0;
    char* slash = strrchr(out, '/');
    if (slash == NULL) return 0;
    *slash = '\0';
    return 1;
}

int qfmu_mkdir(const char* path)
{
    return mkdir(path, 0755) == 0 || (errno == EEXIST && qfmu_is_dir(path));
}

int qfmu_copy_file(const char* from, const char* to)
{
    int in = open(from, O_RDONLY | O_CLOEXEC);
    if (in < 0) return 0;
    struct stat st;
    if (fstat(in, &st) != 0) {
        close(in);
        return 0;
    }
    int out = open(to, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, st.st_mode & 0777);
    if (out < 0) {
        close(in);
        return 0;
    }
    char buf[1 << 16];
    ssize_t n;
    int ok = 1;
    while (ok && (n = read(in, buf, sizeof buf)) != 0) {
        if (n < 0) {
            if (errno == EINTR) continue;
            ok = 0;
            break;
        }
        for (ssize_t done = 0; done < n;) {
            ssize_t w = write(out, buf + done, (size_t)(n - done));
            if (w < 0 && errno == EINTR) continue;
            if (w <= 0) {
                ok = 0;
                break;
            }
            done += w;
        }
    }
    close(in);
    if (close(out) != 0) ok = 0;
    return ok;
}

int qfmu_rename(const char* from, const char* to) { return rename(from, to) == 0; }
int qfmu_remove_file(const char* path) { return unlink(path) == 0; }
int qfmu_remove_dir(const char* path) { return rmdir(path) == 0; }

int qfmu_cache_directory(char* out, size_t size)
{
    const char* xdg = getenv("XDG_CACHE_HOME");
    if (xdg && xdg[0] == '/') return snprintf(out, size, "%s", xdg) < (int)size;
    const char* home = getenv("HOME");
    if (!(home && home[0] == '/')) {
        struct passwd* pw = getpwuid(getuid());
        home = pw && pw->pw_dir && pw->pw_dir[0] == '/' ? pw->pw_dir : NULL;
    }
    if (home && qfmu_is_dir(home) && access(home, W_OK) == 0)
        return snprintf(out, size, "%s/.cache", home) < (int)size;
    const char* tmp = getenv("TMPDIR");
    return snprintf(out, size, "%s", tmp && tmp[0] == '/' ? tmp : "/tmp") < (int)size;
}

unsigned long qfmu_process_id(void) { return (unsigned long)getpid(); }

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

static pthread_mutex_t qfmu_mutex = PTHREAD_MUTEX_INITIALIZER;
void qfmu_lock(void) { pthread_mutex_lock(&qfmu_mutex); }
void qfmu_unlock(void) { pthread_mutex_unlock(&qfmu_mutex); }
static pthread_mutex_t qfmu_reg_mutex = PTHREAD_MUTEX_INITIALIZER;
void qfmu_registry_lock(void) { pthread_mutex_lock(&qfmu_reg_mutex); }
void qfmu_registry_unlock(void) { pthread_mutex_unlock(&qfmu_reg_mutex); }
#ifdef __APPLE__
#include "qfmu_platform_macos.c" /* where macOS keeps its Pythons */
#endif
#endif

/* ---- at exit: PythonFMU's PyState released before its static destructor ------------------ */
/* PythonFMU 0.7.0 (and pythonfmu3 0.3.4) keep their PyState in a namespace-scope shared_ptr
 * and reset it again from a destructor function (onLibraryUnload).  At exit the C++ static
 * destructors run first (__cxa_atexit), then the libraries' destructor functions (_dl_fini): the
 * second reset releases the shared_ptr's control block again, in freed memory (valgrind: an
 * invalid read in finalizePythonInterpreter), and glibc aborts in a later free ("corrupted
 * double-linked list").  A handler registered with atexit after that library was loaded runs
 * before its static destructors (in reverse order of registration), so the state is released
 * once, while everything is alive, and both later resets find it empty.  The release calls no
 * Python (the PyState's thread owns Python only when it started it, which never happens
 * behind this loader: Python is running before PythonFMU's first call). */
static void (*exit_finalize)(void);

static void finalize_at_exit(void)
{
    if (exit_finalize) exit_finalize();
}

void qfmu_finalize_at_exit(void (*finalize)(void))
{
    if (!finalize || exit_finalize) return;
    exit_finalize = finalize;
    atexit(finalize_at_exit);
}
