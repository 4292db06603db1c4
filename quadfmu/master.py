"""The FMPy-based co-simulation master for ``ssp/quadrotor.ssp`` (or any SSP like it).

It reuses FMPy's SSD reader and FMU classes. Unlike ``fmpy.ssp.simulate_ssp``, it:

* applies the ``.ssv`` parameter sets bound to the components, then the command-line
  overrides (``controller.rho=10``), then start values;
* initializes by propagating outputs to inputs in initialization mode, so the first step
  does not fly with zero thrust;
* counts steps with an integer: t_k = t_0 + k h exactly, so 10 s at 1 ms is 10,000 steps;
* offers Gauss-Seidel in dependency order (default wind, controller, plant: the semantics
  of :mod:`quadfmu.engine`) and Jacobi;
* reads and writes each FMU's values with one call per direction per step, over
  preallocated ctypes buffers;
* turns the FMUs' logging on and shows their messages;
* stops on an FMU error or a non-finite output with a message naming the component, the
  call (or variable) and the time. The rows computed up to that step are kept.

It always terminates and frees the FMUs and removes what it unpacked, also after an error.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import sys
import tempfile
import zipfile
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadfmu.contract import ContractError, check_model_description
from quadfmu.errors import ParameterError, QuadFmuError, SimulationError
from quadfmu.results import Result

GS_ORDER = ("wind", "controller", "plant")
"""Default Gauss-Seidel order of the quadrotor system (components not named here follow)."""

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


class SspError(QuadFmuError):
    """The system description is unreadable, invalid, or refers to something missing."""


@dataclass
class Message:
    """A log message of an FMU."""

    component: str
    status: str
    category: str
    text: str

    def __str__(self) -> str:
        return f"[{self.component}] {self.status.upper()}: {self.text}"


@dataclass
class ComponentSpec:
    """One component of the system, as read from the SSD."""

    name: str
    fmu: Path
    parameters: dict[str, tuple[str, str]] = field(default_factory=dict)
    """name -> (SSV type, value text), from the bound parameter sets."""
    third_party: bool = False
    """True for a plant given with ``--plant``: parameters it lacks are skipped, not refused."""


@dataclass
class SystemSpec:
    components: list[ComponentSpec]
    connections: list[tuple[str, str, str, str]]
    start_time: float
    stop_time: float | None
    step: float | None
    workdir: Path


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _read_experiment(ssd_xml: bytes, source: str) -> tuple[float, float | None, float | None]:
    """startTime, stopTime and the OSP baseStepSize of the SSD's DefaultExperiment."""
    from lxml import etree

    try:
        root = etree.fromstring(ssd_xml)
    except etree.XMLSyntaxError as err:
        raise SspError(f"{source}: SystemStructure.ssd is not well-formed XML: {err}") from None
    start, stop, step = 0.0, None, None
    for el in root:
        if _local(el.tag) != "DefaultExperiment":
            continue
        try:
            start = float(el.get("startTime", "0"))
            stop = float(el.get("stopTime")) if el.get("stopTime") is not None else None
            for sub in el.iter():
                if _local(sub.tag) == "FixedStepAlgorithm" and sub.get("baseStepSize"):
                    step = float(sub.get("baseStepSize"))
        except ValueError as err:
            raise SspError(f"{source}: DefaultExperiment has an unreadable number: {err}") from None
    return start, stop, step


