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

import contextlib
import ctypes
import math
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from quadfmu.fmi.running.checks import check_experiment, preflight
from quadfmu.fmi.running.instance import (
    FLOAT_TYPES,
    STATUS,
    Component,
    Message,
    MessageLog,
    is_echo,
    route_messages,
    typed_value,
)
from quadfmu.fmi.running.ssp import ComponentSpec, SspError, SystemSpec, read_system
from quadfmu.fmi.shared.contract import (
    MODE,
    ContractError,
    check_model_description,
    plant_parameter,
    unit_warning,
)
from quadfmu.interrupt import STOP, Interrupted, check, on_hard_stop, shielded, stop_on_signals, watched
from quadfmu.models.errors import ParameterError, SimulationError
from quadfmu.results import Recorder, Result

GS_ORDER = ("wind", "position", "sensors", "controller", "plant")
"""Default Gauss-Seidel order of the quadrotor systems (the flight system's outer loop
``position`` samples before the controller; components not named here follow)."""


def _order(names: list[str], connections: list[tuple[str, str, str, str]]) -> list[str]:
    """Gauss-Seidel order: GS_ORDER where it applies; then sources first, SSD order after."""
    if {"wind", "controller", "plant"} <= set(names):
        return [n for n in GS_ORDER if n in names] + [n for n in names if n not in GS_ORDER]
    fed = {b for _, _, b, _ in connections}
    return [n for n in names if n not in fed] + [n for n in names if n in fed]


