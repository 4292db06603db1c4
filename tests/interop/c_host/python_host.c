/*
 * python_host.c -- a C host that runs a Python of its own before it loads an FMU (interop test
 * fixture, issue 26 item 4: Python versions enforced for a running interpreter too).
 *
 * Usage: python_host <libpython> 2|3 <unzipped fmu dir> <model_identifier> <guid/token>
 *
 * Opens <libpython> into the global scope, starts it (Py_InitializeEx(0), then releases the GIL,
 * as an embedding application does), then opens the FMU's binary and instantiates it once
 * (FMI 2.0 or 3.0 co-simulation).  Prints every logged message as "[status] message" and
 * "instance: yes" or "instance: no".  Exit 0 when it got an instance, 4 when not, 2 on load
 * errors.
 *
 * Compile: cc -O2 -std=c99 -o python_host python_host.c -ldl
 */
#define _XOPEN_SOURCE 700
#include <dlfcn.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void logger2(void* env, const char* name, int status, const char* category, const char* message, ...)
{
    (void)env; (void)name; (void)category;
    printf("[%d] %s\n", status, message);
}

static void logger3(void* env, int status, const char* category, const char* message)
{
    (void)env; (void)category;
    printf("[%d] %s\n", status, message);
}

typedef struct {
    void* logger;
    void* (*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void*);
    void* stepFinished;
    void* componentEnvironment;
} callbacks2;

int main(int argc, char** argv)
{
    if (argc != 6) {
        fprintf(stderr, "usage: python_host LIBPYTHON 2|3 DIR ID GUID\n");
        return 1;
    }
    void* py = dlopen(argv[1], RTLD_NOW | RTLD_GLOBAL);
    if (!py) {
        fprintf(stderr, "%s\n", dlerror());
        return 2;
    }
    void (*init)(int) = (void (*)(int))dlsym(py, "Py_InitializeEx");
    void* (*save)(void) = (void* (*)(void))dlsym(py, "PyEval_SaveThread");
    init(0);
    save();
    int v3 = strcmp(argv[2], "3") == 0;
    char path[4096], res[4200];
    snprintf(path, sizeof path, "%s/binaries/%s/%s.so", argv[3], v3 ? "x86_64-linux" : "linux64", argv[4]);
    if (v3) snprintf(res, sizeof res, "%s/resources/", argv[3]);
    else snprintf(res, sizeof res, "file://%s/resources", argv[3]);
    void* lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "%s\n", dlerror());
        return 2;
    }
    void* c;
    if (v3) {
        void* (*inst)(const char*, const char*, const char*, bool, bool, bool, bool, const void*, size_t, void*,
                      void*, void*) = (void* (*)(const char*, const char*, const char*, bool, bool, bool, bool,
                                                 const void*, size_t, void*, void*, void*))dlsym(lib, "fmi3InstantiateCoSimulation");
        c = inst("x", argv[5], res, false, true, false, false, NULL, 0, NULL, (void*)logger3, NULL);
    } else {
        callbacks2 cb = {(void*)logger2, calloc, free, NULL, NULL};
        void* (*inst)(const char*, int, const char*, const char*, const callbacks2*, int, int) =
            (void* (*)(const char*, int, const char*, const char*, const callbacks2*, int, int))dlsym(lib, "fmi2Instantiate");
        c = inst("x", 1, argv[5], res, &cb, 0, 1);
    }
    printf("instance: %s\n", c ? "yes" : "no");
    fflush(stdout);
    return c ? 0 : 4;
}