def read_system(ssp: str | Path, plant_fmu: str | Path | None = None) -> SystemSpec:
    """Read and check an ``.ssp``; unpack it into a temporary folder (``workdir``)."""
    from fmpy.ssp.ssd import read_ssd

    ssp = Path(ssp)
    if not ssp.exists():
        raise SspError(f"system description {ssp} does not exist (build it with python build_fmus.py)")
    if not zipfile.is_zipfile(ssp):
        raise SspError(f"{ssp} is not an SSP archive (a zip holding SystemStructure.ssd)")
    with zipfile.ZipFile(ssp) as zf:
        if "SystemStructure.ssd" not in zf.namelist():
            raise SspError(f"{ssp} has no SystemStructure.ssd at its root")
        ssd_xml = zf.read("SystemStructure.ssd")
    try:
        ssd = read_ssd(str(ssp), validate=True)
    except SspError:
        raise
    except Exception as err:  # FMPy raises bare exceptions for schema and parse errors
        raise SspError(f"{ssp}: {err}") from None
    start, stop, step = _read_experiment(ssd_xml, str(ssp))
    workdir = Path(tempfile.mkdtemp(prefix="quadfmu_ssp_"))
    try:
        with zipfile.ZipFile(ssp) as zf:
            members = set(zf.namelist())
        components = []
        for el in ssd.system.elements:
            if not el.source:
                raise SspError(f"{ssp}: component {el.name!r} has no source FMU")
            third_party = False
            if plant_fmu is not None and el.name == "plant":
                path = Path(plant_fmu)
                third_party = True
                if not path.is_file():
                    raise SspError(f"--plant: {path} does not exist")
            else:
                member = el.source[2:] if el.source.startswith("./") else el.source
                if member not in members:
                    raise SspError(f"{ssp}: component {el.name!r} refers to {el.source}, "
                                   "which is not in the archive")
                # unpacked straight from the archive: no copy of the .fmu on disk
                path = workdir / f"{el.name}.fmu"
                with zipfile.ZipFile(ssp) as zf:
                    path.write_bytes(zf.read(member))
            params: dict[str, tuple[str, str]] = {}
            for binding in el.parameterBindings:
                prefix = binding.prefix or ""
                for pset in binding.parameterValues:
                    for p in pset.parameters:
                        name = p.name[len(prefix):] if prefix and p.name.startswith(prefix) else p.name
                        params[name] = (p.type, p.value)
            components.append(ComponentSpec(el.name, path, params, third_party))
        names = {c.name for c in components}
        connections = []
        for c in ssd.system.connections:
            for end in (c.startElement, c.endElement):
                if end not in names:
                    raise SspError(f"{ssp}: connection {c.startElement}.{c.startConnector} -> "
                                   f"{c.endElement}.{c.endConnector} names an unknown element {end!r}")
            connections.append((c.startElement, c.startConnector, c.endElement, c.endConnector))
    except BaseException:
        shutil.rmtree(workdir, ignore_errors=True)
        raise
    return SystemSpec(components, connections, start, stop, step, workdir)


def _typed(kind: str, text: Any, where: str) -> Any:
    try:
        if kind == "Real":
            value = float(text)
            if not math.isfinite(value):
                raise ValueError(text)
            return value
        if kind in ("Integer", "Enumeration"):
            number = float(text)
            if number != int(number):
                raise ValueError(text)
            return int(number)
        if kind == "Boolean":
            if isinstance(text, bool):
                return text
            t = str(text).strip().lower()
            if t in ("true", "1"):
                return True
            if t in ("false", "0"):
                return False
            raise ValueError(text)
    except (TypeError, ValueError):
        raise ParameterError(f"{where} expects a {kind}, got {text!r}") from None
    raise ParameterError(f"{where} has type {kind}, which the master cannot set")