@stop_on_signals()
def simulate_system(ssp: str | Path, stop_time: float | None = None, step: float | None = None,
                    parameters: Mapping[str, Any] | None = None,
                    plant_fmu: str | Path | None = None, algorithm: str = "gauss-seidel",
                    record: Iterable[str] | None = None, record_every: int = 1,
                    progress: Callable[[int, int], None] | None = None,
                    logger: Callable[[Message], None] | None = None,
                    start_time: float | None = None, strict: bool = False,
                    recorder: Recorder | None = None, quiet_skips: bool = False,
                    step_timeout: float | None = None, run_timeout: float | None = None,
                    messages_file: str | Path | None = None, stop_at: float | None = None) -> Result | None:
    """Run the system of an SSP and return the recorded outputs (see the module docstring).

    ``parameters`` are overrides ``{"controller.rho": "10", ...}`` applied after the .ssv
    sets. ``record`` selects columns (``plant.theta``, ...; default: every Real output).
    The values go to ``recorder`` (default: one that keeps everything in memory); the
    result is what it keeps (None if it keeps nothing).
    ``logger`` receives every FMU message (default: warnings and errors go to stderr).
    Time is ``start_time + k * step``; both default to the SSD's DefaultExperiment.
    An FMU input neither connected nor given a value is warned about (``strict``: refused).
    A SIGINT or SIGTERM stops the run at the next communication point with
    :class:`~quadfmu.interrupt.Interrupted` (the partial result in its ``result``).
    Parameters of the system's sets that a ``plant_fmu`` lacks are skipped and listed on
    stderr (``quiet_skips``: only in ``meta["skipped_parameters"]``, for a caller that says
    it once itself).
    ``step_timeout`` and ``run_timeout`` (s, wall time) bound one FMU call and the whole run:
    past either the run stops with :class:`RunTimeoutError` naming the component, the call and
    the time (:func:`quadfmu.interrupt.watched`); ``stop_at`` (a ``time.monotonic()``) stops it
    the same way at an end of the caller's own, never ending the process. The FMUs' messages
    are kept in a :class:`~quadfmu.fmi.running.instance.MessageLog` (bounded; every one also to
    ``messages_file``)."""
    _check_request(algorithm, record_every)
    messages = MessageLog(messages_file)

    def on_message(msg: Message) -> None:
        echo = is_echo(msg, messages)
        messages.append(msg)
        if logger is not None:
            logger(msg)
        elif msg.status not in ("ok",) and not echo and not STOP[0]:  # after Ctrl-C: no FMU at fault
            print(str(msg), file=sys.stderr)

    recorder = recorder if recorder is not None else Recorder()
    system = read_system(ssp, plant_fmu)
    components: list[Component] = []
    route_messages(on_message)
    try:
        t0, stop, h, n_steps = _timing(system, ssp, start_time, stop_time, step)
        for spec in system.components:
            components.append(Component(spec, system.workdir))
        by_name = {c.name: c for c in components}
        _check_contracts(components, quiet_skips)
        consumers = _check_connections(system, by_name)
        recorded = _wire(system, components, by_name, consumers, record)
        columns = ["time"] + [f"{c.name}.{c.out_names[i]}" for c, i in recorded]
        meta: dict[str, Any] = {"engine": "fmpy", "algorithm": algorithm, "step": h,
                                "start_time": t0, "stop_time": stop, "record_every": record_every,
                                "ssp": str(ssp), "log": messages, "fmi": fmi_versions(components)}
        if plant_fmu is not None:
            meta["plant"] = str(plant_fmu)
        values, skipped = _parameter_values(system, components, by_name, parameters)
        preflight(components, system, values, set(parameters or {}), t0, stop, h, algorithm, strict)
        if skipped and not quiet_skips:
            print(f"quadfmu: {len(skipped)} parameter(s) the plant FMU lacks were skipped: "
                  f"{', '.join(skipped)}", file=sys.stderr)
        meta["skipped_parameters"] = skipped
        meta["parameters"] = {f"{comp}.{name}": value for comp, vals in values.items()
                              for name, value in vals.items()}
        check("before the run")
        recorder.start(columns, meta, _signals(recorded))
        folders = [system.workdir] + [c.unzipdir for c in components]
        with hard_stop(recorder, folders), \
                watched(where, step_timeout, run_timeout, expired_error, stop_at) as expired:
            order = _start(system, components, values, t0, messages, None, Component.instantiate)
            recorder.record(t0, [c.out_vals[i] for c, i in recorded])
            _loop(order, recorded, recorder.record, t0, h, n_steps, algorithm == "jacobi",
                  record_every, progress, messages, expired)
        recorder.finish()
    except BaseException as err:
        recorder.stopped_by(err)  # partial files, the partial result in err.result
        raise
    finally:
        messages.close()
        with shielded():  # a second Ctrl-C waits until the FMUs are freed and the folders gone
            for c in components:
                c.close()
            route_messages(None)
            for c in components:
                shutil.rmtree(c.unzipdir, ignore_errors=True)
            shutil.rmtree(system.workdir, ignore_errors=True)
    return recorder.result


class RunTimeoutError(SimulationError):
    """A run or one of its FMU calls took longer than its wall-time limit (``--step-timeout``,
    ``--run-timeout``): the FMU hangs or is far slower than the limit allows. The command ends
    on it (exit 1); it is never a verdict on what the FMU computed."""

    limit = ""
    """Which limit expired: ``--step-timeout`` (one FMU call), ``--run-timeout`` (the run) or
    ``stop_at`` (the caller's own end of the run)."""


def expired_error(limit: str, seconds: float, text: str) -> RunTimeoutError:
    """The error of an expired limit; ``text`` says where the run was (:func:`where`)."""
    if limit == "--step-timeout":
        err = RunTimeoutError(f"{text}: the call did not return within {seconds:g} s ({limit})")
    elif limit == "stop_at":
        err = RunTimeoutError(f"the run was stopped at the end its caller set, {seconds:.3g} s after "
                              f"it started; it was in {text}")
    else:
        err = RunTimeoutError(f"the run did not finish within {seconds:g} s ({limit}); it was in {text}")
    err.limit = limit
    return err


_WATCHED: dict[Any, tuple[str, str, str, str]] = {}
"""Code object of each function that calls the FMUs -> the names of its locals holding the
component, the call, the time and the step (:func:`where`)."""


