/*
 * pystart.c -- finding and starting Python in a host process (pystart.h), FMI-free.
 *
 * Any CPython from 3.8 on: the FMUs run standard-library code only and PythonFMU's binary uses
 * the limited API, so the loader needs no struct layout of the library it starts, except for
 * the one version whose headers it was compiled with (QFMU_PYTHON_VERSION, with
 * QFMU_HAVE_PYTHON_H), which it starts through PyConfig.  Any other version is started with
 * Py_InitializeEx(0) after its standard library was found beside it.
 *
 * What the FMU was built with is read at run time from <fmu>/resources/python-runtime/
 * python.cfg (written by quadfmu/fmi/making/standalone.py), so that no path of the build machine is
 * compiled in: version, and where the building interpreter was (libpython, home,
 * executable); for a standalone FMU also the bundled interpreter (bundle, digest, its files).
 *
 * The search, on the first call (each step logged in the trace; the first usable one wins):
 *   1. Python in the process's global scope: the host's own (FMPy, libcosimpy, a static
 *      python3), a preloaded libpython, or one that an earlier FMU brought in.  Running: used as
 *      it is, nothing touched.  Not running (a preloaded library): started as in 4.
 *   2. the interpreter bundled in the FMU (standalone FMUs): copied once into a content-
 *      addressed per-user cache folder (<user cache>/quadfmu/python-<version>-<digest>/, so that
 *      it outlives the FMU's folder and is shared by every FMU with the same bundle; each file
 *      checked against its digest, else a private temporary folder: cache.c), opened from
 *      there and started isolated (PyConfig_InitIsolatedConfig: PYTHONHOME, PYTHONPATH and the
 *      user site are ignored; no site; home = the cache folder);
 *   3. the building interpreter's library (absolute path from python.cfg), started with
 *      home = its sys.base_prefix unless PYTHONHOME is set;
 *   4. libpython3.{13..8}.so.1.0: by soname, then in the distribution's library folders, then
 *      in <prefix>/lib of every python3* found on PATH.  Started with its own default home.
 * On Windows and macOS: 1, then the places each system keeps its Pythons (find_and_start
 * below; qfmu_platform_win32.c, qfmu_platform_macos.c).
 * A library is opened into the global scope (Python's own extension modules need its symbols
 * globally); one already mapped privately is promoted.  A library that is not used is closed.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef _WIN32
#define _GNU_SOURCE /* Python.h wants POSIX types (struct timespec) under -std=c99 */
#endif
#include "pystart.h"
#include "cache.h"
#include "qfmu_platform.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <wchar.h>

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wformat-truncation" /* messages and paths are cut at their buffers */
#endif

#ifdef QFMU_HAVE_PYTHON_H
/* Only for the layout of PyConfig/PyStatus: every Py* function is called through a look-up. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#endif

#ifndef QFMU_PYTHON_VERSION
#define QFMU_PYTHON_VERSION "3" /* the headers' X.Y, with QFMU_HAVE_PYTHON_H */
#endif
#define QFMU_MIN_MINOR 8
#define QFMU_MAX_MINOR 13
#define QFMU_CONFIG "python-runtime/python.cfg"

static int started = 0;            /* 0: not tried, 1: running, -1: failed (message in failure) */
static void* python_lib = NULL;     /* the library in use: its handle, or QFMU_PROCESS_SCOPE */
static char failure[8192];
static char info[2 * QFMU_PATH_MAX + 64]; /* what was used, for a debug message */
static char trace[8192];           /* every candidate and what became of it */
static char why[1024];             /* why the current candidate failed */

static struct {
    char version[16], libpython[QFMU_PATH_MAX], home[QFMU_PATH_MAX], executable[QFMU_PATH_MAX];
    char bundle[QFMU_PATH_MAX], digest[80], folder[QFMU_PATH_MAX];
    char files[64][QFMU_CACHE_ENTRY];
    int nfiles, found;
} cfg;

#define note_why(...) snprintf(why, sizeof why, __VA_ARGS__) /* a printf format and its values */