class _Component:
    """A loaded, instantiated FMU and its preallocated buffers."""

    def __init__(self, spec: ComponentSpec, tmp: Path) -> None:
        from fmpy import extract, platform, read_model_description

        self.name = spec.name
        self.spec = spec
        if not zipfile.is_zipfile(spec.fmu):
            raise SspError(f"{spec.name}: {spec.fmu} is not an FMU (not a zip archive)")
        # this platform's binary only: the others need not be decompressed
        own = f"binaries/{platform}/"
        self.unzipdir = Path(extract(
            str(spec.fmu), unzipdir=tempfile.mkdtemp(dir=tmp),
            include=lambda n: not n.startswith("binaries/") or n.startswith(own)))
        try:
            self.md = read_model_description(str(self.unzipdir), validate=False)
        except Exception as err:  # FMPy raises bare exceptions
            raise SspError(f"{spec.name}: cannot read the model description of {spec.fmu}: {err}") from None
        if self.md.coSimulation is None:
            raise SspError(f"{spec.name}: {spec.fmu} does not support co-simulation")
        self.var = {v.name: v for v in self.md.modelVariables}
        self.slave = None
        self.instantiated = False
        self.initialized = False
        self.failed = False

    def instantiate(self) -> None:
        from fmpy.fmi2 import FMU2Slave

        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=str(self.unzipdir),
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=self.name)
        try:
            self.slave.instantiate(callbacks=_shared_callbacks(), loggingOn=True)
        except Exception as err:
            cause = err.__cause__ or err.__context__
            detail = f" ({type(cause).__name__}: {cause})" if cause is not None else ""
            raise SimulationError(f"{self.name}: fmi2Instantiate failed: {err}{detail}") from None
        self.instantiated = True

    def buffers(self, outputs: list[str], inputs: list[str]) -> None:
        from fmpy.fmi2 import fmi2Real, fmi2ValueReference

        self.out_names = outputs
        self.in_names = inputs
        n, m = len(outputs), len(inputs)
        self.out_vrs = (fmi2ValueReference * n)(*[self.var[v].valueReference for v in outputs])
        self.out_vals = (fmi2Real * n)()
        self.in_vrs = (fmi2ValueReference * m)(*[self.var[v].valueReference for v in inputs])
        self.in_vals = (fmi2Real * m)()
        self.n_out, self.n_in = n, m

    def set_value(self, name: str, value: Any) -> None:
        from fmpy.fmi2 import fmi2Boolean, fmi2Integer, fmi2Real, fmi2ValueReference

        v = self.var[name]
        vr = (fmi2ValueReference * 1)(v.valueReference)
        if v.type == "Real":
            self.slave.fmi2SetReal(self.slave.component, vr, 1, (fmi2Real * 1)(value))
        elif v.type in ("Integer", "Enumeration"):
            self.slave.fmi2SetInteger(self.slave.component, vr, 1, (fmi2Integer * 1)(value))
        elif v.type == "Boolean":
            self.slave.fmi2SetBoolean(self.slave.component, vr, 1, (fmi2Boolean * 1)(int(value)))
        else:
            raise ParameterError(f"{self.name}.{name} has type {v.type}, which the master cannot set")

    def close(self) -> None:
        if self.slave is not None and self.instantiated:
            if self.initialized and not self.failed:
                try:
                    self.slave.terminate()
                except Exception:  # noqa: S110 - cleaning up after whatever happened
                    pass
            try:
                # fmi2FreeInstance only: FMPy's freeInstance also dlcloses the library, and a
                # PythonFMU library may still own Python objects (a profiler's references to
                # its functions crashed the interpreter at exit that way); it stays loaded.
                self.slave.fmi2FreeInstance(self.slave.component)
                # and release PythonFMU's interpreter handle now (see release_pythonfmu_libraries)
                getattr(self.slave.dll, "finalizePythonInterpreter", lambda: None)()
            except Exception:  # noqa: S110
                pass
            self.instantiated = False


_active_logger: Callable[[Message], None] | None = None
_callbacks_singleton: Any = None
_logger_thunk: Any = None


def _dispatch(component: Any, instance: bytes, status: int, category: bytes, message: bytes) -> None:
    text = message.decode("utf-8", "replace") if message else ""
    cat = category.decode("utf-8", "replace") if category else ""
    sender = instance.decode("utf-8", "replace") if instance else "?"
    label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
    msg = Message(sender, label, cat, text)
    if _active_logger is not None:
        _active_logger(msg)
    elif label != "ok":
        print(str(msg), file=sys.stderr)


def _shared_callbacks() -> Any:
    """One callback structure for every FMU this process instantiates, kept for its lifetime.

    FMPy's native logger proxy formats the variadic message, and keeps a single global pointer
    to the Python logger registered last. So a structure per instance would leave that pointer
    dangling once the instance is gone. It is re-registered on every call, because anything else
    in the process (``fmpy.simulate_fmu(logger=...)``) may have pointed the proxy elsewhere
    meanwhile. Messages are routed by instance name to the run under way (``_active_logger``)."""
    global _callbacks_singleton, _logger_thunk
    from fmpy.fmi2 import fmi2CallbackLoggerTYPE

    if _callbacks_singleton is None:
        from fmpy.fmi1 import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
        )

        callbacks = fmi2CallbackFunctions()
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        _logger_thunk = fmi2CallbackLoggerTYPE(_dispatch)
        _callbacks_singleton = callbacks
    # addLoggerProxy stores the logger it finds and puts itself in its place: hand it ours
    _callbacks_singleton.logger = _logger_thunk
    try:
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(_callbacks_singleton))
    except Exception:  # noqa: S110 - without the proxy, messages arrive unformatted
        pass
    return _callbacks_singleton


