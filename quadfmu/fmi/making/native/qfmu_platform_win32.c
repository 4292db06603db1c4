/*
 * qfmu_platform_win32.c -- the win32 implementation of qfmu_platform.h, and where Windows
 * keeps its Pythons.  qfmu_platform.c includes this file under #ifdef _WIN32; it is not
 * compiled by itself.
 *
 * Paths are UTF-8 bytes, as on Linux; every call to Windows uses the wide (W) functions.
 *
 * What differs from POSIX:
 *   - There is no global symbol scope.  qfmu_lib_symbol(QFMU_PROCESS_SCOPE, name) looks in
 *     every module of the process (EnumProcessModules), so a Python DLL anybody loaded -- the
 *     host (FMPy under python.exe), or an earlier FMU -- is found as on Linux; `global` only
 *     matters for that reason: a loaded DLL is visible process-wide anyway.
 *   - The FMUs' own DLLs import no Python: the loader finds Python's functions at run time.
 *     A library this loader opens other than Python -- a container's inner FMU, FMPy's
 *     container runtime -- may still import python3.dll (the stable ABI's forwarder DLL) by
 *     name, as an FMU built by stock PythonFMU does, so before such a library is opened the
 *     python3.dll of the Python that runs in the process, if one does, is loaded by full path
 *     from that Python's folder (ensure_python3_dll), and Windows resolves the import to it.
 *     Libraries given by full path are opened with LOAD_WITH_ALTERED_SEARCH_PATH, so their own
 *     dependencies come from their own folder first.
 *   - The environment: Python's DLL reads PYTHONHOME through the Universal CRT, whose copy of
 *     the environment a mingw-built DLL (msvcrt) cannot reach with its own _putenv.  So
 *     qfmu_setenv writes the process environment (SetEnvironmentVariableW), this DLL's CRT, and
 *     ucrtbase.dll's copy when ucrtbase is loaded; qfmu_getenv reads the process environment.
 *   - The lock is an SRWLOCK (static initialisation, no constructor needed).
 *
 * qfmu_win_python_candidates lists the Python DLLs this machine offers, best first:
 *   1. python3X.dll (X from QFMU_WIN_NEWEST down to 8), else python3.dll, in each folder on
 *      PATH, in PATH order;
 *   2. the py launcher's default version (PY_PYTHON, or `python=` in the [defaults] section of
 *      py.ini in %LOCALAPPDATA%, then beside py.exe; "3" is refined by PY_PYTHON3 / `python3=`)
 *      looked up in the registry (below) -- this is the Python `py` starts;
 *   3. the registry's PythonCore entries (PEP 514): HKEY_CURRENT_USER, then HKEY_LOCAL_MACHINE
 *      (64-bit view), Software\Python\PythonCore\<tag>\InstallPath, newest version first.  Only
 *      64-bit CPython 3.8+ tags ("3.N", "3.N-64") are taken: "-32" and "-arm64" are other
 *      architectures, and free-threaded builds ("3.13t") have no stable ABI.
 * Each with where it was found; duplicates (the same file found twice) are dropped.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef WIN32_LEAN_AND_MEAN
#define WIN32_LEAN_AND_MEAN
#endif
#include <windows.h>
#include <psapi.h>
#include <wchar.h>

#ifndef QFMU_WIN_NEWEST
#define QFMU_WIN_NEWEST 13 /* python313.dll: the newest minor version looked for on PATH */
#endif

/* ---- UTF-8 <-> UTF-16 -------------------------------------------------------------------- */
static int to_wide(const char* s, wchar_t* out, int n)
{
    if (!s) return 0;
    int k = MultiByteToWideChar(CP_UTF8, 0, s, -1, out, n);
    if (k <= 0) {
        if (n > 0) out[0] = L'\0';
        return 0;
    }
    for (wchar_t* p = out; *p; ++p) /* Windows accepts '/', but GetModuleHandle compares text */
        if (*p == L'/') *p = L'\\';
    return 1;
}