static void add_trace(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
static void add_trace(const char* fmt, ...)
{
    size_t used = strlen(trace);
    if (used + 8 >= sizeof trace) return;
    if (used) {
        memcpy(trace + used, "; ", 3);
        used += 2;
    }
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(trace + used, sizeof trace - used, fmt, ap);
    va_end(ap);
}

static void copy_out(char* err, size_t n, const char* msg)
{
    if (err && n) snprintf(err, n, "%s", msg);
}

/* The search's end when no Python is usable (started -1): the failure says what this FMU needs
 * (a printf format and its values), every candidate tried and why not (the trace), and what to
 * do (advice; each system's ends with the same last resort, QFMU_LAST_RESORT). */
#define QFMU_LAST_RESORT "run the FMU in a Python-based importer such as FMPy"
static void none_usable(const char* advice, const char* needs, ...) __attribute__((format(printf, 2, 3)));
static void none_usable(const char* advice, const char* needs, ...)
{
    char what[512];
    va_list ap;
    va_start(ap, needs);
    vsnprintf(what, sizeof what, needs, ap);
    va_end(ap);
    snprintf(failure, sizeof failure, "no usable Python found: this FMU needs %s. Tried: %s. %s", what, trace, advice);
    started = -1;
}

/* ---- python.cfg -------------------------------------------------------------------------- */
static void read_config(void)
{
    char dir[QFMU_PATH_MAX], path[QFMU_PATH_MAX + 64];
    if (!qfmu_own_directory(dir, sizeof dir)) return;
    /* <fmu>/binaries/<platform>/ -> <fmu>/resources/ */
    for (int up = 0; up < 2; ++up) {
        char* slash = strrchr(dir, QFMU_SEP);
        if (slash) *slash = '\0';
    }
    snprintf(cfg.folder, sizeof cfg.folder, "%s%cresources%cpython-runtime", dir, QFMU_SEP, QFMU_SEP);
    snprintf(path, sizeof path, "%s%cresources%c%s", dir, QFMU_SEP, QFMU_SEP, QFMU_CONFIG);
    FILE* f = qfmu_fopen(path, "r");
    if (!f) return;
    cfg.found = 1;
    char line[QFMU_PATH_MAX + 32];
    while (fgets(line, sizeof line, f)) {
        line[strcspn(line, "\r\n")] = '\0';
        char* eq = strchr(line, '=');
        if (line[0] == '#' || !eq) continue;
        *eq = '\0';
        const char* v = eq + 1;
#define QFMU_KEY(name) else if (strcmp(line, #name) == 0) snprintf(cfg.name, sizeof cfg.name, "%s", v);
        if (0) {}
        QFMU_KEY(version) QFMU_KEY(libpython) QFMU_KEY(home) QFMU_KEY(executable) QFMU_KEY(bundle)
        QFMU_KEY(digest)
        else if (strcmp(line, "file") == 0 && cfg.nfiles < 64)
            snprintf(cfg.files[cfg.nfiles++], sizeof cfg.files[0], "%s", v);
#undef QFMU_KEY
    }
    fclose(f);
}

/* ---- versions ---------------------------------------------------------------------------- */
static int version_of(void* py, int* major, int* minor, const char** text)
{
    static char whole[512]; /* the whole version string, on one line (older ones hold a newline) */
    const char* (*version)(void) = (const char* (*)(void))qfmu_lib_symbol(py, "Py_GetVersion");
    snprintf(whole, sizeof whole, "%s", version ? version() : "");
    for (char* p = whole; *p; ++p)
        if (*p == '\n' || *p == '\r') *p = ' ';
    *text = whole;
    return version && sscanf(whole, "%d.%d", major, minor) == 2;
}

static int is_headers_version(int major, int minor)
{
#ifdef QFMU_HAVE_PYTHON_H
    char v[16];
    snprintf(v, sizeof v, "%d.%d", major, minor);
    return strcmp(v, QFMU_PYTHON_VERSION) == 0;
#else
    (void)major;
    (void)minor;
    return 0;
#endif
}

/* ---- starting ---------------------------------------------------------------------------- */
enum { START_DEFAULT, START_HOME, START_ISOLATED };

#ifdef QFMU_HAVE_PYTHON_H
/* Through PyConfig: only for the headers' own version (checked by the caller). */
static int start_with_config(void* py, int how, const char* home, const char* executable)
{
    void (*init_python)(PyConfig*) = (void (*)(PyConfig*))qfmu_lib_symbol(py, "PyConfig_InitPythonConfig");
    void (*init_isolated)(PyConfig*) = (void (*)(PyConfig*))qfmu_lib_symbol(py, "PyConfig_InitIsolatedConfig");
    PyStatus (*set_string)(PyConfig*, wchar_t**, const char*) =
        (PyStatus(*)(PyConfig*, wchar_t**, const char*))qfmu_lib_symbol(py, "PyConfig_SetBytesString");
    PyStatus (*init_from)(const PyConfig*) =
        (PyStatus(*)(const PyConfig*))qfmu_lib_symbol(py, "Py_InitializeFromConfig");
    void (*clear)(PyConfig*) = (void (*)(PyConfig*))qfmu_lib_symbol(py, "PyConfig_Clear");
    int (*exception)(PyStatus) = (int (*)(PyStatus))qfmu_lib_symbol(py, "PyStatus_Exception");
    if (!init_python || !init_isolated || !set_string || !init_from || !clear || !exception) {
        note_why("it lacks the PyConfig API");
        return 0;
    }
    PyConfig config;
    (how == START_ISOLATED ? init_isolated : init_python)(&config);
    config.install_signal_handlers = 0; /* the host owns SIGINT */
    if (how == START_ISOLATED) {
        config.site_import = 0;        /* nothing outside the bundle */
        config.user_site_directory = 0;
        config.use_environment = 0;
    }
    PyStatus st = {0};
    if (home && home[0]) st = set_string(&config, &config.home, home);
    if (!exception(st) && executable && executable[0] && qfmu_is_file(executable))
        st = set_string(&config, &config.executable, executable);
    if (!exception(st)) st = init_from(&config);
    clear(&config);
    if (exception(st)) {
        note_why("it could not start: %s%s%s", st.func ? st.func : "", st.func ? ": " : "",
                 st.err_msg ? st.err_msg : "unknown error");
        return 0;
    }
    return 1;
}
#endif

#ifndef _WIN32 /* Linux's layout; Windows: start_plain */
/* <prefix> of a library in <prefix>/lib/ or <prefix>/lib/<multiarch>/ (or <prefix>/lib64/). */
static int prefix_of(const char* lib, char* out, size_t size)
{
#ifdef __APPLE__
    if (qfmu_mac_framework_prefix(lib, out, size)) return 1; /* .../Versions/3.X/Python */
#endif
    char real[QFMU_PATH_MAX];
    if (!qfmu_real_path(lib, real, sizeof real)) snprintf(real, sizeof real, "%s", lib);
    char* slash = strrchr(real, QFMU_SEP);
    if (!slash) return 0;
    *slash = '\0'; /* the library's folder */
    for (int up = 0; up < 2; ++up) {
        slash = strrchr(real, QFMU_SEP);
        if (!slash) return 0;
        if (strcmp(slash + 1, "lib") == 0 || strcmp(slash + 1, "lib64") == 0) {
            *slash = '\0';
            snprintf(out, size, "%s", real[0] ? real : "/");
            return 1;
        }
        *slash = '\0';
    }
    return 0;
}

#endif

/* Any version >= 3.8: Py_InitializeEx(0), its standard library checked first (a Python that
 * cannot find it would abort the process), at PYTHONHOME if set, else beside the library. */
static int start_plain(void* py, const char* where, int major, int minor)
{
    void (*init_ex)(int) = (void (*)(int))qfmu_lib_symbol(py, "Py_InitializeEx");
    if (!init_ex) {
        note_why("it has no Py_InitializeEx");
        return 0;
    }
    const char* user_home = qfmu_getenv("PYTHONHOME");
    char prefix[QFMU_PATH_MAX], landmark[QFMU_PATH_MAX + 64];
#ifdef _WIN32
    /* Windows: <prefix>\python3X.dll, <prefix>\Lib\os.py (the embeddable package: python3X.zip) */
    if (user_home && user_home[0]) {
        snprintf(prefix, sizeof prefix, "%s", user_home);
    } else {
        snprintf(prefix, sizeof prefix, "%s", where);
        char* slash = strrchr(prefix, QFMU_SEP);
        if (slash) *slash = '\0';
    }
    snprintf(landmark, sizeof landmark, "%s\\Lib\\os.py", prefix);
    char zip[QFMU_PATH_MAX + 64];
    snprintf(zip, sizeof zip, "%s\\python%d%d.zip", prefix, major, minor);
#else
    if (user_home && user_home[0]) {
        snprintf(prefix, sizeof prefix, "%s", user_home);
        char* colon = strchr(prefix, ':'); /* PYTHONHOME=prefix:exec_prefix */
        if (colon) *colon = '\0';
    } else if (!prefix_of(where, prefix, sizeof prefix)) {
        note_why("its folder is not <prefix>/lib, so its standard library cannot be found");
        return 0;
    }
    snprintf(landmark, sizeof landmark, "%s/lib/python%d.%d/os.py", prefix, major, minor);
    char zip[QFMU_PATH_MAX + 64];
    snprintf(zip, sizeof zip, "%s/lib/python%d%d.zip", prefix, major, minor);
#endif
    if (!qfmu_is_file(landmark) && !qfmu_is_file(zip)) {
        note_why("its standard library is missing: %s not found%s", landmark,
                 user_home ? " (PYTHONHOME is set)" : "");
        return 0;
    }
    int set_env = !(user_home && user_home[0]);
    if (set_env) qfmu_setenv("PYTHONHOME", prefix); /* only while it starts */
    init_ex(0);                                     /* 0: no signal handlers, the host owns SIGINT */
    if (set_env) qfmu_unsetenv("PYTHONHOME");
    return 1;
}

/* Start the library py (found at where) if nobody has; 1 on success, else why says why. */
static int start(void* py, const char* where, int how, const char* home)
{
    int (*is_init)(void) = (int (*)(void))qfmu_lib_symbol(py, "Py_IsInitialized");
    void* (*save_thread)(void) = (void* (*)(void))qfmu_lib_symbol(py, "PyEval_SaveThread");
    if (!is_init || !save_thread) {
        note_why("it has no Py_IsInitialized/PyEval_SaveThread: not a CPython library");
        return 0;
    }
    int major = 0, minor = 0;
    const char* text;
    if (!version_of(py, &major, &minor, &text)) {
        note_why("it has no readable Py_GetVersion");
        return 0;
    }
    /* the same floor for a Python running already (the host's) as for one started here */
    if (major != 3 || minor < QFMU_MIN_MINOR) {
        note_why("it is Python %s; CPython 3.%d or later is needed", text, QFMU_MIN_MINOR);
        return 0;
    }
    if (is_init()) {
        snprintf(info, sizeof info, "Python %d.%d already running in this process (%s)", major, minor, where);
        python_lib = py;
        return 1;
    }
    char xy[16];
    snprintf(xy, sizeof xy, "%d.%d", major, minor);
    if (how != START_DEFAULT && strcmp(xy, cfg.version) != 0) {
        note_why("it is Python %s, not the %s the FMU was built with", text, cfg.version);
        return 0;
    }
    int ok;
    if (is_headers_version(major, minor)) {
#ifdef QFMU_HAVE_PYTHON_H
        ok = start_with_config(py, how, home, how == START_HOME ? cfg.executable : NULL);
#else
        ok = 0;
#endif
    } else if (how == START_ISOLATED) {
        note_why("the loader was compiled without the headers of Python %s, needed to isolate it", text);
        ok = 0;
    } else {
        ok = start_plain(py, where, major, minor);
    }
    if (!ok) return 0;
    save_thread(); /* release the GIL: PythonFMU takes it with PyGILState_Ensure */
    python_lib = py;
    snprintf(info, sizeof info, "Python %.*s started from %s, home %s", (int)strcspn(text, " "), text, where,
             how == START_DEFAULT || !home || !home[0] ? "(its default)" : home);
    return 1;
}

/* Start the library handle py, opened from path (opened: by us, so closed if not used). */
static int try_handle(void* py, int opened, const char* path, const char* label, int how, const char* home)
{
    char where[QFMU_PATH_MAX];
    void* sym = qfmu_lib_symbol(py, "Py_IsInitialized");
    if (!(sym && qfmu_lib_path_of(sym, 0, where, sizeof where))) snprintf(where, sizeof where, "%s", path);
    if (start(py, where, how, home)) {
        add_trace("%s (used)", label);
        return 1;
    }
    add_trace("%s (%s)", label, why);
    if (opened) qfmu_lib_close(py);
    return 0;
}

/* Open the library at path (a path or a soname) globally and start it. */
static int try_library(const char* path, const char* label, int how, const char* home)
{
    void* py = qfmu_lib_open_loaded(path, 1); /* mapped privately already? make it global */
    if (py) return try_handle(py, 0, path, label, how, home);
    py = qfmu_lib_open(path, 1);
    if (!py) {
        add_trace("%s (%s)", label, qfmu_lib_error());
        return 0;
    }
    return try_handle(py, 1, path, label, how, home);
}

#if !defined(_WIN32) && !defined(__APPLE__) /* Linux: the bundle and the system's libraries
                                            (Windows, macOS: their candidates) */
/* ---- the bundled interpreter, through the cache (cache.c) ------------------------------ */
static int try_bundled(void)
{
    if (!cfg.bundle[0]) {
        add_trace("the bundled interpreter (none: the FMU was built without one)");
        return 0;
    }
    char dir[QFMU_PATH_MAX], lib[QFMU_PATH_MAX + 300], label[QFMU_PATH_MAX + 400], note[4096];
    if (!qfmu_bundle_folder(cfg.folder, cfg.version, cfg.digest, cfg.files, cfg.nfiles, dir, sizeof dir, note,
                            sizeof note, why, sizeof why)) {
        add_trace("the bundled interpreter (%s)", why);
        return 0;
    }
    snprintf(lib, sizeof lib, "%s%c%s", dir, QFMU_SEP, cfg.bundle);
    snprintf(label, sizeof label, "the bundled interpreter %s", lib);
    if (!try_library(lib, label, START_ISOLATED, dir)) return 0;
    if (note[0]) { /* what the cache repaired, or why it was not used: on the one info line */
        size_t used = strlen(info);
        snprintf(info + used, sizeof info - used, "; %s", note);
    }
    return 1;
}

/* ---- the system's ------------------------------------------------------------------------ */
static const char* const LIBRARY_DIRS[] = {
    "/usr/lib/x86_64-linux-gnu", "/lib/x86_64-linux-gnu", "/usr/lib64", "/lib64", "/usr/lib", "/lib",
    "/usr/local/lib", "/usr/local/lib64",
};

static int try_version(int minor)
{
    char soname[64], label[QFMU_PATH_MAX + 128];
    snprintf(soname, sizeof soname, "libpython3.%d.so.1.0", minor);
    snprintf(label, sizeof label, "%s by soname", soname);
    char by_name_error[512];
    void* h = qfmu_lib_open_loaded(soname, 1);
    if (h) return try_handle(h, 0, soname, label, START_DEFAULT, NULL);
    h = qfmu_lib_open(soname, 1);
    if (h) return try_handle(h, 1, soname, label, START_DEFAULT, NULL);
    snprintf(by_name_error, sizeof by_name_error, "%s", qfmu_lib_error());
    char path[QFMU_PATH_MAX + 64], looked[2048] = "";
    for (size_t i = 0; i < sizeof LIBRARY_DIRS / sizeof LIBRARY_DIRS[0]; ++i) {
        snprintf(path, sizeof path, "%s/%s", LIBRARY_DIRS[i], soname);
        if (qfmu_is_file(path)) {
            snprintf(label, sizeof label, "%s", path);
            if (try_library(path, label, START_DEFAULT, NULL)) return 1;
        }
    }
    /* the prefix of every python3 / python3.N on PATH */
    char entry[QFMU_PATH_MAX];
    int on_path = 0;
    for (int i = 0; qfmu_path_entry(i, entry, sizeof entry); ++i) {
        char exe[QFMU_PATH_MAX + 32], real[QFMU_PATH_MAX], prefix[QFMU_PATH_MAX];
        snprintf(exe, sizeof exe, "%s/python3.%d", entry, minor);
        if (!qfmu_is_file(exe)) snprintf(exe, sizeof exe, "%s/python3", entry);
        if (!qfmu_is_file(exe) || !qfmu_real_path(exe, real, sizeof real)) continue;
        char* slash = strrchr(real, '/');
        if (!slash) continue;
        *slash = '\0';
        slash = strrchr(real, '/');
        if (!slash) continue;
        *slash = '\0';
        snprintf(prefix, sizeof prefix, "%s", real[0] ? real : "");
        snprintf(path, sizeof path, "%s/lib/%s", prefix, soname);
        if (!qfmu_is_file(path)) continue;
        on_path = 1;
        snprintf(label, sizeof label, "%s (beside %s)", path, exe);
        if (try_library(path, label, START_DEFAULT, NULL)) return 1;
    }
    size_t n = 0;
    for (size_t i = 0; i < sizeof LIBRARY_DIRS / sizeof LIBRARY_DIRS[0]; ++i)
        n += (size_t)snprintf(looked + n, n < sizeof looked ? sizeof looked - n : 0, "%s%s", i ? ", " : "",
                              LIBRARY_DIRS[i]);
    add_trace("%s (not found: by soname %s; not in %s%s)", soname, by_name_error, looked,
              on_path ? "" : "; nor in the prefix of a python3 on PATH");
    return 0;
}

#endif

/* ---- finding Python, once ---------------------------------------------------------------- */
#if defined(_WIN32) || defined(__APPLE__)
/* Step 1 on Windows and macOS: the process's own Python, used as it is if running.  Sets started
 * (1 or -1) and returns 1 when the process has one, else traces that it has none and returns 0.
 * A Python the process has but that cannot be used stops the search: a second one beside it
 * would be shadowed by it (Windows: a library's import of python3.dll binds to the one loaded). */
static int use_process_python(void)
{
    void* sym = qfmu_lib_symbol(QFMU_PROCESS_SCOPE, "Py_IsInitialized");
    if (sym == NULL) {
        add_trace("the host process (no Python in it)");
        return 0;
    }
    char where[QFMU_PATH_MAX];
    if (!qfmu_lib_path_of(sym, 0, where, sizeof where)) snprintf(where, sizeof where, "the host process");
    if (start(QFMU_PROCESS_SCOPE, where, START_DEFAULT, NULL)) {
        add_trace("the host process's Python, %s (used)", where);
        started = 1;
        return 1;
    }
    add_trace("the host process's Python, %s (%s)", where, why);
    snprintf(failure, sizeof failure,
             "the process has a Python library that cannot be used: %s: %s; no other can be loaded beside it",
             where, why);
    started = -1;
    return 1;
}
#endif

#ifdef _WIN32
/* Windows: the process's Python, else the Pythons of qfmu_win_python_candidates (PATH, the py
 * launcher's default, the registry's PythonCore entries; qfmu_platform_win32.c), each started
 * as any other version is (start_plain).  No bundled or building interpreter: those are the
 * Linux build machine's. */
static void find_and_start(void)
{
    read_config();
    if (use_process_python()) return;
    static qfmu_python_candidate list[24];
    int count = qfmu_win_python_candidates(list, 24);
    for (int i = 0; i < count; ++i) {
        char label[QFMU_PATH_MAX + 200];
        snprintf(label, sizeof label, "%s, %s", list[i].path, list[i].origin);
        if (!qfmu_is_file(list[i].path)) {
            add_trace("%s (no such file)", label);
        } else if (try_library(list[i].path, label, START_DEFAULT, NULL)) {
            started = 1;
            return;
        }
    }
    if (count == 0)
        add_trace("no python3X.dll or python3.dll on PATH, no py launcher default, no 64-bit CPython 3.%d+ "
                  "under Software\\Python\\PythonCore in HKCU or HKLM", QFMU_MIN_MINOR);
    none_usable("Install one from python.org (it registers itself for the py launcher; or add it to PATH), "
                "or " QFMU_LAST_RESORT,
                "a 64-bit CPython 3.%d or later (its python3X.dll, with python3.dll beside it)", QFMU_MIN_MINOR);
}
#elif defined(__APPLE__)
/* macOS: the process's Python (the host's own, whichever image of the process has it), else the
 * libraries of qfmu_mac_python_candidates for 3.13 down to 3.8 (qfmu_platform_macos.c), each
 * started as any other version is (start_plain: its standard library checked first).  The
 * bundled and the building interpreters are the Linux build machine's: not for macOS. */
static void mac_find_and_start(void)
{
    read_config();
    if (use_process_python()) return;
    if (cfg.bundle[0]) add_trace("the bundled interpreter (a Linux one: not for macOS)");
    static qfmu_python_candidate list[32];
    int any = 0;
    for (int minor = QFMU_MAX_MINOR; minor >= QFMU_MIN_MINOR; --minor) {
        int count = qfmu_mac_python_candidates(minor, list, 32);
        any += count;
        for (int i = 0; i < count; ++i) {
            char label[QFMU_PATH_MAX + 200];
            snprintf(label, sizeof label, "%s, %s", list[i].path, list[i].origin);
            if (try_library(list[i].path, label, START_DEFAULT, NULL)) {
                started = 1;
                return;
            }
        }
    }
    if (any == 0)
        add_trace("no libpython3.X.dylib or Python.framework of CPython 3.%d to 3.%d: not beside a python3 on "
                  "PATH, in pyenv's versions, /Library/Frameworks, Homebrew's /opt/homebrew or /usr/local, "
                  "nor the Command Line Tools", QFMU_MIN_MINOR, QFMU_MAX_MINOR);
    none_usable("Install one from python.org, or with Homebrew (brew install python@3.12), or pyenv with "
                "PYTHON_CONFIGURE_OPTS=--enable-shared; or " QFMU_LAST_RESORT,
                "CPython 3.%d to 3.%d as a shared library or framework (it was built with %s)", QFMU_MIN_MINOR,
                QFMU_MAX_MINOR, cfg.version[0] ? cfg.version : "an unknown version");
}
#define find_and_start mac_find_and_start
#else
static void find_and_start(void)
{
    read_config();
    if (qfmu_lib_symbol(QFMU_PROCESS_SCOPE, "Py_IsInitialized") != NULL) {
        /* The process has Python in its global scope: the host's own (FMPy, a static python3),
         * or a libpython preloaded or opened globally by someone (perhaps another FMU). */
        char where[QFMU_PATH_MAX];
        void* sym = qfmu_lib_symbol(QFMU_PROCESS_SCOPE, "Py_IsInitialized");
        if (!qfmu_lib_path_of(sym, 0, where, sizeof where)) snprintf(where, sizeof where, "the host process");
        int how = cfg.libpython[0] && qfmu_same_file(where, cfg.libpython) && !qfmu_getenv("PYTHONHOME")
                      ? START_HOME : START_DEFAULT;
        if (start(QFMU_PROCESS_SCOPE, where, how, how == START_HOME ? cfg.home : NULL)) {
            add_trace("the host process's Python, %s (used)", where);
            started = 1;
            return;
        }
        add_trace("the host process's Python, %s (%s)", where, why);
        /* a second libpython beside it would have its symbols shadowed by this one's */
        snprintf(failure, sizeof failure,
                 "the process has a Python library in its global scope that cannot be used: %s: %s; no other "
                 "can be loaded beside it", where, why);
        started = -1;
        return;
    } else {
        add_trace("the host process (no Python in it)");
    }
    if (!cfg.found) add_trace("%s%c%s (missing: no record of the building Python)", cfg.folder, QFMU_SEP,
                              "python.cfg");
    if (try_bundled()) {
        started = 1;
        return;
    }
    if (cfg.libpython[0]) {
        char label[QFMU_PATH_MAX + 64];
        snprintf(label, sizeof label, "the building interpreter's %s", cfg.libpython);
        int home = cfg.home[0] && !qfmu_getenv("PYTHONHOME");
        if (cfg.libpython[0] == '/' && !qfmu_is_file(cfg.libpython)) {
            add_trace("%s (no such file)", label);
        } else if (try_library(cfg.libpython, label, home ? START_HOME : START_DEFAULT, home ? cfg.home : NULL)) {
            started = 1;
            return;
        }
    } else {
        add_trace("the building interpreter's library (none: it has no shared libpython)");
    }
    for (int minor = QFMU_MAX_MINOR; minor >= QFMU_MIN_MINOR; --minor)
        if (try_version(minor)) {
            started = 1;
            return;
        }
    none_usable("Install one (on Debian/Ubuntu: apt-get install libpython3.X), use the standalone FMUs (built "
                "with their own interpreter, docs/interop.md), or " QFMU_LAST_RESORT,
                "the shared library of CPython 3.%d to 3.%d (it was built with %s)", QFMU_MIN_MINOR, QFMU_MAX_MINOR,
                cfg.version[0] ? cfg.version : "an unknown version");
}
#endif

int qfmu_python_start(char* err, size_t n)
{
    if (started == 0) find_and_start();
    if (started != 1) copy_out(err, n, failure);
    return started == 1;
}

void* qfmu_python_symbol(const char* name)
{
    return started == 1 && python_lib ? qfmu_lib_symbol(python_lib, name) : NULL;
}

const char* qfmu_python_info(void) { return started == 1 ? info : ""; }

const char* qfmu_python_trace(void) { return trace; }

void qfmu_python_version(int* major, int* minor)
{
    const char* text;
    *major = *minor = 0;
    if (started == 1) version_of(python_lib, major, minor, &text);
}