def where(frame: Any) -> tuple[Any, str] | None:
    """Where a run is, from the innermost frame of its thread (quadfmu.interrupt.watched):
    ``((frame, step, call, component), "plant: fmi2DoStep at t = 0.5 s")``, or None outside
    the functions that call the FMUs. Read only by the watchdog, a few times a second: the
    stepping loop pays nothing for it."""
    while frame is not None:
        names = _WATCHED.get(frame.f_code)
        if names is not None:
            loc = frame.f_locals
            comp, call, t = loc.get(names[0]), loc.get(names[1]), loc.get(names[2])
            name = getattr(comp, "name", "?")
            at = f" at t = {t!r} s" if isinstance(t, float) else ""
            return (id(frame), loc.get(names[3]), call, name), f"{name}: {call}{at}"
        frame = frame.f_back
    return None


@contextlib.contextmanager
def hard_stop(recorder: Recorder, folders: Iterable[Path]) -> Iterator[None]:
    """While the block runs, the watchdog that must end the process (a call that never returns)
    first finishes ``recorder``'s files as partial and removes ``folders``."""
    folders = list(folders)

    def stop(err: BaseException) -> str | None:
        recorder.stopped_by(err)
        for folder in folders:
            shutil.rmtree(folder, ignore_errors=True)
        if recorder.outputs:
            return f"wrote {recorder.outputs[0]} ({recorder.rows} rows, up to there)"
        return None

    with on_hard_stop(stop):
        yield


def fmi_versions(components: list[Component]) -> str:
    """The FMI version(s) of a system's FMUs, as a run's metadata says them: ``3.0``, ``2.0``,
    or ``2.0+3.0`` for a mixed system."""
    return "+".join(sorted({"3.0" if c.fmi3 else "2.0" for c in components}))


def _signals(recorded: list[tuple[Component, int]]) -> dict[str, tuple[str, str]]:
    """(unit, description) of each recorded column, from the model descriptions."""
    out = {}
    for c, i in recorded:
        v = c.var[c.out_names[i]]
        out[f"{c.name}.{v.name}"] = (v.unit or "", v.description or "")
    return out


def _check_request(algorithm: str, record_every: int) -> None:
    if algorithm not in ("gauss-seidel", "jacobi"):
        raise ParameterError(f"algorithm must be gauss-seidel or jacobi, got {algorithm!r}")
    if record_every < 1:
        raise ParameterError(f"record_every must be >= 1, got {record_every!r}")


def _timing(system: SystemSpec, ssp: str | Path, start_time: float | None, stop_time: float | None,
            step: float | None) -> tuple[float, float, float, int]:
    """Start time, stop time, step and step count of a run: as given, else the SSD's."""
    from quadfmu.engine import step_count

    t0 = system.start_time if start_time is None else float(start_time)
    stop = stop_time if stop_time is not None else system.stop_time
    h = step if step is not None else system.step
    if stop is None or h is None:
        raise SspError(f"{ssp}: no stop time or step size in its DefaultExperiment; "
                       "give --stop-time and --step")
    check_experiment(t0, stop, h, f"given, or in {ssp}'s DefaultExperiment")
    return t0, stop, h, step_count(t0, stop, h)


def _check_contracts(components: list[Component], quiet: bool = False) -> None:
    """The contract, for a plant brought from elsewhere; a warning naming the signals it
    declares without a unit (unless ``quiet``)."""
    for c in components:
        if c.spec.third_party:
            report = check_model_description(c.md, c.name)
            if not report.ok:
                listing = "\n  - ".join(report.mismatches)
                raise ContractError(
                    f"--plant {c.spec.fmu} does not meet the plant contract of "
                    f"docs/interface.md:\n  - {listing}", report.mismatches)
            warning = unit_warning(report, f"--plant {c.spec.fmu.name}")
            if warning and not quiet:
                print(f"quadfmu: warning: {warning}", file=sys.stderr)