static int to_utf8(const wchar_t* s, char* out, size_t n)
{
    int k = WideCharToMultiByte(CP_UTF8, 0, s, -1, out, (int)n, NULL, NULL);
    if (k <= 0) {
        if (n > 0) out[0] = '\0';
        return 0;
    }
    return 1;
}

static int is_absolute(const char* path)
{
    return path && ((((path[0] | 0x20) >= 'a' && (path[0] | 0x20) <= 'z') && path[1] == ':') ||
                    ((path[0] == '\\' || path[0] == '/') && (path[1] == '\\' || path[1] == '/')));
}

/* ---- errors ------------------------------------------------------------------------------ */
static char last_error[1024] = "no error";

static void remember_error(DWORD code, const char* what, int hint)
{
    wchar_t wmsg[512];
    char msg[768];
    DWORD k = FormatMessageW(FORMAT_MESSAGE_FROM_SYSTEM | FORMAT_MESSAGE_IGNORE_INSERTS, NULL, code,
                             MAKELANGID(LANG_NEUTRAL, SUBLANG_DEFAULT), wmsg, 512, NULL);
    while (k > 0 && (wmsg[k - 1] == L'\r' || wmsg[k - 1] == L'\n' || wmsg[k - 1] == L' ' || wmsg[k - 1] == L'.'))
        wmsg[--k] = L'\0';
    if (k == 0 || !to_utf8(wmsg, msg, sizeof msg)) snprintf(msg, sizeof msg, "system error");
    char* insert = strstr(msg, "%1"); /* "%1 is not a valid Win32 application" */
    if (insert) insert[0] = 'i', insert[1] = 't';
    snprintf(last_error, sizeof last_error, "%s: %s (Windows error %lu)%s", what, msg, (unsigned long)code,
             hint && code == ERROR_MOD_NOT_FOUND
                 ? "; a DLL it imports may be missing (an FMU built by stock PythonFMU imports python3.dll, "
                   "MSVCP140.dll and VCRUNTIME140.dll, which come with a Python on PATH and the Microsoft "
                   "Visual C++ Redistributable; this project's DLLs import none of them)"
                 : "");
}

const char* qfmu_lib_error(void) { return last_error; }

/* ---- libraries --------------------------------------------------------------------------- */
static HMODULE module_of(const void* addr)
{
    HMODULE m = NULL;
    if (!GetModuleHandleExW(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS | GET_MODULE_HANDLE_EX_FLAG_UNCHANGED_REFCOUNT,
                            (LPCWSTR)addr, &m))
        return NULL;
    return m;
}

static int module_path(HMODULE m, wchar_t* out, DWORD n)
{
    DWORD k = GetModuleFileNameW(m, out, n);
    return k > 0 && k < n;
}

/* The first module of the process that exports name (the process's "global scope"). */
static void* process_symbol(const char* name, HMODULE* owner)
{
    HMODULE mods[1024];
    DWORD needed = 0;
    if (!EnumProcessModules(GetCurrentProcess(), mods, sizeof mods, &needed)) return NULL;
    DWORD count = needed / sizeof(HMODULE);
    if (count > sizeof mods / sizeof mods[0]) count = sizeof mods / sizeof mods[0];
    for (DWORD i = 0; i < count; ++i) {
        FARPROC p = GetProcAddress(mods[i], name);
        if (p) {
            if (owner) *owner = mods[i];
            return (void*)p;
        }
    }
    return NULL;
}

/* A library built against the stable ABI imports "python3.dll": load the one beside the Python that
 * runs here (above). */
static void ensure_python3_dll(void)
{
    if (GetModuleHandleW(L"python3.dll")) return;
    HMODULE py = NULL;
    void* sym = process_symbol("Py_IsInitialized", &py);
    wchar_t path[MAX_PATH + 32];
    if (!sym || !(py = module_of(sym)) || !module_path(py, path, MAX_PATH)) return;
    wchar_t* slash = wcsrchr(path, L'\\');
    if (!slash) return;
    wcscpy(slash + 1, L"python3.dll");
    if (GetFileAttributesW(path) != INVALID_FILE_ATTRIBUTES)
        LoadLibraryExW(path, NULL, LOAD_WITH_ALTERED_SEARCH_PATH); /* kept loaded, like Python */
}