def release_pythonfmu_libraries() -> int:
    """Empty the interpreter handle of every PythonFMU binary still mapped in this process.

    PythonFMU 0.7.0 binaries corrupt the heap at process exit. Their static destructor frees
    a ``shared_ptr`` to their interpreter state, and then their exported
    ``finalizePythonInterpreter`` destructor function decrements the freed block. A process
    that loads many copies (one per FMU and run: libcosim, ``fmpy.simulate_fmu``) then aborts
    at exit now and then. Calling ``finalizePythonInterpreter`` once the instances are gone
    empties the pointer first. In a Python host this is harmless: the interpreter belongs to
    the host. The master does it for each FMU it frees. Call this at exit (``atexit``) in a
    process that loads PythonFMU binaries by other means. Returns how many were released."""
    import os

    try:
        maps = Path("/proc/self/maps").read_text().splitlines()
    except OSError:
        return 0
    paths = {parts[5].removesuffix(" (deleted)") for parts in (line.split(maxsplit=5) for line in maps)
             if len(parts) == 6}
    released = 0
    for path in sorted(p for p in paths if p.endswith(".so") and "/binaries/" in p):
        try:
            # a new handle on an already loaded library: it also pins the library, since
            # ctypes never dlcloses, so a host that unloads it later (libcosim, when an
            # execution is destroyed) no longer can
            lib = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_NOW)
        except OSError:
            continue
        finalize = getattr(lib, "finalizePythonInterpreter", None)
        if finalize is not None:
            finalize()
            _pinned.append(lib)
            released += 1
    return released


_pinned: list[Any] = []
"""PythonFMU libraries kept loaded by :func:`release_pythonfmu_libraries`."""


def guard_fmpy_unload() -> None:
    """Keep FMPy from unloading PythonFMU binaries in this process.

    ``FMU.freeInstance``, which ``fmpy.simulate_fmu`` calls, dlcloses the library. A PythonFMU
    0.7.0 binary must not be unloaded from a process whose interpreter goes on running:
    * the unload frees its interpreter handle twice (see :func:`release_pythonfmu_libraries`);
    * Python objects made through the unloaded code may outlive it.

    Either way the heap is corrupted, and a later fmi2Instantiate crashes now and then (seen
    here under load, in CI). After this call, FMPy's ``freeLibrary`` calls the binary's
    ``finalizePythonInterpreter`` and leaves the library loaded, as the master does. Libraries
    without that export are unloaded as before. Idempotent."""
    from fmpy import fmi1

    original = fmi1._FMU.freeLibrary
    if getattr(original, "_quadfmu_guarded", False):
        return

    def free_library(self: Any) -> None:
        finalize = getattr(self.dll, "finalizePythonInterpreter", None)
        if finalize is None:
            original(self)
        else:
            finalize()

    free_library._quadfmu_guarded = True  # type: ignore[attr-defined]
    fmi1._FMU.freeLibrary = free_library


def _order(names: list[str], connections: list[tuple[str, str, str, str]]) -> list[str]:
    """Gauss-Seidel order: GS_ORDER where it applies; then sources first, SSD order after."""
    if set(GS_ORDER) <= set(names):
        return list(GS_ORDER) + [n for n in names if n not in GS_ORDER]
    fed = {b for _, _, b, _ in connections}
    return [n for n in names if n not in fed] + [n for n in names if n in fed]