def _check_connections(system: SystemSpec, by_name: Mapping[str, Component]
                       ) -> dict[str, list[tuple[str, str, str]]]:
    """Connections must name real variables of the right causality and type; returns, per
    component, its connected inputs and their sources ``(input, source, output)``."""
    consumers: dict[str, list[tuple[str, str, str]]] = {name: [] for name in by_name}
    for a, ac, b, bc in system.connections:
        for comp, var, causality in ((a, ac, "output"), (b, bc, "input")):
            v = by_name[comp].var.get(var)
            if v is None:
                raise SspError(f"connection {a}.{ac} -> {b}.{bc}: {comp} "
                               f"({by_name[comp].spec.fmu.name}) has no variable {var!r}")
            if v.causality != causality or v.type not in FLOAT_TYPES:
                raise SspError(f"connection {a}.{ac} -> {b}.{bc}: {comp}.{var} is a "
                               f"{v.type} {v.causality}, a Real {causality} is needed")
        consumers[b].append((bc, a, ac))
    return consumers


def _wire(system: SystemSpec, components: list[Component], by_name: Mapping[str, Component],
          consumers: Mapping[str, list[tuple[str, str, str]]], record: Iterable[str] | None
          ) -> list[tuple[Component, int]]:
    """Recorded and exchanged outputs, in model-description order: the buffers of every
    component and the sources of its inputs; returns the recorded ``(component, index)``."""
    wanted = set(record) if record is not None else None
    if wanted is not None:
        known = {f"{c.name}.{v.name}" for c in components for v in c.md.modelVariables
                 if v.causality == "output" and v.type in FLOAT_TYPES}
        unknown = sorted(wanted - known - {"time"})
        if unknown:
            raise ParameterError(f"cannot record {', '.join(unknown)}: not a Real output; "
                                 f"outputs: {', '.join(sorted(known))}")
    needed = {(a, ac) for a, ac, _, _ in system.connections}
    recorded: list[tuple[Component, int]] = []
    for c in components:
        outs = [v.name for v in c.md.modelVariables if v.causality == "output" and v.type in FLOAT_TYPES
                and (wanted is None or f"{c.name}.{v.name}" in wanted or (c.name, v.name) in needed)]
        c.buffers(outs, [bc for bc, _, _ in consumers[c.name]])
    for c in components:
        for i, name in enumerate(c.out_names):
            if wanted is None or f"{c.name}.{name}" in wanted:
                recorded.append((c, i))
        c.sources = [(by_name[a], by_name[a].out_names.index(ac)) for _, a, ac in consumers[c.name]]
    return recorded


def _parameter_values(system: SystemSpec, components: list[Component], by_name: Mapping[str, Component],
                      parameters: Mapping[str, Any] | None) -> tuple[dict[str, dict[str, Any]], list[str]]:
    """Parameters: the .ssv sets, then the overrides, typed; and the names a third-party plant
    lacks (skipped)."""
    values: dict[str, dict[str, Any]] = {c.name: {} for c in components}
    skipped: list[str] = []
    for c in components:
        for name, (_kind, text) in c.spec.parameters.items():
            v = c.var.get(name)
            if v is None or v.causality not in ("parameter", "input"):
                if c.spec.third_party:
                    _check_mode(c, name, text)
                    skipped.append(f"{c.name}.{name}")
                    continue
                raise SspError(f"{c.name}: the parameter set names {name!r}, which "
                               f"{c.spec.fmu.name} has not as a parameter")
            values[c.name][name] = typed_value(
                v.type, text, f"{c.name}.{name} (in {c.spec.origin.get(name, 'its parameter set')})")
    connected_inputs = {(b, bc) for _, _, b, bc in system.connections}
    for key, text in (parameters or {}).items():
        comp, _, name = key.partition(".")
        if comp not in by_name or not name:
            raise ParameterError(f"parameter {key!r}: no component {comp!r}; components: "
                                 f"{', '.join(by_name)}")
        c = by_name[comp]
        v = c.var.get(name)
        if v is None or v.causality not in ("parameter", "input"):
            known = sorted(x.name for x in c.md.modelVariables if x.causality == "parameter")
            row = plant_parameter(name) if c.spec.third_party else None
            hint = (f" (a {row.kind} parameter of the plant contract this plant does not have: "
                    "docs/interface.md)" if row is not None else "")
            raise ParameterError(f"unknown parameter {key!r}{hint}; {c.spec.fmu.name} has: "
                                 f"{', '.join(known) or 'no parameters'}")
        if (comp, name) in connected_inputs:
            raise ParameterError(f"{key} is a connected input: its value comes from the connection")
        values[comp][name] = typed_value(v.type, text, key)
    return values, skipped


