"""Drive one FMU through a fixed script of FMI 2.0 calls and print a transcript (JSON).

    python direct_calls_driver.py FMU

The script covers what the native loader serves directly (quadfmu/fmi/native/pyslave.h) and
what surrounds it: steps with inputs set and outputs read, refusals of each served call (an
output set, an unknown value reference read, a step at the wrong time, a NaN input that puts
the slave in its error state), the two status values of the last step, a category filter on
the log, fmi2Reset and steps after it, an FMU state saved and restored. The transcript holds
every call's status, every value read (as hex, bit for bit) and every message logged, in
order, and whether the loader served the calls directly (``qfmuDirectCalls``). Run it with and
without ``QUADFMU_DIRECT_CALLS=0``: the transcripts must be equal but for that flag.
"""

from __future__ import annotations

import ctypes
import json
import shutil
import sys

from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2Boolean,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Real,
)

events: list = []


def main() -> None:
    path = sys.argv[1]
    md = read_model_description(path)
    unzipped = extract(path)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="inst")

    def log(env, name, status, category, message):
        events.append(["log", name.decode(), status, category.decode() if category else None,
                       message.decode()])

    logger = fmi2CallbackLoggerTYPE(log)
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = logger
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    slave.instantiate(callbacks=callbacks, loggingOn=True)
    lib = slave.dll
    comp = slave.component
    direct = lib.qfmuDirectCalls
    direct.argtypes, direct.restype = [ctypes.c_void_p], ctypes.c_int
    events.append(["direct", direct(comp)])

    real = {v.name: v.valueReference for v in md.modelVariables if v.type == "Real"}
    outputs = [real[v.name] for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    inputs = [real[v.name] for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    raw_set, raw_get, raw_step = lib.fmi2SetReal, lib.fmi2GetReal, lib.fmi2DoStep

    def call(label: str, fn, *args) -> int:
        status = fn(*args)
        events.append([label, status])
        return status

    def set_real(vrs: list[int], values: list[float]) -> int:
        n = len(vrs)
        return call("set", raw_set, comp, (ctypes.c_uint * n)(*vrs), n, (fmi2Real * n)(*values))

    def get_real(vrs: list[int]) -> None:
        n = len(vrs)
        out = (fmi2Real * n)()
        if call("get", raw_get, comp, (ctypes.c_uint * n)(*vrs), n, out) == 0:
            events.append(["values", [float(x).hex() for x in out]])

    def step(t: float, h: float = 1e-3) -> int:
        return call("step", raw_step, comp, t, h, 1)

    def statuses() -> None:
        t = fmi2Real()
        done = fmi2Boolean()
        call("realStatus", lib.fmi2GetRealStatus, comp, 2, ctypes.byref(t))  # fmi2LastSuccessfulTime
        events.append(["lastSuccessfulTime", float(t.value).hex()])
        call("booleanStatus", lib.fmi2GetBooleanStatus, comp, 3, ctypes.byref(done))  # fmi2Terminated
        events.append(["terminated", done.value])

    def run(t0: float, steps: int, u: list[float]) -> float:
        t = t0
        for k in range(steps):
            if inputs:
                set_real(inputs, [x * (1.0 + 1e-3 * k) for x in u])
            step(t)
            get_real(outputs)
            t += 1e-3
        return t

    u0 = [1.0 + 0.5 * i for i in range(len(inputs))]
    call("setup", lib.fmi2SetupExperiment, comp, 0, 0.0, 0.0, 0, 0.0)
    statuses()
    call("enter", lib.fmi2EnterInitializationMode, comp)
    get_real(outputs)
    call("exit", lib.fmi2ExitInitializationMode, comp)
    t = run(0.0, 5, u0)
    statuses()
    set_real(outputs[:1], [1.0])           # an output: refused (the slave raises)
    get_real([len(md.modelVariables) + 7])  # no such variable: refused
    get_real([])
    set_real([], [])
    step(t + 1.0)                          # not where the last step ended: refused
    statuses()
    t = run(t, 3, u0)
    state = ctypes.c_void_p()
    call("getState", lib.fmi2GetFMUstate, comp, ctypes.byref(state))
    t_saved = t
    t = run(t, 2, u0)
    call("setState", lib.fmi2SetFMUstate, comp, state)
    run(t_saved, 2, u0)
    call("freeState", lib.fmi2FreeFMUstate, comp, ctypes.byref(state))
    categories = (ctypes.c_char_p * 1)(b"logStatusError")
    call("debugLogging", lib.fmi2SetDebugLogging, comp, 1, 1, categories)
    step(t + 5.0)                          # refused, logged in logStatusError
    if inputs:
        set_real(inputs[:1], [float("nan")])
        step(t_saved + 2e-3)               # a NaN input: the slave's error state
    statuses()
    get_real(outputs)
    call("debugLogging", lib.fmi2SetDebugLogging, comp, 0, 0, None)
    step(t)                                # not logged: logging off
    call("debugLogging", lib.fmi2SetDebugLogging, comp, 1, 0, None)
    call("reset", lib.fmi2Reset, comp)
    events.append(["direct", direct(comp)])
    call("setup", lib.fmi2SetupExperiment, comp, 0, 0.0, 0.0, 0, 0.0)
    call("enter", lib.fmi2EnterInitializationMode, comp)
    call("exit", lib.fmi2ExitInitializationMode, comp)
    run(0.0, 5, u0)
    statuses()
    call("terminate", lib.fmi2Terminate, comp)
    step(5e-3)                             # after fmi2Terminate: refused
    slave.freeInstance()
    shutil.rmtree(unzipped, ignore_errors=True)
    print("TRANSCRIPT " + json.dumps(events))


if __name__ == "__main__":
    main()
