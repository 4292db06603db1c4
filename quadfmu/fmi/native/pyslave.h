/*
 * pyslave.h -- direct calls into a quadfmu Python slave: the hot FMI calls (set and get the
 * real values, take a step) served by the loader itself, straight into the slave object that
 * PythonFMU created, through the stable ABI, independent of any FMI version.
 *
 * PythonFMU's C++ layer costs several times what the slave's own Python costs on these calls
 * (per call: a GIL round trip, a method looked up by a C string, an argument tuple built from a
 * format, three strings built to inspect the log queue).  Here the bound methods, the log queue
 * and the list of value references are kept, and a call is one PyObject_CallFunctionObjArgs.
 * The slave's methods, their arguments and what is made of their results are PythonFMU's, so
 * an FMU answers the same values, statuses and messages either way (tests/fmu/test_direct_calls.py).
 * PythonFMU keeps everything else: packaging, instantiation, reset, the FMU state, the other
 * calls.  QUADFMU_DIRECT_CALLS=0 in the environment (read at each instantiation) leaves every
 * call to PythonFMU.
 *
 * The slave is found through quadfmu's adapter (quadfmu/models/adapter.py, _take_created): the
 * instance that the calling thread created last, right after PythonFMU's fmi2Instantiate (or
 * fmi2Reset, which makes a new one) returned on that thread.  Call everything here with the
 * front end's instance, never concurrently on one instance (FMI's rule); Python's GIL is taken
 * and released inside.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef QFMU_PYSLAVE_H
#define QFMU_PYSLAVE_H

#include <stddef.h>

typedef struct qfmu_slave qfmu_slave;

/* How a front end's logger is reached: status as FMI's (0 ok .. 4 fatal), category NULL for
 * PythonFMU's own messages and for a message without one, message plain text (not a format),
 * debug the message's ``debug`` flag (pythonfmu3's; 0 when the library has none). */
typedef void (*qfmu_slave_logger)(void* context, int status, const char* category, const char* message,
                                  int debug);

/* The method names a front end's library calls, and the tags PythonFMU's messages give them
 * ("[setReal] PyObject_CallMethod"). */
typedef struct {
    const char* set_real;
    const char* get_real;
    const char* do_step;
    const char* set_tag;
    const char* get_tag;
    const char* step_tag;
    int fmi3; /* pythonfmu3: messages carry a debug flag; a step's result has a status and a
                 terminateSimulation attribute */
} qfmu_slave_names;

/* Look up the Python functions used here, in the Python that qfmu_python_start started or found
 * (call it once, with qfmu_lock held, after that succeeded).  0: some are missing, then
 * qfmu_slave_take always answers NULL. */
int qfmu_slave_bind(void);

/* The slave the calling thread has just created through PythonFMU, ready for direct calls; NULL
 * if there is none (not a quadfmu slave, direct calls off, anything missing): then forward. */
qfmu_slave* qfmu_slave_take(const qfmu_slave_names* names, qfmu_slave_logger log, void* context);

/* After PythonFMU's reset, which replaced the Python slave: take the new one (1), or let go (0:
 * s is freed, forward every call from now on). */
int qfmu_slave_retake(qfmu_slave* s);

/* Drop the references held (the GIL is taken). */
void qfmu_slave_free(qfmu_slave* s);

/* The calls (n value references, n_values values: equal for scalars).  They return what
 * PythonFMU's would: 0 (OK); for do_step 2 (the slave refused the
 * step: fmi2Discard); 4 (fatal: the slave raised, or answered something unusable; the messages it
 * queued and then the exception are logged as PythonFMU logs them, and the references PythonFMU
 * would drop are dropped, see quadfmu.models.adapter._compensate_pythonfmu). */
int qfmu_slave_set_real(qfmu_slave* s, const unsigned int* vr, size_t n, const double* values, size_t n_values);
int qfmu_slave_get_real(qfmu_slave* s, const unsigned int* vr, size_t n, double* values, size_t n_values);
/* For pythonfmu3 the status is the result's (any FMI status), and *terminate is set when the
 * result says terminateSimulation (left alone otherwise). */
int qfmu_slave_do_step(qfmu_slave* s, double t, double h, int* terminate);

#endif