def _check_mode(c: Component, name: str, text: str) -> None:
    """A system that sets a mode parameter (``on_stand``) that a third-party plant lacks to a
    value other than what the plant without it is (docs/interface.md) cannot run it."""
    row = plant_parameter(name)
    if row is None or row.kind != MODE:
        return
    value = str(text).strip().lower() in ("true", "1")
    if value != row.off:
        where = c.spec.origin.get(name, "its parameter set")
        raise ParameterError(
            f"this system sets {c.name}.{name} = {str(text).lower()} ({where}), and --plant "
            f"{c.spec.fmu.name} has no {name}: a plant without it behaves as {name} = "
            f"{str(row.off).lower()} (docs/interface.md), so it cannot be run here; for free "
            "flight run ssp/quadrotor_flight.ssp")


def _start(system: SystemSpec, components: list[Component], values: Mapping[str, Mapping[str, Any]],
           t0: float, messages: list[Message], result: Result | None,
           make_ready: Callable[[Component], None]) -> list[Component]:
    """Bring each component to life with ``make_ready`` (fmi2Instantiate), set its parameters,
    initialize with output -> input propagation; returns the Gauss-Seidel order."""
    by_name = {c.name: c for c in components}
    call = "fmi2Instantiate"
    current = components[0]
    try:
        for c in components:
            current = c
            call = "fmi2Instantiate"
            make_ready(c)
            call = "fmi2Set* (parameters)"
            for name, value in values[c.name].items():
                c.set_value(name, value)
            call = "fmi3EnterInitializationMode" if c.fmi3 else "fmi2SetupExperiment"
            c.setup_experiment(t0)
            call = f"{c.prefix}EnterInitializationMode"
            c.enter_initialization_mode()
            c.initialized = True
        order = [by_name[n] for n in _order([c.name for c in components], system.connections)]
        for _ in range(len(components) + 1):
            before = [tuple(c.out_vals) for c in order]
            for c in order:
                current = c
                _set_inputs(c)
                call = f"{c.get_call} (initialization)"
                c.read_outputs()
            if before == [tuple(c.out_vals) for c in order]:
                break
        for c in order:
            current = c
            call = f"{c.prefix}ExitInitializationMode"
            c.slave.exitInitializationMode()
            call = c.get_call
            c.read_outputs()
            _check_finite(c, t0)
    except SimulationError:
        current.failed = True
        raise
    except Exception as err:
        current.failed = True
        raise SimulationError(_describe(current, call, t0, err, messages), result=result) from None
    return order


def _set_inputs(c: Component) -> None:
    if c.n_in:
        vals = c.in_vals
        for i, (src, j) in enumerate(c.sources):
            vals[i] = src.out_vals[j]
        c.write_inputs()


def _check_finite(c: Component, t: float) -> None:
    for name, value in zip(c.out_names, c.out_vals):
        if not math.isfinite(value):
            c.failed = True
            raise SimulationError(f"{c.name}: output {name} is {value!r} at t = {t!r} s")


def _describe(c: Component, call: str, t: float, err: Exception, messages: MessageLog | list[Message]) -> str:
    text = f"{c.name}: {call} failed at t = {t!r} s: {err}"
    kept = list(messages)
    own = [m for i, m in enumerate(kept) if m.component == c.name and m.status != "ok"
           and not is_echo(m, kept[:i])]
    if own:
        text += "\n" + "\n".join(f"  {m}" for m in own[-5:])
    elif not own:
        text += f"\n  ({c.name} logged nothing)"
    return text