static void* open_library(const char* path, int global)
{
    wchar_t w[QFMU_PATH_MAX];
    if (!to_wide(path, w, QFMU_PATH_MAX)) {
        snprintf(last_error, sizeof last_error, "%s: not a valid UTF-8 path", path);
        return NULL;
    }
    if (!global) ensure_python3_dll();
    /* No error box for a missing dependency: the host gets a message instead. */
    UINT old_mode = SetErrorMode(SEM_FAILCRITICALERRORS | SEM_NOOPENFILEERRORBOX);
    HMODULE h = LoadLibraryExW(w, NULL, is_absolute(path) ? LOAD_WITH_ALTERED_SEARCH_PATH : 0);
    DWORD code = GetLastError();
    SetErrorMode(old_mode);
    if (!h) remember_error(code, path, !global); /* the hint is for the libraries beside Python */
    return (void*)h;
}

void* qfmu_lib_open(const char* path, int global) { return open_library(path, global); }

void qfmu_lib_close(void* lib)
{
    if (lib && lib != QFMU_PROCESS_SCOPE) FreeLibrary((HMODULE)lib);
}

void* qfmu_lib_open_loaded(const char* path, int global)
{
    (void)global; /* a loaded DLL is visible process-wide already */
    wchar_t w[QFMU_PATH_MAX];
    HMODULE h = NULL;
    if (!to_wide(path, w, QFMU_PATH_MAX) || !GetModuleHandleExW(0, w, &h)) return NULL;
    return (void*)h;
}

void* qfmu_lib_symbol(void* lib, const char* name)
{
    if (lib == QFMU_PROCESS_SCOPE) return process_symbol(name, NULL);
    return lib ? (void*)GetProcAddress((HMODULE)lib, name) : NULL;
}

int qfmu_real_path(const char* path, char* out, size_t size);

int qfmu_lib_path_of(const void* addr, int resolve, char* out, size_t size)
{
    wchar_t w[QFMU_PATH_MAX];
    HMODULE m = module_of(addr);
    if (!m || !module_path(m, w, QFMU_PATH_MAX) || !to_utf8(w, out, size)) return 0;
    if (resolve) {
        char real[QFMU_PATH_MAX];
        if (qfmu_real_path(out, real, sizeof real) && strlen(real) < size) strcpy(out, real);
    }
    return 1;
}

/* ---- files ------------------------------------------------------------------------------- */
static DWORD attributes(const char* path)
{
    wchar_t w[QFMU_PATH_MAX];
    if (!path || !path[0] || !to_wide(path, w, QFMU_PATH_MAX)) return INVALID_FILE_ATTRIBUTES;
    return GetFileAttributesW(w);
}

int qfmu_is_file(const char* path)
{
    DWORD a = attributes(path);
    return a != INVALID_FILE_ATTRIBUTES && !(a & FILE_ATTRIBUTE_DIRECTORY);
}

int qfmu_is_dir(const char* path)
{
    DWORD a = attributes(path);
    return a != INVALID_FILE_ATTRIBUTES && (a & FILE_ATTRIBUTE_DIRECTORY);
}

static int file_id(const char* path, BY_HANDLE_FILE_INFORMATION* info)
{
    wchar_t w[QFMU_PATH_MAX];
    if (!path || !to_wide(path, w, QFMU_PATH_MAX)) return 0;
    HANDLE f = CreateFileW(w, 0, FILE_SHARE_READ | FILE_SHARE_WRITE | FILE_SHARE_DELETE, NULL, OPEN_EXISTING,
                           FILE_FLAG_BACKUP_SEMANTICS, NULL);
    if (f == INVALID_HANDLE_VALUE) return 0;
    BOOL ok = GetFileInformationByHandle(f, info);
    CloseHandle(f);
    return ok != 0;
}

