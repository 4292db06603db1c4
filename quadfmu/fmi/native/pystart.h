/*
 * pystart.h -- finding and starting a Python interpreter in a host process, and loading a
 * library that needs it (PythonFMU's binary), independent of any FMI version.
 *
 * The FMI 2.0 front end (pyfmu_loader.c) calls these on its first fmi2Instantiate; another
 * front end (FMI 3.0) calls them the same way.  None of them is thread-safe by itself: call
 * them with qfmu_lock() held (qfmu_platform.h).  Whatever fails, they return 0/NULL with a
 * message in err; nothing aborts.  An interpreter started here is never finalized.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef QFMU_PYSTART_H
#define QFMU_PYSTART_H

#include <stddef.h>

/* Make sure a Python interpreter runs in this process: the host's own, or one this function
 * finds, opens into the global scope and starts (then releases its GIL).  Done once; later
 * calls return the first answer.  1: running; 0: none usable, err says why. */
int qfmu_python_start(char* err, size_t n);

/* A symbol of the Python library in use (after qfmu_python_start succeeded), or NULL. */
void* qfmu_python_symbol(const char* name);

/* One line saying which Python is used and how it was started ("" before a success). */
const char* qfmu_python_info(void);

/* Every candidate tried, in order, and what became of it (one line, for a debug message). */
const char* qfmu_python_trace(void);

/* Python started (qfmu_python_start), then the library file_name in this loader's own folder
 * opened privately (RTLD_LOCAL).  what names it in messages ("PythonFMU's binary").  The
 * handle, or NULL with err. */
void* qfmu_open_beside(const char* file_name, const char* what, char* err, size_t n);

/* The library file_name in this loader's own folder opened privately, without Python. */
void* qfmu_open_here(const char* file_name, const char* what, char* err, size_t n);

/* For a container: every inner FMU listed in <fmu>/resources/container-inner.cfg (one
 * "model=<name>" line each, the FMU unpacked in resources/<name>/) has its binary for this
 * platform, and the loaders among them (those exporting qfmuProbe) can start.  1, or 0 with
 * the first inner FMU's message in err. */
int qfmu_probe_inner(const char* platform_dir, const char* suffix, char* err, size_t n);

#endif