def run_loop(order: list[Any], recorded: list[tuple[Any, int]], record: Callable[[float, list[float]], None],
             start_time: float, step: float, n_steps: int, *, jacobi: bool = False, record_every: int = 1,
             progress: Callable[[int, int], None] | None = None,
             messages: MessageLog | list[Message] | None = None) -> None:
    """The master's stepping loop, as :func:`simulate_system` runs it, over ``order``: components
    that are in step mode, stepped in that order (Gauss-Seidel; ``jacobi``: all inputs set
    first), ``n_steps`` steps of ``step`` from ``start_time``. Every ``record_every`` steps
    ``record(t, row)`` gets the outputs ``recorded`` names ((component, output index) pairs);
    ``progress(step_no, n_steps)`` is called every 1000 steps. A failed call raises
    :class:`SimulationError` naming it (``messages``: what the FMUs logged, for that text).

    A component is a :class:`quadfmu.fmi.running.instance.Component` or any object with the attributes
    the loop reads: ``raw_calls(clock, h)`` (the set, step and get functions with their
    arguments; ``clock`` is the ``ctypes.c_double`` of the communication point), ``in_vals``,
    ``n_in``, ``out_vals``, ``n_out``, ``out_names``, ``sources`` ((component, output index) per input),
    ``name``, ``set_call``, ``get_call``, ``prefix`` and ``failed``. So benchmarks time the
    master's own work over FMI functions that do nothing (benchmarks/bench_system.py)."""
    _loop(order, recorded, record, start_time, step, n_steps, jacobi, record_every, progress,
          [] if messages is None else messages)


def _loop(order: list[Component], recorded: list[tuple[Component, int]],
          record: Callable[[float, list[float]], None],
          t0: float, h: float, n: int, jacobi: bool, record_every: int,
          progress: Callable[[int, int], None] | None, messages: MessageLog | list[Message],
          expired: list[BaseException | None] | None = None) -> None:
    """The stepping loop: raw ctypes calls over preallocated buffers, status checked here.

    After each fmi2GetReal the buffer is copied once into a Python list (``buf[:]``, one C
    call), and the exchange, the finiteness check and the recording all work on those lists:
    indexing a ctypes array from Python costs several times more."""
    index = {id(c): k for k, c in enumerate(order)}
    latest: list[list[float]] = [c.out_vals[:] for c in order]
    plan = []
    clock = ctypes.c_double(t0)  # the communication point, passed to every fmi2DoStep
    for k, c in enumerate(order):
        # the raw ctypes calls of FMI 2.0 or 3.0 with their arguments prebuilt (Component.raw_calls)
        set_real, set_args, do_step, step_args, get_real, get_args = c.raw_calls(clock, h)
        links = _runs([(index[id(src)], j) for src, j in c.sources])
        plan.append((k, c, step_args, set_real, set_args, do_step, get_real, get_args,
                     c.in_vals, c.n_in, c.out_vals, (c.set_call, f"{c.prefix}DoStep", c.get_call),
                     links))
    stop = STOP
    expired = expired if expired is not None else [None]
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
    call = "DoStep"
    status = 0
    # The two branches repeat the gather-set-check lines on purpose: a helper function per
    # component and step would add a Python call to the hottest loop of every run.
    try:
        for step_no in range(n):
            t = t0 + step_no * h
            clock.value = t
            if stop[0] or expired[0]:
                raise _halt(stop, expired, t)
            if jacobi:
                for _k, c, _, set_real, set_args, _, _, _, in_vals, n_in, _, calls, links in plan:  # noqa: B007
                    if n_in:
                        vals = []
                        for s, a, b in links:
                            vals += latest[s][a:b]
                        in_vals[:] = vals
                        call = calls[0]
                        status = set_real(*set_args)
                        if status > 1:
                            raise _FmiCallError(call, status)
                for _k, c, step_args, _, _, do_step, _, _, _, _, _, calls, _ in plan:  # noqa: B007
                    call = calls[1]
                    status = do_step(*step_args)
                    if status > 1:
                        raise _FmiCallError(call, status)
                for k, c, _, _, _, _, get_real, get_args, _, _, out_vals, calls, _ in plan:
                    call = calls[2]
                    status = get_real(*get_args)
                    if status > 1:
                        raise _FmiCallError(call, status)
                    vals = latest[k] = out_vals[:]
                    if not isfinite(sum(vals)):
                        _check_finite(c, t + h)
            else:
                for (k, c, step_args, set_real, set_args, do_step, get_real, get_args, in_vals, n_in,
                     out_vals, calls, links) in plan:
                    if n_in:
                        vals = []
                        for s, a, b in links:
                            vals += latest[s][a:b]
                        in_vals[:] = vals
                        call = calls[0]
                        status = set_real(*set_args)
                        if status > 1:
                            raise _FmiCallError(call, status)
                    call = calls[1]
                    status = do_step(*step_args)
                    if status > 1:
                        raise _FmiCallError(call, status)
                    call = calls[2]
                    status = get_real(*get_args)
                    if status > 1:
                        raise _FmiCallError(call, status)
                    vals = latest[k] = out_vals[:]
                    if not isfinite(sum(vals)):
                        _check_finite(c, t + h)
            if (step_no + 1) % record_every == 0:
                if whole:
                    row = []
                    for k in rec_whole:
                        row += latest[k]
                else:
                    row = [latest[k][i] for k, i in rec_pick]
                record(t0 + (step_no + 1) * h, row)
            if progress is not None and step_no % 1000 == 0:
                progress(step_no, n)
    except _FmiCallError as failed:
        c.failed = True
        if stop[0] or expired[0]:  # a Ctrl-C raised inside the FMU's Python code fails the call
            raise _halt(stop, expired, t) from None
        label = STATUS[failed.status] if 0 <= failed.status < len(STATUS) else str(failed.status)
        raise SimulationError(_describe(c, failed.call, t, RuntimeError(f"status {label}"),
                                        messages)) from None
    if progress is not None:
        progress(n, n)


