"""Drive one FMI 3.0 FMU with the calls a careless host makes (the FMI 3.0 side of issue 17).

    python fmi3_hostile_driver.py FMU

Through the FMU's binary with plain ctypes, as a C host calls it: NULL arrays with counts, a
NULL state pointer, a state used by another instance, a state freed twice and used after, a
call on a made-up instance, every kind of call on a freed instance and a second
fmi3FreeInstance. Then a valid run on the second instance. Prints one line, ``RESULT`` and a
JSON object: each call's status (or "void"), and the outputs of the valid run. The host must
survive to print it.
"""

from __future__ import annotations

import ctypes
import json
import shutil
import sys

from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave

V = ctypes.c_void_p
SZ = ctypes.c_size_t
D = ctypes.c_double
B = ctypes.c_bool


def main() -> None:
    path = sys.argv[1]
    md = read_model_description(path)
    unzipped = extract(path)
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Float64"]
    ident = md.coSimulation.modelIdentifier
    slaves = [FMU3Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=ident, instanceName=name)
              for name in ("a", "b")]
    for s in slaves:
        s.instantiate()
    lib = slaves[0].dll
    a, b = V(slaves[0].component), V(slaves[1].component)
    bogus = V(0x1234560)

    def fn(name, *args, restype=ctypes.c_int):
        f = getattr(lib, name)
        f.argtypes, f.restype = list(args), restype
        return f

    get = fn("fmi3GetFloat64", V, V, SZ, V, SZ)
    set_ = fn("fmi3SetFloat64", V, V, SZ, V, SZ)
    get_state = fn("fmi3GetFMUState", V, V)
    set_state = fn("fmi3SetFMUState", V, V)
    free_state = fn("fmi3FreeFMUState", V, V)
    size_state = fn("fmi3SerializedFMUStateSize", V, V, V)
    enter = fn("fmi3EnterInitializationMode", V, B, D, D, B, D)
    exit_init = fn("fmi3ExitInitializationMode", V)
    step = fn("fmi3DoStep", V, D, D, B, V, V, V, V)
    terminate = fn("fmi3Terminate", V)
    reset = fn("fmi3Reset", V)
    free = fn("fmi3FreeInstance", V, restype=None)
    vr = (ctypes.c_uint32 * 1)(outputs[0])
    value = (D * 1)()
    got: dict[str, object] = {}
    got["get, NULL value references"] = get(a, None, 1, value, 1)
    got["get, NULL values"] = get(a, vr, 1, None, 1)
    got["set, NULL values"] = set_(a, vr, 1, None, 1)
    got["get state, NULL pointer"] = get_state(a, None)
    state = V()
    got["get state"] = get_state(a, ctypes.byref(state))
    kept = V(state.value)
    got["set state of another instance"] = set_state(b, state)
    got["set state, NULL"] = set_state(a, None)
    got["state size, NULL size"] = size_state(a, state, None)
    got["set state"] = set_state(a, state)
    got["free state"] = free_state(a, ctypes.byref(state))
    again = V(kept.value)
    got["free state again"] = free_state(a, ctypes.byref(again))
    got["set a freed state"] = set_state(a, kept)
    got["free a NULL state"] = free_state(a, ctypes.byref(V()))
    got["step, made-up instance"] = step(bogus, 0.0, 1e-3, False, None, None, None, None)
    got["get, made-up instance"] = get(bogus, vr, 1, value, 1)
    free(bogus)
    got["free a made-up instance"] = "void"
    free(a)
    got["free"] = "void"
    free(a)
    got["free again"] = "void"
    got["enter initialization, freed"] = enter(a, False, 0.0, 0.0, False, 0.0)
    got["step, freed"] = step(a, 0.0, 1e-3, False, None, None, None, None)
    got["get, freed"] = get(a, vr, 1, value, 1)
    got["terminate, freed"] = terminate(a)
    got["reset, freed"] = reset(a)
    got["get state, freed"] = get_state(a, ctypes.byref(V()))
    # the other instance still runs
    got["b: enter initialization"] = enter(b, False, 0.0, 0.0, False, 0.0)
    got["b: exit initialization"] = exit_init(b)
    for k in range(10):
        got["b: step"] = step(b, k * 1e-3, 1e-3, False, None, None, None, None)
    got["b: get"] = get(b, vr, 1, value, 1)
    got["b: output"] = value[0]
    got["b: terminate"] = terminate(b)
    free(b)
    print("RESULT " + json.dumps(got))
    shutil.rmtree(unzipped, ignore_errors=True)


if __name__ == "__main__":
    main()
