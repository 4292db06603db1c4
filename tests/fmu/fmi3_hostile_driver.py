"""Drive one FMI 3.0 FMU with the calls a careless host makes (the FMI 3.0 side of issue 17).

    python fmi3_hostile_driver.py FMU

Through the FMU's binary with plain ctypes, as a C host calls it: NULL arrays with counts, a
NULL state pointer, a state used by another instance, a state freed twice and used after, a
call on a made-up instance, every kind of call on a freed instance and a second
fmi3FreeInstance; every function pythonfmu3 0.3.4 left unimplemented (31 of them aborted the
host with ``std::logic_error``, fmi3GetContinuousStateDerivatives segfaulted), called with valid
arguments; ten refused fmi3GetString and fmi3GetInt64 calls (pythonfmu3 dropped references on
each and crashed); nValues other than nValueReferences; a stopTime before the startTime; a
wrong and a NULL instantiation token; EnterStepMode, EnterEventMode and GetFMUState after
fmi3Terminate. Then a valid run on the second instance. Prints one line, ``RESULT`` and a
JSON object: each call's status (or "void", or for an instantiation whether it returned an
instance), and the outputs of the valid run. The host must survive to print it.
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
    # what pythonfmu3 left unimplemented, with valid arguments, on a live instance
    u8 = (ctypes.c_uint8 * 8)()
    sizes = (SZ * 1)(1)
    binary = (ctypes.c_char_p * 1)(b"x")
    qualifiers = (ctypes.c_int * 1)()
    for kind in ("Float32", "Int8", "UInt8", "Int16", "UInt16", "UInt32"):
        got[f"get {kind}"] = fn(f"fmi3Get{kind}", V, V, SZ, V, SZ)(a, vr, 1, u8, 1)
        got[f"set {kind}"] = fn(f"fmi3Set{kind}", V, V, SZ, V, SZ)(a, vr, 1, u8, 1)
    got["get Binary"] = fn("fmi3GetBinary", V, V, SZ, V, V, SZ)(a, vr, 1, sizes, binary, 1)
    got["set Binary"] = fn("fmi3SetBinary", V, V, SZ, V, V, SZ)(a, vr, 1, sizes, binary, 1)
    got["get Clock"] = fn("fmi3GetClock", V, V, SZ, V)(a, vr, 1, u8)
    got["set Clock"] = fn("fmi3SetClock", V, V, SZ, V)(a, vr, 1, u8)
    n_dep = SZ()
    got["number of dependencies"] = fn("fmi3GetNumberOfVariableDependencies", V, ctypes.c_uint32, V)(
        a, outputs[0], ctypes.byref(n_dep))
    got["dependencies"] = fn("fmi3GetVariableDependencies", V, ctypes.c_uint32, V, V, V, V, SZ)(
        a, outputs[0], u8, u8, u8, u8, 0)
    for name in ("fmi3GetDirectionalDerivative", "fmi3GetAdjointDerivative"):
        got[name] = fn(name, V, V, SZ, V, SZ, V, SZ, V, SZ)(a, vr, 1, vr, 1, value, 1, value, 1)
    for name in ("fmi3EnterConfigurationMode", "fmi3ExitConfigurationMode", "fmi3EvaluateDiscreteStates",
                 "fmi3EnterContinuousTimeMode", "fmi3EnterEventMode", "fmi3EnterStepMode"):
        got[name] = fn(name, V)(a)
    got["interval decimal"] = fn("fmi3GetIntervalDecimal", V, V, SZ, V, V)(a, vr, 1, value, qualifiers)
    got["interval fraction"] = fn("fmi3GetIntervalFraction", V, V, SZ, V, V, V)(a, vr, 1, u8, u8, qualifiers)
    got["shift decimal"] = fn("fmi3GetShiftDecimal", V, V, SZ, V)(a, vr, 1, value)
    got["shift fraction"] = fn("fmi3GetShiftFraction", V, V, SZ, V, V)(a, vr, 1, u8, u8)
    got["set interval decimal"] = fn("fmi3SetIntervalDecimal", V, V, SZ, V)(a, vr, 1, value)
    got["set interval fraction"] = fn("fmi3SetIntervalFraction", V, V, SZ, V, V)(a, vr, 1, u8, u8)
    got["set shift decimal"] = fn("fmi3SetShiftDecimal", V, V, SZ, V)(a, vr, 1, value)
    got["set shift fraction"] = fn("fmi3SetShiftFraction", V, V, SZ, V, V)(a, vr, 1, u8, u8)
    got["activate partition"] = fn("fmi3ActivateModelPartition", V, ctypes.c_uint32, D)(a, 0, 0.0)
    flags = (B * 6)()
    got["update discrete states"] = fn("fmi3UpdateDiscreteStates", V, V, V, V, V, V, V)(
        a, flags, flags, flags, flags, flags, value)
    got["completed integrator step"] = fn("fmi3CompletedIntegratorStep", V, B, V, V)(a, False, flags, flags)
    got["set time"] = fn("fmi3SetTime", V, D)(a, 0.0)
    for name in ("fmi3SetContinuousStates", "fmi3GetContinuousStateDerivatives", "fmi3GetEventIndicators",
                 "fmi3GetContinuousStates", "fmi3GetNominalsOfContinuousStates"):
        got[name] = fn(name, V, V, SZ)(a, value, 1)
    for name in ("fmi3GetNumberOfEventIndicators", "fmi3GetNumberOfContinuousStates"):
        got[name] = fn(name, V, V)(a, ctypes.byref(n_dep))
    got["output derivatives"] = fn("fmi3GetOutputDerivatives", V, V, SZ, V, V, SZ)(
        a, vr, 1, (ctypes.c_int32 * 1)(1), value, 1)
    # refusals that used to drop references, ten times over
    strings = (ctypes.c_char_p * 1)()
    int64 = (ctypes.c_int64 * 1)()
    for _ in range(10):
        got["get String of a Float64"] = fn("fmi3GetString", V, V, SZ, V, SZ)(a, vr, 1, strings, 1)
        got["get Int64 of a Float64"] = fn("fmi3GetInt64", V, V, SZ, V, SZ)(a, vr, 1, int64, 1)
    two = (ctypes.c_uint32 * 2)(outputs[0], outputs[0])
    got["set, nValues is not nValueReferences"] = set_(a, two, 2, value, 1)
    got["get, nValues is not nValueReferences"] = get(a, vr, 1, (D * 2)(), 2)
    got["enter initialization, stopTime before startTime"] = enter(a, False, 0.0, 1.0, True, 0.5)
    # instantiations: a wrong and a NULL token
    inst = fn("fmi3InstantiateCoSimulation", ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p, B, B, B, B, V,
              SZ, V, V, V, restype=V)
    folder = f"{unzipped}/resources".encode()
    for label, token in (("a wrong token", b"{00000000-0000-0000-0000-000000000000}"),
                         ("a NULL token", None)):
        made = inst(b"c", token, folder, False, False, False, False, None, 0, None, None, None)
        got[f"instantiate with {label}"] = "instance" if made else "NULL"
        if made:
            free(V(made))
    # after fmi3Terminate, on the second instance (then reset for the valid run)
    enter(b, False, 0.0, 0.0, False, 0.0)
    exit_init(b)
    terminate(b)
    got["enter step mode after terminate"] = fn("fmi3EnterStepMode", V)(b)
    got["enter event mode after terminate"] = fn("fmi3EnterEventMode", V)(b)
    got["get state after terminate"] = get_state(b, ctypes.byref(V()))
    got["b: reset"] = reset(b)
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