def _halt(stop: list[int], expired: list[BaseException | None], t: float) -> BaseException:
    """What ends a run whose flag is up: the user's signal first, else the expired limit."""
    if stop[0]:
        return Interrupted(stop[0], f"at t = {t!r} s")
    err = expired[0]
    assert err is not None
    return err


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


@stop_on_signals()
def simulate_open_loop(fmu: str | Path, inputs: Callable[[float], Mapping[str, float]],
                       stop_time: float, step: float, parameters: Mapping[str, Any] | None = None,
                       name: str = "plant", record: Iterable[str] | None = None,
                       start_time: float = 0.0, skip_missing_parameters: bool = False,
                       logger: Callable[[Message], None] | None = None,
                       recorder: Recorder | None = None, step_timeout: float | None = None,
                       run_timeout: float | None = None, stop_at: float | None = None) -> Result | None:
    """Run one FMU with its inputs given by ``inputs(t) -> {name: value}``, sampled at each
    communication point t_k and held over the step (the master's semantics).

    Columns are ``<name>.<output>`` for every Real output (or those in ``record``).
    ``parameters`` maps variable names (no component prefix) to values; with
    ``skip_missing_parameters`` names the FMU lacks are skipped and listed in
    ``result.meta["skipped_parameters"]``, otherwise refused. A SIGINT or SIGTERM, the
    time limits and ``stop_at`` act as in :func:`simulate_system`."""
    from quadfmu.engine import step_count

    n_steps = step_count(start_time, stop_time, step)
    messages = MessageLog()

    def on_message(msg: Message) -> None:
        messages.append(msg)
        if logger is not None:
            logger(msg)
        elif msg.status != "ok":
            print(str(msg), file=sys.stderr)

    recorder = recorder if recorder is not None else Recorder()
    workdir = Path(tempfile.mkdtemp(prefix="quadfmu_open_"))
    comp: Component | None = None
    route_messages(on_message)
    try:
        path = Path(fmu)
        if not path.is_file():
            raise SspError(f"FMU {path} does not exist")
        comp = Component(ComponentSpec(name, path), workdir)
        first = inputs(start_time)
        in_names = list(first)
        for n in in_names:
            v = comp.var.get(n)
            if v is None or v.causality != "input" or v.type not in FLOAT_TYPES:
                raise SspError(f"{name}: {path.name} has no Real input {n!r}")
        outs = [v.name for v in comp.md.modelVariables if v.causality == "output" and v.type in FLOAT_TYPES]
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
            values[key] = typed_value(v.type, text, f"{name}.{key}")
        recorder.start(["time"] + [f"{name}.{o}" for o in outs],
                       {"engine": "fmpy-open-loop", "fmu": str(path), "log": messages,
                        "skipped_parameters": skipped, "step": step, "start_time": start_time,
                        "stop_time": stop_time, "parameters": values},
                       {f"{name}.{o}": (comp.var[o].unit or "", comp.var[o].description or "")
                        for o in outs})
        with hard_stop(recorder, [workdir]), \
                watched(where, step_timeout, run_timeout, expired_error, stop_at) as expired:
            _open_loop(comp, inputs, in_names, first, values, recorder.record, start_time, step, n_steps,
                       messages, expired)
        recorder.finish()
    except BaseException as err:
        recorder.stopped_by(err)
        raise
    finally:
        with shielded():
            if comp is not None:
                comp.close()
            route_messages(None)
            shutil.rmtree(workdir, ignore_errors=True)
    return recorder.result