int qfmu_same_file(const char* a, const char* b)
{
    BY_HANDLE_FILE_INFORMATION x, y;
    return file_id(a, &x) && file_id(b, &y) && x.dwVolumeSerialNumber == y.dwVolumeSerialNumber &&
           x.nFileIndexHigh == y.nFileIndexHigh && x.nFileIndexLow == y.nFileIndexLow;
}

int qfmu_path_entry(int i, char* out, size_t size)
{
    /* PATH's entries are separated by ';' (and may be quoted); empty ones are skipped */
    const char* path = qfmu_getenv("PATH");
    if (!path) return 0;
    for (int n = 0; *path; ) {
        size_t len = strcspn(path, ";");
        const char* entry = path;
        size_t elen = len;
        if (elen >= 2 && entry[0] == '"' && entry[elen - 1] == '"') entry++, elen -= 2;
        if (elen > 0) {
            if (n == i) {
                if (elen + 1 > size) return 0;
                memcpy(out, entry, elen);
                out[elen] = '\0';
                return 1;
            }
            ++n;
        }
        path += len;
        if (*path == ';') ++path;
    }
    return 0;
}

int qfmu_real_path(const char* path, char* out, size_t size)
{
    /* the final path of the file (links and junctions followed), without the \\?\ prefix */
    wchar_t w[QFMU_PATH_MAX], final_path[QFMU_PATH_MAX];
    if (!to_wide(path, w, QFMU_PATH_MAX)) return 0;
    HANDLE f = CreateFileW(w, 0, FILE_SHARE_READ | FILE_SHARE_WRITE | FILE_SHARE_DELETE, NULL, OPEN_EXISTING,
                           FILE_FLAG_BACKUP_SEMANTICS, NULL);
    if (f == INVALID_HANDLE_VALUE) return 0;
    DWORD k = GetFinalPathNameByHandleW(f, final_path, QFMU_PATH_MAX, FILE_NAME_NORMALIZED);
    CloseHandle(f);
    if (k == 0 || k >= QFMU_PATH_MAX) return 0;
    const wchar_t* p = final_path;
    if (wcsncmp(p, L"\\\\?\\UNC\\", 8) == 0) {
        final_path[6] = L'\\';
        p = final_path + 6;
    } else if (wcsncmp(p, L"\\\\?\\", 4) == 0) {
        p += 4;
    }
    return to_utf8(p, out, size);
}

FILE* qfmu_fopen(const char* path, const char* mode)
{
    wchar_t w[QFMU_PATH_MAX], m[16];
    if (!to_wide(path, w, QFMU_PATH_MAX) || !MultiByteToWideChar(CP_UTF8, 0, mode, -1, m, 16)) return NULL;
    return _wfopen(w, m);
}

/* ---- the environment --------------------------------------------------------------------- */
const char* qfmu_getenv(const char* name)
{
    /* a few buffers in turn: a caller may hold two values at once (calls run under the lock) */
    static char values[4][QFMU_PATH_MAX];
    static int next = 0;
    wchar_t wname[256], wvalue[QFMU_PATH_MAX];
    if (!to_wide(name, wname, 256)) return NULL;
    DWORD k = GetEnvironmentVariableW(wname, wvalue, QFMU_PATH_MAX);
    if (k == 0 || k >= QFMU_PATH_MAX) return NULL; /* unset (or too long to be a path) */
    char* out = values[next];
    next = (next + 1) % 4;
    return to_utf8(wvalue, out, QFMU_PATH_MAX) ? out : NULL;
}

