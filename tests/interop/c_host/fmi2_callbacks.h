/*
 * fmi2_callbacks.h -- what the FMI 2.0 fixture hosts of this folder share (seq_host.c,
 * pair_host.c, jacobi_host.c): the callback struct of the FMI 2.0 standard, written out, a
 * logger that prints "[instance][status][category] message" to stderr, and a dlsym that exits 2
 * naming a missing export ("<host>: missing <name>", HOST_NAME defined before the include).
 */
#ifndef QFMU_FIXTURE_FMI2_CALLBACKS_H
#define QFMU_FIXTURE_FMI2_CALLBACKS_H

#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef struct {
    void (*logger)(void*, const char*, int, const char*, const char*, ...);
    void* (*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void*);
    void (*stepFinished)(void*, int);
    void* componentEnvironment;
} fmi2CallbackFunctions;

static void logger(void* env, const char* name, int status, const char* category, const char* message, ...)
{
    (void)env;
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "[%s][%d][%s] ", name, status, category);
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static void* sym(void* lib, const char* name)
{
    void* f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, HOST_NAME ": missing %s\n", name);
        exit(2);
    }
    return f;
}

#endif