def simulate_system(ssp: str | Path, stop_time: float | None = None, step: float | None = None,
                    parameters: Mapping[str, Any] | None = None,
                    plant_fmu: str | Path | None = None, algorithm: str = "gauss-seidel",
                    record: Iterable[str] | None = None, record_every: int = 1,
                    progress: Callable[[int, int], None] | None = None,
                    logger: Callable[[Message], None] | None = None,
                    start_time: float | None = None) -> Result:
    """Run the system of an SSP and return the recorded outputs (see the module docstring).

    ``parameters`` are overrides ``{"controller.rho": "10", ...}`` applied after the .ssv
    sets. ``record`` selects columns (``plant.theta``, ...; default: every Real output).
    ``logger`` receives every FMU message (default: warnings and errors go to stderr).
    Time is ``start_time + k * step``; both default to the SSD's DefaultExperiment."""
    from quadfmu.engine import step_count

    if algorithm not in ("gauss-seidel", "jacobi"):
        raise ParameterError(f"algorithm must be gauss-seidel or jacobi, got {algorithm!r}")
    if record_every < 1:
        raise ParameterError(f"record_every must be >= 1, got {record_every!r}")
    messages: list[Message] = []

    def on_message(msg: Message) -> None:
        messages.append(msg)
        if logger is not None:
            logger(msg)
        elif msg.status not in ("ok",):
            print(str(msg), file=sys.stderr)

    system = read_system(ssp, plant_fmu)
    components: list[_Component] = []
    result: Result | None = None
    global _active_logger
    _active_logger = on_message
    try:
        t0 = system.start_time if start_time is None else float(start_time)
        stop = stop_time if stop_time is not None else system.stop_time
        h = step if step is not None else system.step
        if stop is None or h is None:
            raise SspError(f"{ssp}: no stop time or step size in its DefaultExperiment; "
                           "give --stop-time and --step")
        n_steps = step_count(t0, stop, h)
        for spec in system.components:
            components.append(_Component(spec, system.workdir))
        by_name = {c.name: c for c in components}
        # the contract, for a plant brought from elsewhere
        for c in components:
            if c.spec.third_party:
                report = check_model_description(c.md, c.name)
                if not report.ok:
                    listing = "\n  - ".join(report.mismatches)
                    raise ContractError(
                        f"--plant {c.spec.fmu} does not meet the plant contract of "
                        f"docs/interface.md:\n  - {listing}", report.mismatches)
        # connections must name real variables of the right causality and type
        consumers: dict[str, list[tuple[str, str, str]]] = {c.name: [] for c in components}
        for a, ac, b, bc in system.connections:
            for comp, var, causality in ((a, ac, "output"), (b, bc, "input")):
                v = by_name[comp].var.get(var)
                if v is None:
                    raise SspError(f"connection {a}.{ac} -> {b}.{bc}: {comp} "
                                   f"({by_name[comp].spec.fmu.name}) has no variable {var!r}")
                if v.causality != causality or v.type != "Real":
                    raise SspError(f"connection {a}.{ac} -> {b}.{bc}: {comp}.{var} is a "
                                   f"{v.type} {v.causality}, a Real {causality} is needed")
            consumers[b].append((bc, a, ac))
        # recorded and exchanged outputs, in model-description order
        wanted = set(record) if record is not None else None
        if wanted is not None:
            known = {f"{c.name}.{v.name}" for c in components for v in c.md.modelVariables
                     if v.causality == "output" and v.type == "Real"}
            unknown = sorted(wanted - known - {"time"})
            if unknown:
                raise ParameterError(f"cannot record {', '.join(unknown)}: not a Real output; "
                                     f"outputs: {', '.join(sorted(known))}")
        needed = {(a, ac) for a, ac, _, _ in system.connections}
        recorded: list[tuple[_Component, int]] = []
        for c in components:
            outs = [v.name for v in c.md.modelVariables if v.causality == "output" and v.type == "Real"
                    and (wanted is None or f"{c.name}.{v.name}" in wanted or (c.name, v.name) in needed)]
            c.buffers(outs, [bc for bc, _, _ in consumers[c.name]])
        for c in components:
            for i, name in enumerate(c.out_names):
                if wanted is None or f"{c.name}.{name}" in wanted:
                    recorded.append((c, i))
            c.sources = [(by_name[a], by_name[a].out_names.index(ac)) for _, a, ac in consumers[c.name]]
        columns = ["time"] + [f"{c.name}.{c.out_names[i]}" for c, i in recorded]
        result = Result(columns, meta={"engine": "fmpy", "algorithm": algorithm, "step": h,
                                       "stop_time": stop, "ssp": str(ssp), "log": messages})
        # parameters: .ssv sets, then overrides
        values: dict[str, dict[str, Any]] = {c.name: {} for c in components}
        skipped: list[str] = []
        for c in components:
            for name, (_kind, text) in c.spec.parameters.items():
                v = c.var.get(name)
                if v is None or v.causality not in ("parameter", "input"):
                    if c.spec.third_party:
                        skipped.append(f"{c.name}.{name}")
                        continue
                    raise SspError(f"{c.name}: the parameter set names {name!r}, which "
                                   f"{c.spec.fmu.name} has not as a parameter")
                values[c.name][name] = _typed(v.type, text, f"{c.name}.{name}")
        connected_inputs = {(b, bc) for _, _, b, bc in system.connections}
        for key, text in (parameters or {}).items():
            comp, _, name = key.partition(".")
            if comp not in by_name or not name:
                raise ParameterError(f"parameter {key!r}: no component {comp!r}; components: "
                                     f"{', '.join(by_name)}")
            c = by_name[comp]
            v = c.var.get(name)
            if v is None or v.causality not in ("parameter", "input"):
                if c.spec.third_party:
                    skipped.append(key)
                    continue
                known = sorted(x.name for x in c.md.modelVariables if x.causality == "parameter")
                raise ParameterError(f"unknown parameter {key!r}; {comp} has: {', '.join(known)}")
            if (comp, name) in connected_inputs:
                raise ParameterError(f"{key} is a connected input: its value comes from the connection")
            values[comp][name] = _typed(v.type, text, key)
        if skipped:
            print(f"quadfmu: {len(skipped)} parameter(s) the plant FMU lacks were skipped: "
                  f"{', '.join(skipped)}", file=sys.stderr)
        result.meta["skipped_parameters"] = skipped
        # instantiate, set parameters, initialize with output -> input propagation
        call = "fmi2Instantiate"
        current = components[0]
        try:
            for c in components:
                current = c
                call = "fmi2Instantiate"
                c.instantiate()
                call = "fmi2Set* (parameters)"
                for name, value in values[c.name].items():
                    c.set_value(name, value)
                call = "fmi2SetupExperiment"
                c.slave.setupExperiment(startTime=t0)
                call = "fmi2EnterInitializationMode"
                c.slave.enterInitializationMode()
                c.initialized = True
            order = [by_name[n] for n in _order([c.name for c in components], system.connections)]
            for _ in range(len(components) + 1):
                before = [tuple(c.out_vals) for c in order]
                for c in order:
                    current = c
                    _set_inputs(c)
                    call = "fmi2GetReal (initialization)"
                    c.slave.fmi2GetReal(c.slave.component, c.out_vrs, c.n_out, c.out_vals)
                if before == [tuple(c.out_vals) for c in order]:
                    break
            for c in order:
                current = c
                call = "fmi2ExitInitializationMode"
                c.slave.exitInitializationMode()
                call = "fmi2GetReal"
                c.slave.fmi2GetReal(c.slave.component, c.out_vrs, c.n_out, c.out_vals)
                _check_finite(c, t0)
        except SimulationError:
            current.failed = True
            raise
        except Exception as err:
            current.failed = True
            raise SimulationError(_describe(current, call, t0, err, messages), result=result) from None
        result.rows.append((t0,) + tuple(c.out_vals[i] for c, i in recorded))
        _loop(order, recorded, result, t0, h, n_steps, algorithm == "jacobi", record_every,
              progress, messages)
    except SimulationError as err:
        if err.result is None:
            err.result = result
        raise
    finally:
        for c in components:
            c.close()
        _active_logger = None
        for c in components:
            shutil.rmtree(c.unzipdir, ignore_errors=True)
        shutil.rmtree(system.workdir, ignore_errors=True)
    return result