static int put_everywhere(const wchar_t* name, const wchar_t* value)
{
    /* value "" removes the variable, in the CRTs as in the process environment */
    int ok = SetEnvironmentVariableW(name, value[0] ? value : NULL) != 0;
    _wputenv_s(name, value);
    HMODULE ucrt = GetModuleHandleW(L"ucrtbase.dll");
    if (ucrt) {
        typedef int (*wputenv_s_t)(const wchar_t*, const wchar_t*);
        wputenv_s_t put = (wputenv_s_t)(void*)GetProcAddress(ucrt, "_wputenv_s");
        if (put) put(name, value);
    }
    return ok ? 0 : -1;
}

int qfmu_setenv(const char* name, const char* value)
{
    wchar_t wname[256], wvalue[QFMU_PATH_MAX];
    if (!to_wide(name, wname, 256) || !value || !value[0]) return -1;
    MultiByteToWideChar(CP_UTF8, 0, value, -1, wvalue, QFMU_PATH_MAX); /* no '/' rewriting here */
    return put_everywhere(wname, wvalue);
}

int qfmu_unsetenv(const char* name)
{
    wchar_t wname[256];
    if (!to_wide(name, wname, 256)) return -1;
    return put_everywhere(wname, L"");
}

/* ---- a lock, for the loader's locks (qfmu_platform.c) ----------------------------------- */
typedef SRWLOCK qfmu_mutex;
#define QFMU_MUTEX_INIT SRWLOCK_INIT
#define qfmu_mutex_acquire AcquireSRWLockExclusive
#define qfmu_mutex_release ReleaseSRWLockExclusive

/* ---- per-thread slots (a fiber-local slot: its callback runs when the thread ends) ------- */
static DWORD qfmu_fls = FLS_OUT_OF_INDEXES;
static INIT_ONCE qfmu_fls_once = INIT_ONCE_STATIC_INIT;
static void (*qfmu_slot_exit)(void*);

static VOID WINAPI qfmu_fls_callback(PVOID value)
{
    if (value && qfmu_slot_exit) qfmu_slot_exit(value);
}

static BOOL CALLBACK qfmu_fls_make(PINIT_ONCE once, PVOID param, PVOID* context)
{
    (void)once; (void)param; (void)context;
    qfmu_fls = FlsAlloc(qfmu_fls_callback);
    return TRUE;
}

int qfmu_thread_slot_set(void (*at_thread_exit)(void*), void* value)
{
    qfmu_slot_exit = at_thread_exit;
    InitOnceExecuteOnce(&qfmu_fls_once, qfmu_fls_make, NULL, NULL);
    return qfmu_fls != FLS_OUT_OF_INDEXES && FlsSetValue(qfmu_fls, value);
}

void* qfmu_thread_slot_get(void)
{
    InitOnceExecuteOnce(&qfmu_fls_once, qfmu_fls_make, NULL, NULL);
    return qfmu_fls != FLS_OUT_OF_INDEXES ? FlsGetValue(qfmu_fls) : NULL;
}

void qfmu_yield(void) { SwitchToThread(); }

unsigned long qfmu_thread_id(void) { return (unsigned long)GetCurrentThreadId(); }

void qfmu_pin_self(void)
{
    HMODULE self;
    GetModuleHandleExW(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS | GET_MODULE_HANDLE_EX_FLAG_PIN,
                       (LPCWSTR)(void*)qfmu_pin_self, &self);
}

/* ---- where Windows keeps its Pythons ----------------------------------------------------- */
static int known_candidate(const qfmu_python_candidate* list, int count, const wchar_t* path)
{
    char p[QFMU_PATH_MAX];
    if (!to_utf8(path, p, sizeof p)) return 1;
    for (int i = 0; i < count; ++i)
        if (_stricmp(list[i].path, p) == 0 || qfmu_same_file(list[i].path, p)) return 1;
    return 0;
}

static int add_candidate(qfmu_python_candidate* list, int count, int max, const wchar_t* path, const char* origin)
{
    if (count >= max || known_candidate(list, count, path)) return count;
    if (!to_utf8(path, list[count].path, sizeof list[count].path)) return count;
    snprintf(list[count].origin, sizeof list[count].origin, "%s", origin);
    return count + 1;
}