def _open_loop(comp: Component, inputs: Callable[[float], Mapping[str, float]], in_names: list[str],
               first: Mapping[str, float], values: Mapping[str, Any],
               record: Callable[[float, list[float]], None],
               start_time: float, step: float, n_steps: int, messages: MessageLog,
               expired: list[BaseException | None]) -> None:
    """The open loop's calls, from fmi2Instantiate to the last step (see simulate_open_loop)."""
    slave = None
    call, t, k = f"{comp.prefix}Instantiate", start_time, -1
    try:
        comp.instantiate()
        slave = comp.slave
        call = f"{comp.prefix}Set* (parameters)"
        for key, value in values.items():
            comp.set_value(key, value)
        call = comp.setup_experiment(start_time)
        call = f"{comp.prefix}EnterInitializationMode"
        comp.enter_initialization_mode()
        comp.initialized = True
        call = f"{comp.set_call} (initialization)"
        comp.in_vals[:] = [float(first[n]) for n in in_names]
        comp.write_inputs()
        call = f"{comp.prefix}ExitInitializationMode"
        slave.exitInitializationMode()
        call = comp.get_call
        comp.read_outputs()
        _check_finite(comp, t)
        record(start_time, comp.out_vals[:])
        for k in range(n_steps):
            t = start_time + k * step
            if STOP[0] or expired[0]:
                raise _halt(STOP, expired, t)
            u = inputs(t)
            call = comp.set_call
            comp.in_vals[:] = [float(u[n]) for n in in_names]
            comp.write_inputs()
            call = f"{comp.prefix}DoStep"
            comp.do_step(t, step)
            call = comp.get_call
            comp.read_outputs()
            vals = comp.out_vals[:]
            if not math.isfinite(sum(vals)):
                _check_finite(comp, t + step)
            record(start_time + (k + 1) * step, vals)
    except SimulationError:
        comp.failed = True
        raise
    except Exception as err:
        comp.failed = True
        if STOP[0] or expired[0]:  # a Ctrl-C raised inside the FMU's Python code fails the call
            raise _halt(STOP, expired, t) from None
        raise SimulationError(_describe(comp, call, t, err, messages)) from None


_WATCHED[_loop.__code__] = ("c", "call", "t", "step_no")
_WATCHED[_start.__code__] = ("current", "call", "t0", "call")
_WATCHED[_open_loop.__code__] = ("comp", "call", "t", "k")