def _set_inputs(c: _Component) -> None:
    if c.n_in:
        vals = c.in_vals
        for i, (src, j) in enumerate(c.sources):
            vals[i] = src.out_vals[j]
        c.slave.fmi2SetReal(c.slave.component, c.in_vrs, c.n_in, vals)


def _check_finite(c: _Component, t: float) -> None:
    for name, value in zip(c.out_names, c.out_vals):
        if not math.isfinite(value):
            c.failed = True
            raise SimulationError(f"{c.name}: output {name} is {value!r} at t = {t!r} s")


def _describe(c: _Component, call: str, t: float, err: Exception, messages: list[Message]) -> str:
    text = f"{c.name}: {call} failed at t = {t!r} s: {err}"
    own = [m for m in messages if m.component == c.name and m.status != "ok"]
    if own:
        text += "\n" + "\n".join(f"  {m}" for m in own[-5:])
    elif not own:
        text += f"\n  ({c.name} logged nothing)"
    return text


def _loop(order: list[_Component], recorded: list[tuple[_Component, int]], result: Result,
          t0: float, h: float, n: int, jacobi: bool, record_every: int,
          progress: Callable[[int, int], None] | None, messages: list[Message]) -> None:
    """The stepping loop: raw ctypes calls over preallocated buffers, status checked here.

    After each fmi2GetReal the buffer is copied once into a Python list (``buf[:]``, one C
    call), and the exchange, the finiteness check and the recording all work on those lists:
    indexing a ctypes array from Python costs several times more."""
    index = {id(c): k for k, c in enumerate(order)}
    latest: list[list[float]] = [c.out_vals[:] for c in order]
    plan = []
    for k, c in enumerate(order):
        dll = c.slave.dll
        links = _runs([(index[id(src)], j) for src, j in c.sources])
        plan.append((k, c, c.slave.component, dll.fmi2SetReal, dll.fmi2DoStep, dll.fmi2GetReal,
                     c.in_vrs, c.in_vals, c.n_in, c.out_vrs, c.out_vals, c.n_out, links))
    rows = result.rows
    # recording: whole components in column order are concatenated; otherwise by index
    comps_in_columns = []
    for c, i in recorded:
        if not comps_in_columns or comps_in_columns[-1][0] is not c:
            comps_in_columns.append((c, []))
        comps_in_columns[-1][1].append(i)
    whole = all(idx == list(range(c.n_out)) for c, idx in comps_in_columns)
    rec_whole = [index[id(c)] for c, _ in comps_in_columns]
    rec_pick = [(index[id(c)], i) for c, i in recorded]
    isfinite = math.isfinite
    t = t0
    c = order[0]
    call = "fmi2DoStep"
    status = 0
    # The two branches repeat the gather-set-check lines on purpose: a helper function per
    # component and step would add a Python call to the hottest loop of every run.
    try:
        for step_no in range(n):
            t = t0 + step_no * h
            if jacobi:
                for _k, c, comp, set_real, _, _, in_vrs, in_vals, n_in, _, _, _, links in plan:  # noqa: B007
                    if n_in:
                        vals = []
                        for s, a, b in links:
                            vals += latest[s][a:b]
                        in_vals[:] = vals
                        call = "fmi2SetReal"
                        status = set_real(comp, in_vrs, n_in, in_vals)
                        if status > 1:
                            raise _FmiCallError(call, status)
                for _k, c, comp, _, do_step, _, _, _, _, _, _, _, _ in plan:  # noqa: B007
                    call = "fmi2DoStep"
                    status = do_step(comp, t, h, 1)
                    if status > 1:
                        raise _FmiCallError(call, status)
                for k, c, comp, _, _, get_real, _, _, _, out_vrs, out_vals, n_out, _ in plan:
                    call = "fmi2GetReal"
                    status = get_real(comp, out_vrs, n_out, out_vals)
                    if status > 1:
                        raise _FmiCallError(call, status)
                    vals = latest[k] = out_vals[:]
                    if not isfinite(sum(vals)):
                        _check_finite(c, t + h)
            else:
                for (k, c, comp, set_real, do_step, get_real, in_vrs, in_vals, n_in, out_vrs,
                     out_vals, n_out, links) in plan:
                    if n_in:
                        vals = []
                        for s, a, b in links:
                            vals += latest[s][a:b]
                        in_vals[:] = vals
                        call = "fmi2SetReal"
                        status = set_real(comp, in_vrs, n_in, in_vals)
                        if status > 1:
                            raise _FmiCallError(call, status)
                    call = "fmi2DoStep"
                    status = do_step(comp, t, h, 1)
                    if status > 1:
                        raise _FmiCallError(call, status)
                    call = "fmi2GetReal"
                    status = get_real(comp, out_vrs, n_out, out_vals)
                    if status > 1:
                        raise _FmiCallError(call, status)
                    vals = latest[k] = out_vals[:]
                    if not isfinite(sum(vals)):
                        _check_finite(c, t + h)
            if (step_no + 1) % record_every == 0:
                row = [t0 + (step_no + 1) * h]
                if whole:
                    for k in rec_whole:
                        row += latest[k]
                else:
                    row += [latest[k][i] for k, i in rec_pick]
                rows.append(tuple(row))
            if progress is not None and step_no % 1000 == 0:
                progress(step_no, n)
    except _FmiCallError as failed:
        c.failed = True
        label = _STATUS[failed.status] if 0 <= failed.status < len(_STATUS) else str(failed.status)
        raise SimulationError(_describe(c, failed.call, t, RuntimeError(f"status {label}"),
                                        messages), result=result) from None
    except SimulationError as err:
        err.result = result
        raise
    if progress is not None:
        progress(n, n)