/* The Python DLL of one folder: python3X.dll, newest X first, else python3.dll. */
static int dll_in_folder(const wchar_t* folder, wchar_t* out, size_t n)
{
    size_t len = wcslen(folder);
    if (len == 0 || len + 16 >= n) return 0;
    for (int minor = QFMU_WIN_NEWEST; minor >= 8; --minor) {
        _snwprintf(out, n, L"%ls%lspython3%d.dll", folder, folder[len - 1] == L'\\' ? L"" : L"\\", minor);
        if (GetFileAttributesW(out) != INVALID_FILE_ATTRIBUTES) return 1;
    }
    _snwprintf(out, n, L"%ls%lspython3.dll", folder, folder[len - 1] == L'\\' ? L"" : L"\\");
    return GetFileAttributesW(out) != INVALID_FILE_ATTRIBUTES;
}

/* A PEP 514 tag of a 64-bit CPython 3.8+: "3.N" or "3.N-64"; its minor version, else -1. */
static int tag_minor(const wchar_t* tag)
{
    if (tag[0] != L'3' || tag[1] != L'.' || !iswdigit(tag[2])) return -1;
    wchar_t* end = NULL;
    long minor = wcstol(tag + 2, &end, 10);
    if (minor < 8 || minor > 99 || !(end[0] == L'\0' || wcscmp(end, L"-64") == 0)) return -1;
    return (int)minor;
}

typedef struct {
    HKEY root;
    const char* name;
    REGSAM view;
} registry_root;

static const registry_root roots[2] = {
    {HKEY_CURRENT_USER, "HKCU", 0},
    {HKEY_LOCAL_MACHINE, "HKLM", KEY_WOW64_64KEY},
};

/* InstallPath of PythonCore\<tag> under one root, into out (a folder). */
static int install_path(const registry_root* r, const wchar_t* tag, wchar_t* out, DWORD n)
{
    wchar_t key[128];
    _snwprintf(key, 128, L"Software\\Python\\PythonCore\\%ls\\InstallPath", tag);
    key[127] = L'\0';
    DWORD bytes = (n - 1) * sizeof(wchar_t), type = 0;
    HKEY h;
    if (RegOpenKeyExW(r->root, key, 0, KEY_READ | r->view, &h) != ERROR_SUCCESS) return 0;
    LONG rc = RegQueryValueExW(h, NULL, NULL, &type, (BYTE*)out, &bytes);
    RegCloseKey(h);
    if (rc != ERROR_SUCCESS || (type != REG_SZ && type != REG_EXPAND_SZ)) return 0;
    out[bytes / sizeof(wchar_t)] = L'\0';
    if (type == REG_EXPAND_SZ) {
        wchar_t expanded[QFMU_PATH_MAX];
        DWORD k = ExpandEnvironmentStringsW(out, expanded, QFMU_PATH_MAX);
        if (k == 0 || k > n) return 0;
        wcscpy(out, expanded);
    }
    return out[0] != L'\0';
}

static int add_registered(qfmu_python_candidate* list, int count, int max, const wchar_t* tag, const char* why)
{
    for (int i = 0; i < 2; ++i) {
        wchar_t folder[QFMU_PATH_MAX], dll[QFMU_PATH_MAX + 32];
        if (!install_path(&roots[i], tag, folder, QFMU_PATH_MAX)) continue;
        int minor = tag_minor(tag);
        size_t len = wcslen(folder);
        _snwprintf(dll, QFMU_PATH_MAX + 32, L"%ls%lspython3%d.dll", folder, folder[len - 1] == L'\\' ? L"" : L"\\", minor);
        char origin[160], t[32];
        to_utf8(tag, t, sizeof t);
        snprintf(origin, sizeof origin, "%sfrom %s\\Software\\Python\\PythonCore\\%s\\InstallPath", why,
                 roots[i].name, t);
        count = add_candidate(list, count, max, dll, origin);
    }
    return count;
}

