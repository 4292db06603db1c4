"""Drive one FMI 2.0 FMU with the calls that crashed hosts inside PythonFMU's C++ (issue 26).

    python fmi2_hostile_driver.py FMU

Through the FMU's binary with plain ctypes, as a C host calls it: the FMU unpacked in a folder
whose name holds a non-ASCII character, ``%``, ``#`` and ``?`` (PythonFMU decoded only ``%20``
of the resource URI and then called a NULL class: SIGSEGV), run there; ten refused
fmi2GetString and fmi2SetString calls (PythonFMU dropped references on each: SIGSEGV by the
sixth); a NULL instanceName and a NULL fmuResourceLocation (PythonFMU: ``basic_string``
abort); FMI 3.0's reserved start-time value reference set through fmi2SetReal; an instance
freed by one thread while another steps it (the registry guarded the look-up, not the call:
SIGSEGV). Prints ``RESULT`` and a JSON object of what each call answered; the host must
survive to print it.
"""

from __future__ import annotations

import ctypes
import json
import shutil
import sys
import tempfile
import threading
import zipfile
from pathlib import Path

from fmpy import calloc, read_model_description
from fmpy import free as free_memory
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

V = ctypes.c_void_p


def main() -> None:
    path = sys.argv[1]
    md = read_model_description(path)
    ident = md.coSimulation.modelIdentifier
    folder = Path(tempfile.mkdtemp(prefix="quadfmu é%41#?x "))
    zipfile.ZipFile(path).extractall(folder)
    reals = {v.name: v.valueReference for v in md.modelVariables if v.type == "Real"}
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    got: dict[str, object] = {}

    def run(slave: FMU2Slave, steps: int = 20) -> list[float]:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        for k in range(steps):
            slave.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
        return list(slave.getReal(outputs))

    slave = FMU2Slave(guid=md.guid, unzipDirectory=str(folder), modelIdentifier=ident,
                      instanceName="odd folder")
    slave.instantiate()  # FMPy passes the folder as a file URI, every odd character %-encoded
    got["uri"] = Path(folder).as_uri()
    got["run in the odd folder"] = run(slave)
    lib, comp = slave.dll, slave.component
    vr = (ctypes.c_uint * 1)(outputs[0])
    for _ in range(10):
        got["get String"] = lib.fmi2GetString(comp, vr, 1, (ctypes.c_char_p * 1)())
        got["set String"] = lib.fmi2SetString(comp, vr, 1, (ctypes.c_char_p * 1)(b"x"))
    reserved = (ctypes.c_uint * 1)(0x7FFFFFF0)
    got["set FMI 3.0's start-time reference"] = lib.fmi2SetReal(comp, reserved, 1, (ctypes.c_double * 1)(1.0))
    got["outputs after the refusals"] = list(slave.getReal(outputs))
    slave.terminate()
    slave.freeInstance()

    inst = lib.fmi2Instantiate
    messages: list[str] = []
    logger = fmi2CallbackLoggerTYPE(
        lambda env, name, status, category, message: messages.append(message.decode()))
    functions = fmi2CallbackFunctions()
    functions.logger = logger
    functions.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    functions.freeMemory = fmi2CallbackFreeMemoryTYPE(free_memory)
    callbacks = ctypes.byref(functions)
    uri = Path(folder, "resources").as_uri().encode()
    for label, args in (("NULL instanceName", (None, 1, md.guid.encode(), uri)),
                        ("NULL fmuResourceLocation", (b"x", 1, md.guid.encode(), None))):
        made = inst(*args, callbacks, 0, 0)
        got[f"instantiate with {label}"] = "instance" if made else "NULL"
        got[f"message for {label}"] = messages[-1] if messages else ""

    # one thread steps, another frees the instance under it
    racer = FMU2Slave(guid=md.guid, unzipDirectory=str(folder), modelIdentifier=ident, instanceName="race")
    racer.instantiate()
    racer.setupExperiment(startTime=0.0)
    racer.enterInitializationMode()
    racer.exitInitializationMode()
    c = racer.component
    step = lib.fmi2DoStep
    step.argtypes, step.restype = [V, ctypes.c_double, ctypes.c_double, ctypes.c_int], ctypes.c_int
    statuses: list[int] = []
    started = threading.Event()

    def stepping() -> None:
        k = 0
        while True:
            s = step(c, k * 1e-3, 1e-3, 1)
            statuses.append(s)
            started.set()
            if s != 0:
                return
            k += 1

    worker = threading.Thread(target=stepping)
    worker.start()
    started.wait()
    free = lib.fmi2FreeInstance
    free.argtypes, free.restype = [V], None
    free(c)
    worker.join()
    got["steps before the free, then the refusal"] = [len(statuses) > 0, statuses[-1]]
    free(c)  # a second free: nothing
    shutil.rmtree(folder, ignore_errors=True)
    got["reals"] = len(reals)
    print("RESULT " + json.dumps(got))


if __name__ == "__main__":
    main()