def _runs(links: list[tuple[int, int]]) -> list[tuple[int, int, int]]:
    """[(source, index), ...] -> [(source, start, stop), ...] merging consecutive indices of
    one source, so the inputs are gathered with a few list slices."""
    runs: list[list[int]] = []
    for src, j in links:
        if runs and runs[-1][0] == src and runs[-1][2] == j:
            runs[-1][2] = j + 1
        else:
            runs.append([src, j, j + 1])
    return [(a, b, c) for a, b, c in runs]


class _FmiCallError(Exception):
    def __init__(self, call: str, status: int) -> None:
        super().__init__(call)
        self.call = call
        self.status = status


def simulate_open_loop(fmu: str | Path, inputs: Callable[[float], Mapping[str, float]],
                       stop_time: float, step: float, parameters: Mapping[str, Any] | None = None,
                       name: str = "plant", record: Iterable[str] | None = None,
                       start_time: float = 0.0, skip_missing_parameters: bool = False,
                       logger: Callable[[Message], None] | None = None) -> Result:
    """Run one FMU with its inputs given by ``inputs(t) -> {name: value}``, sampled at each
    communication point t_k and held over the step (the master's semantics).

    Columns are ``<name>.<output>`` for every Real output (or those in ``record``).
    ``parameters`` maps variable names (no component prefix) to values; with
    ``skip_missing_parameters`` names the FMU lacks are skipped and listed in
    ``result.meta["skipped_parameters"]``, otherwise refused."""
    from quadfmu.engine import step_count

    global _active_logger
    n_steps = step_count(start_time, stop_time, step)
    messages: list[Message] = []

    def on_message(msg: Message) -> None:
        messages.append(msg)
        if logger is not None:
            logger(msg)
        elif msg.status != "ok":
            print(str(msg), file=sys.stderr)

    workdir = Path(tempfile.mkdtemp(prefix="quadfmu_open_"))
    comp: _Component | None = None
    result: Result | None = None
    _active_logger = on_message
    try:
        path = Path(fmu)
        if not path.is_file():
            raise SspError(f"FMU {path} does not exist")
        comp = _Component(ComponentSpec(name, path), workdir)
        first = inputs(start_time)
        in_names = list(first)
        for n in in_names:
            v = comp.var.get(n)
            if v is None or v.causality != "input" or v.type != "Real":
                raise SspError(f"{name}: {path.name} has no Real input {n!r}")
        outs = [v.name for v in comp.md.modelVariables if v.causality == "output" and v.type == "Real"]
        if record is not None:
            wanted = list(record)
            missing = [r for r in wanted if r not in outs]
            if missing:
                raise ParameterError(f"{name}: cannot record {', '.join(missing)}: not a Real output")
            outs = wanted
        comp.buffers(outs, in_names)
        values, skipped = {}, []
        for key, text in (parameters or {}).items():
            v = comp.var.get(key)
            if v is None or v.causality not in ("parameter", "input"):
                if skip_missing_parameters:
                    skipped.append(key)
                    continue
                known = sorted(x.name for x in comp.md.modelVariables if x.causality == "parameter")
                raise ParameterError(f"unknown parameter {key!r} of {path.name}; known: {', '.join(known)}")
            values[key] = _typed(v.type, text, f"{name}.{key}")
        result = Result(["time"] + [f"{name}.{o}" for o in outs],
                        meta={"engine": "fmpy-open-loop", "fmu": str(path), "log": messages,
                              "skipped_parameters": skipped})
        slave = None
        call, t = "fmi2Instantiate", start_time
        try:
            comp.instantiate()
            slave = comp.slave
            call = "fmi2Set* (parameters)"
            for key, value in values.items():
                comp.set_value(key, value)
            call = "fmi2SetupExperiment"
            slave.setupExperiment(startTime=start_time)
            call = "fmi2EnterInitializationMode"
            slave.enterInitializationMode()
            comp.initialized = True
            call = "fmi2SetReal (initialization)"
            comp.in_vals[:] = [float(first[n]) for n in in_names]
            slave.fmi2SetReal(slave.component, comp.in_vrs, comp.n_in, comp.in_vals)
            call = "fmi2ExitInitializationMode"
            slave.exitInitializationMode()
            call = "fmi2GetReal"
            slave.fmi2GetReal(slave.component, comp.out_vrs, comp.n_out, comp.out_vals)
            _check_finite(comp, t)
            result.rows.append((start_time,) + tuple(comp.out_vals[:]))
            for k in range(n_steps):
                t = start_time + k * step
                u = inputs(t)
                call = "fmi2SetReal"
                comp.in_vals[:] = [float(u[n]) for n in in_names]
                slave.fmi2SetReal(slave.component, comp.in_vrs, comp.n_in, comp.in_vals)
                call = "fmi2DoStep"
                slave.fmi2DoStep(slave.component, t, step, 1)
                call = "fmi2GetReal"
                slave.fmi2GetReal(slave.component, comp.out_vrs, comp.n_out, comp.out_vals)
                vals = comp.out_vals[:]
                if not math.isfinite(sum(vals)):
                    _check_finite(comp, t + step)
                result.rows.append((start_time + (k + 1) * step,) + tuple(vals))
        except SimulationError as err:
            comp.failed = True
            err.result = result
            raise
        except Exception as err:
            comp.failed = True
            raise SimulationError(_describe(comp, call, t, err, messages), result=result) from None
    finally:
        if comp is not None:
            comp.close()
        _active_logger = None
        shutil.rmtree(workdir, ignore_errors=True)
    return result