/* The py launcher's default: PY_PYTHON, else py.ini's [defaults] python= ("3": PY_PYTHON3 /
 * python3=).  Into tag; 0 if none. */
static int launcher_default(wchar_t* tag, DWORD n)
{
    wchar_t inis[3][QFMU_PATH_MAX];
    int nini = 0;
    wchar_t base[QFMU_PATH_MAX];
    DWORD k = GetEnvironmentVariableW(L"LOCALAPPDATA", base, QFMU_PATH_MAX);
    if (k > 0 && k < QFMU_PATH_MAX - 16) _snwprintf(inis[nini++], QFMU_PATH_MAX, L"%ls\\py.ini", base);
    k = SearchPathW(NULL, L"py.exe", NULL, QFMU_PATH_MAX, base, NULL); /* beside py.exe (PATH, Windows) */
    if (k > 0 && k < QFMU_PATH_MAX) {
        wchar_t* slash = wcsrchr(base, L'\\');
        if (slash) {
            wcscpy(slash + 1, L"py.ini");
            wcscpy(inis[nini++], base);
        }
    }
    const wchar_t* keys[2][2] = {{L"PY_PYTHON", L"python"}, {L"PY_PYTHON3", L"python3"}};
    for (int level = 0; level < 2; ++level) {
        wchar_t value[64] = L"";
        DWORD got = GetEnvironmentVariableW(keys[level][0], value, 64);
        for (int i = 0; (got == 0 || got >= 64) && i < nini; ++i) {
            got = GetPrivateProfileStringW(L"defaults", keys[level][1], L"", value, 64, inis[i]);
            if (got == 0) value[0] = L'\0';
        }
        if (value[0] == L'\0' || got >= 64) return 0;
        if (level == 0 && wcscmp(value, L"3") == 0) continue; /* "3": the launcher asks PY_PYTHON3 */
        if (wcslen(value) + 1 > n) return 0;
        wcscpy(tag, value);
        return 1;
    }
    return 0;
}

int qfmu_win_python_candidates(qfmu_python_candidate* list, int max)
{
    int count = 0;
    /* 1. PATH, in order */
    DWORD k = GetEnvironmentVariableW(L"PATH", NULL, 0);
    if (k > 0) {
        wchar_t* path = (wchar_t*)HeapAlloc(GetProcessHeap(), 0, (k + 1) * sizeof(wchar_t));
        if (path && GetEnvironmentVariableW(L"PATH", path, k + 1) > 0) {
            wchar_t* ctx = NULL;
            for (wchar_t* dir = wcstok_s(path, L";", &ctx); dir; dir = wcstok_s(NULL, L";", &ctx)) {
                wchar_t dll[QFMU_PATH_MAX + 32];
                if (dir[0] == L'"') { /* PATH entries may be quoted */
                    ++dir;
                    size_t len = wcslen(dir);
                    if (len && dir[len - 1] == L'"') dir[len - 1] = L'\0';
                }
                if (dir[0] && dll_in_folder(dir, dll, QFMU_PATH_MAX + 32))
                    count = add_candidate(list, count, max, dll, "found on PATH");
            }
        }
        if (path) HeapFree(GetProcessHeap(), 0, path);
    }
    /* 2. the py launcher's default, through the registry */
    wchar_t tag[64];
    if (launcher_default(tag, 64)) {
        /* "3.N-32", "3.13t" or another company's tag is not a 64-bit CPython we can start */
        if (tag_minor(tag) >= 0) count = add_registered(list, count, max, tag, "the py launcher's default, ");
    }
    /* 3. every registered 64-bit CPython 3.8+, newest first (HKCU before HKLM for each) */
    for (int minor = 99; minor >= 8 && count < max; --minor) {
        wchar_t t[2][16];
        _snwprintf(t[0], 16, L"3.%d", minor);
        _snwprintf(t[1], 16, L"3.%d-64", minor);
        for (int j = 0; j < 2; ++j) count = add_registered(list, count, max, t[j], "");
    }
    return count;
}
