"""The adapter layer shared by every FMU of ``components/``, whatever its FMI version.

A component (``components/<Model>.py``) is a :class:`CoreAdapter` that declares its
variables in one table, ``VARIABLES``: name, causality, variability, start, unit and
description for each. It names its core model class, ``CORE``
(built from the parameter dataclass ``PARAMS``), and implements two methods over it:
``_initial_outputs`` (the outputs at the start time, for initialization mode) and ``_step``
(one communication step). A core with ``get_state``/``set_state`` keeps its state across a
change of tunable parameters and in the FMU state.
The adapter does the FMI bookkeeping, the same for FMI 2.0 and FMI 3.0. Two thin front ends
put it behind a PythonFMU slave class: :mod:`quadfmu.models.slave` (FMI 2.0, PythonFMU 0.7.0)
and :mod:`quadfmu.models.slave3` (FMI 3.0, pythonfmu3 0.3.4). They name their library's
variable types and enums (the adapter registers the table with them, one method for both),
name the FMI calls and states in messages, log through their library and map the method names
their library calls (``get_real``/``get_float64`` ...) onto the adapter's; what only one
version has stays in its front end (FMI 3.0's ``time`` row, read by its ``get_float64``). The
build writes each FMU's entry module, ``class <Model>(<component class>, <front end>)``
(:func:`quadfmu.fmi.making.build.entry_script`), so the table, the model hooks and every rule below are
the same code in both versions. What follows names the FMI 2.0 calls; the FMI 3.0 ones are their
counterparts (``fmi3SetFloat64``, the ``StepMode`` state ...):

* All values live in one list indexed by value reference, which is also the table order. So
  ``fmi2GetReal`` and ``fmi2SetReal`` are one list comprehension each. PythonFMU's default
  path would be one Python call per value.
* **Initialization mode.** Setting a parameter or an input marks the outputs stale, and the
  next read recomputes them. A master can therefore propagate outputs to inputs before the
  first step.
* **Stepping.** Outputs change only in ``doStep``: there is no direct feedthrough, and the
  model description says so. A change of a tunable parameter takes effect at the next step
  and keeps the model's state. A fixed parameter cannot be changed after initialization.
* **FMU state.** ``fmi2GetFMUstate`` saves every value and the core model's complete state:
  integrator, random generator. ``fmi2SetFMUstate`` restores both.
* **Errors** name the variable at fault. The adapter logs them as fmi2Error, then raises;
  PythonFMU then answers fmi2Fatal (which the native loader turns into fmi2Error) and forwards
  the exception text to the importer's logger, which shows it when logging is on.
* **The FMI 2.0 co-simulation state machine** (instantiated -> initializationMode ->
  slaveInitialized -> terminated; error) is enforced: a call the standard does not allow in
  the current state is refused with a logged error naming the call and the state, and
  changes nothing. PythonFMU 0.7.0 can answer only three statuses from Python: fmi2OK,
  fmi2Discard (``do_step`` returned False) and fmi2Fatal (a Python exception); fmi2Error is
  out of reach. So a refused ``fmi2DoStep`` returns False and any other refused call raises;
  the native loader in front of PythonFMU's binary (quadfmu/fmi/making/native/pyfmu_loader.c) turns
  both into fmi2Error (without it, when no C compiler built it, the host sees fmi2Discard or
  fmi2Fatal). Either way the instance stays intact (see :func:`_compensate_pythonfmu`) and
  may still be read, reset or freed. ``fmi2GetReal`` & co. are also allowed in the
  instantiated state (PythonFMU's builder reads the start values so). Each ``fmi2DoStep``
  must start where the last one ended (the start time first), within
  :data:`TIME_TOLERANCE` times max(1, |t|), and take a step in (0, :data:`MAX_STEP_SIZE`]; the
  model description declares that maximum (VendorAnnotations, tool ``quadfmu``).
* **Serialized states** carry the FMU's model name and version; a state of another FMU or
  version is refused whole, before anything is overwritten.

Only the standard library is imported: this module runs inside the FMUs of both versions.
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import json
import math
import weakref
from collections.abc import Callable
from typing import Any, ClassVar, NamedTuple

from .. import __version__
from .clock import TIME_TOLERANCE
from .errors import InputError, ParameterError, QuadFmuError


class Var(NamedTuple):
    """One row of an FMU's variable table."""

    name: str
    causality: str
    """input, output, parameter or calculatedParameter."""
    variability: str
    """continuous, discrete, fixed or tunable."""
    start: float | int | bool | None
    """Start value of inputs and parameters (None for outputs and calculated parameters);
    its Python type sets the FMI type: float -> Real, int -> Integer, bool -> Boolean."""
    unit: str
    """Unit of a Real ('1' for dimensionless; '' for Integer and Boolean)."""
    description: str

    @property
    def kind(self) -> str:
        if isinstance(self.start, bool):
            return "Boolean"
        if isinstance(self.start, int):
            return "Integer"
        return "Real"


def parameter_rows(params: object, specs: dict[str, tuple[str, str, str]]) -> tuple[Var, ...]:
    """Table rows for every field of a parameter dataclass instance, in field order.

    ``specs`` maps each field name to (variability, unit, description); the start is the
    field's value, so the table and the core defaults cannot drift apart. A field without a
    spec, or a spec without a field, raises :class:`ParameterError`."""
    names = [f.name for f in dataclasses.fields(params)]  # type: ignore[arg-type]
    missing = [n for n in names if n not in specs]
    extra = [n for n in specs if n not in names]
    if missing or extra:
        raise ParameterError(f"{type(params).__name__}: no table row for {missing}, "
                             f"rows for unknown fields {extra}")
    return tuple(Var(n, "parameter", specs[n][0], getattr(params, n), specs[n][1], specs[n][2])
                 for n in names)


def signal_rows(causality: str, variability: str, specs: dict[str, tuple[str, str]],
                start: float | None = None, starts: dict[str, float] | None = None) -> tuple[Var, ...]:
    """Table rows of inputs or outputs, in the order of ``specs`` (name -> (unit, description)).

    Each row starts at ``starts[name]`` when given, else at ``start`` (None for outputs)."""
    starts = starts or {}
    return tuple(Var(n, causality, variability, starts.get(n, start), u, d) for n, (u, d) in specs.items())


EULER = ({"a": "phi", "Axis": "Roll", "axis": "roll", "rate": "p"},
         {"a": "theta", "Axis": "Pitch", "axis": "pitch", "rate": "q"},
         {"a": "psi", "Axis": "Yaw", "axis": "yaw", "rate": "r"})
"""The three Euler angles, for :func:`per_axis`: ``{a}`` the angle, ``{Axis}``/``{axis}`` its
word, ``{rate}`` the body rate about the same axis."""
NED = ({"a": "x", "dir": "north"}, {"a": "y", "dir": "east"}, {"a": "z", "dir": "down"})
"""The three NED axes (and body axes: ``{a}_B``), for :func:`per_axis`: ``{a}`` the letter,
``{dir}`` the direction."""
ROTORS = ({"a": "1", "where": "front", "arm": "+x", "spin": "counter-clockwise"},
          {"a": "2", "where": "left", "arm": "-y", "spin": "clockwise"},
          {"a": "3", "where": "rear", "arm": "-x", "spin": "counter-clockwise"},
          {"a": "4", "where": "right", "arm": "+y", "spin": "clockwise"})
"""The four rotors (docs/interface.md), for :func:`per_axis`: ``{a}`` the number, ``{where}`` its
place, ``{arm}`` the body axis its arm points along, ``{spin}`` its sense of rotation seen from
above."""


def per_axis(axes: tuple[dict[str, str], ...], *rows: tuple[str, ...],
             by_row: bool = False) -> dict[str, tuple[str, ...]]:
    """Table specs (name -> fields) of rows that differ only by their axis: each row is a name
    and its fields, ``str.format`` templates over an axis of ``axes`` (:data:`EULER`,
    :data:`NED`). The axes are outermost (``phi_t0, phi_t1, theta_t0 ...``), or with
    ``by_row`` the rows (``phi, theta, psi, phi_dot ...``)."""
    pairs = ([(ax, row) for row in rows for ax in axes] if by_row
             else [(ax, row) for ax in axes for row in rows])
    return {row[0].format(**ax): tuple(f.format(**ax) for f in row[1:]) for ax, row in pairs}


def _as_slice(vrs: tuple[int, ...]) -> slice | None:
    """``slice(a, b)`` if ``vrs`` is the run a, a+1, ..., b-1 (and not empty), else None."""
    if vrs and list(vrs) == list(range(vrs[0], vrs[0] + len(vrs))):
        return slice(vrs[0], vrs[0] + len(vrs))
    return None


_incref = ctypes.pythonapi.Py_IncRef
_incref.argtypes = [ctypes.py_object]
_incref.restype = None


def _compensate_pythonfmu(slave: Any, instance_alive: bool = True) -> None:
    """Balance PythonFMU's extra reference drops before an exception reaches it (PythonFMU
    0.7.0 and pythonfmu3 0.3.4 share this C++ code, ``PySlaveInstance::handle_py_exception``).

    When a Python call of the FMU raises, PythonFMU's ``handle_py_exception`` releases its
    references to the slave's class, the slave and its log queue. ``fmi2FreeInstance`` then
    releases them once more. Each failing instance therefore takes one reference too many
    from the class, which every instance of that model in the process shares. After a few
    errors the class is freed while still in use, and a later ``fmi2Instantiate`` crashes, or
    calls a method of whatever object reused its memory. This was seen in the test suite: an
    ``AttributeError: '_FuncPtr' object has no attribute '_get_log_queue'``, then a
    segmentation fault. One extra reference to each, taken here, is what that second
    release gives back. The project's native loader, which serves the FMUs' calls in place of
    those binaries (quadfmu/fmi/making/native/pyslave.c), drops nothing: it marks the classes it
    instantiates ``_qfmu_native_loader``, and nothing is taken for them."""
    if getattr(type(slave), "_qfmu_native_loader", False):
        return
    _incref(type(slave))
    if instance_alive:
        _incref(slave)
        queue = getattr(slave, "log_queue", None)
        if queue is not None:
            _incref(queue)


_isfinite = math.isfinite
MAX_STEP_SIZE = 10.0
"""Largest communication step an FMU accepts (s); larger ones are refused."""
INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED, ERROR = (
    "instantiated", "initializationMode", "slaveInitialized", "terminated", "error")
STATE_FORMAT = 3
"""Version of the FMU state's layout."""


class StateError(QuadFmuError):
    """An FMI call in a state that does not allow it, or an FMU state of another FMU."""


def _guarded(method: Any) -> Any:
    """Wrap an entry point that PythonFMU calls: see :func:`_compensate_pythonfmu`."""

    @functools.wraps(method)
    def entry(self: Any, *args: Any, **kwargs: Any) -> Any:
        try:
            return method(self, *args, **kwargs)
        except BaseException:
            _compensate_pythonfmu(self)
            raise

    return entry


def _typed_get(kind: str, cast: Callable[[Any], Any]) -> Any:
    """The adapter's ``get_<kind>``: the values of table kind ``kind``, made by ``cast``."""

    @_guarded
    def get(self: CoreAdapter, vrs: list[int]) -> list[Any]:
        return self._get_as(kind, cast, vrs)

    get.__name__ = get.__qualname__ = f"get_{kind.lower()}"
    return get


def _typed_set(op: str, kind: str, cast: Callable[[Any], Any]) -> Any:
    """The adapter's ``set_<kind>`` (``op``): values of table kind ``kind``, made by ``cast``."""

    @_guarded
    def set_(self: CoreAdapter, vrs: list[int], values: list[Any]) -> None:
        self._set_as(op, kind, cast, vrs, values)

    set_.__name__ = set_.__qualname__ = op
    return set_


class CoreAdapter:
    """Base class of the project's components; see the module docstring. A front end mixes in
    its PythonFMU slave class after it (``class M(Component, CoreSlave)``) and sets the
    attributes below."""

    CALLS: ClassVar[dict[str, str]] = {}
    """Adapter operation -> the FMI function a message names (``set_real`` -> ``fmi2SetReal``)."""
    PHASE_NAMES: ClassVar[dict[str, str]] = {}
    """The adapter's states -> the standard's names for them in this FMI version."""
    TYPE_NAMES: ClassVar[dict[str, str]] = {}
    """Table kinds (Real, Integer, Boolean) -> the FMI type names of this version."""
    ERROR_STATUS: ClassVar[Any] = 3
    """The status a refusal is logged with (fmi2Error, fmi3Error)."""
    STEP_DONE: ClassVar[Any] = True
    """What ``do_step`` returns after a step (pythonfmu3: a result that has the attributes its
    binary looks up, so that each step raises no AttributeError inside it)."""
    REFUSED_STEP: ClassVar[Any] = False
    """What ``do_step`` returns when it refuses a step (PythonFMU 0.7.0: False, fmi2Discard)."""
    EXTRA_ROWS: ClassVar[tuple[Var, ...]] = ()
    """Rows a front end declares after the component's table (FMI 3.0: the ``time`` variable)."""
    VARIABLE_TYPES: ClassVar[dict[str, Any]] = {}
    """Table kinds -> the library's variable classes (``Real`` -> PythonFMU's ``Real``, pythonfmu3's
    ``Float64``)."""
    CAUSALITY: ClassVar[Any] = None
    """The library's causality enum (``Fmi2Causality``, ``Fmi3Causality``): a row's causality is
    the member of its name."""
    VARIABILITY: ClassVar[Any] = None
    """The library's variability enum, likewise."""

    VARIABLES: ClassVar[tuple[Var, ...]] = ()
    PARAMS: ClassVar[type] = object
    """The core's parameter dataclass: every ``parameter`` row is one of its fields."""
    CORE: ClassVar[Callable[[Any], Any]]
    """The core model class, built from a ``PARAMS`` instance; available as ``self.core``."""
    INPUTS: ClassVar[tuple[str, ...]] = ()
    """Input names, in the order ``_step`` takes them."""
    OUTPUTS: ClassVar[tuple[str, ...]] = ()
    """Output names, in the order ``_step`` and ``_initial_outputs`` return them."""
    DESCRIPTION: ClassVar[str] = ""
    STARTS: ClassVar[dict[str, Any]] = {}
    """Start values over the table's: an FMU built for one system (the flight's plant, off the
    stand) carries that system's values as its own (``quadfmu.fmi.making.build.entry_script``)."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Check, once per component class, that its table's inputs and outputs are the core's
        ``INPUTS`` and ``OUTPUTS`` in the same order: ``_step`` reads and returns them by
        position, so a row out of place would feed one signal into another."""
        super().__init_subclass__(**kwargs)
        for causality, names in (("input", cls.INPUTS), ("output", cls.OUTPUTS)):
            rows = tuple(v.name for v in cls.VARIABLES if v.causality == causality)
            if rows != tuple(names):
                raise TypeError(f"{cls.__name__}: the table's {causality}s {rows} are not the core's "
                                f"{causality}s {tuple(names)}, in that order")

    def __init__(self, **kwargs: Any) -> None:
        try:
            self._init_table(**kwargs)
        except BaseException:
            _compensate_pythonfmu(self, instance_alive=False)
            raise

    def _init_table(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.author = "quadfmu contributors"
        self.version = __version__
        self.license = "MIT"
        self.description = self.DESCRIPTION
        table = self.VARIABLES + self.EXTRA_ROWS
        self._rows = table
        self._names = tuple(v.name for v in table)
        self._vr = {v.name: i for i, v in enumerate(table)}
        starts = self.STARTS
        self._values: list[Any] = [starts.get(v.name, v.start if v.start is not None else 0.0)
                                   for v in table]
        self._kind_vrs = {k: frozenset(i for i, v in enumerate(table) if v.kind == k)
                          for k in ("Real", "Integer", "Boolean")}
        self._param_vrs = frozenset(i for i, v in enumerate(table) if v.causality == "parameter")
        self._settable_vrs = frozenset(i for i, v in enumerate(table)
                                       if v.causality in ("parameter", "input"))
        self._time_vr = next((i for i, v in enumerate(table) if v.causality == "independent"), None)
        self._fixed_vrs = frozenset(i for i in self._param_vrs if table[i].variability == "fixed")
        self._in_vrs = tuple(self._vr[n] for n in self.INPUTS)
        self._out_vrs = tuple(self._vr[n] for n in self.OUTPUTS)
        # the tables list inputs and outputs as contiguous runs: then a slice moves them
        self._in_slice = _as_slice(self._in_vrs)
        self._out_slice = _as_slice(self._out_vrs)
        real = self._kind_vrs["Real"]
        # fast paths of get_real/set_real (only for contiguous runs of Reals)
        self._in_list = list(self._in_vrs) if (
            self._in_slice is not None and real.issuperset(self._in_vrs)) else None
        # a master that connects only the first inputs (the stand's controller reads no
        # commands) sets that prefix every step: give each prefix the same fast path
        self._in_prefixes = {} if self._in_list is None else {
            n: (self._in_list[:n], slice(self._in_vrs[0], self._in_vrs[0] + n))
            for n in range(1, len(self._in_list))}
        self._out_list = list(self._out_vrs) if (
            self._out_slice is not None and real.issuperset(self._out_vrs)) else None
        self._t_start = 0.0
        self._initializing = True
        self._phase = INSTANTIATED
        self._t_next = 0.0
        self._clock = (0.0, math.nan, 0)  # the steps' own time: base + k * h (do_step)
        self._h_vetted = math.nan  # vet the next step whatever its size
        _LIVE.add(self)
        self._params_dirty = True
        self._stale = True
        self.params: Any = None
        self.core: Any = None
        self._register_table(table)

    # -- front-end hooks -----------------------------------------------------------------
    def _register_table(self, table: tuple[Var, ...]) -> None:
        """Declare every row to the front end's library, value reference = row index, in the
        library's types and enums (:attr:`VARIABLE_TYPES`, :attr:`CAUSALITY`,
        :attr:`VARIABILITY`); only inputs and parameters get a setter."""
        types, causality, variability = self.VARIABLE_TYPES, self.CAUSALITY, self.VARIABILITY
        settable = self._settable_vrs
        for vr, v in enumerate(table):
            self.register_variable(types[v.kind](
                v.name, causality=getattr(causality, v.causality),
                variability=getattr(variability, v.variability), description=v.description,
                getter=lambda vr=vr: self._get(vr),
                setter=(lambda x, vr=vr: self._set_one(vr, x)) if vr in settable else None))

    def _call(self, op: str) -> str:
        return self.CALLS.get(op, op)

    def _phase_name(self, phase: str) -> str:
        return self.PHASE_NAMES.get(phase, phase)

    # -- subclass hooks ------------------------------------------------------------------
    def _configure(self, params: Any, keep_state: bool) -> None:
        """Build the core from ``params``; carry the dynamic state over if asked."""
        old = self.core
        self.core = self.CORE(params)
        if keep_state and old is not None and hasattr(old, "get_state"):
            self.core.set_state(old.get_state())

    def _initial_outputs(self, t: float, inputs: list[float]) -> tuple[float, ...]:
        """The outputs at the start time, before any step (initialization mode); by default
        the core's ``initial(t, inputs)``."""
        return self.core.initial(t, inputs)

    def _step(self, t: float, h: float, inputs: list[float]) -> tuple[float, ...]:
        """Advance from t to t + h; return the outputs after the step; by default the core's
        ``step(t, h, inputs)``."""
        return self.core.step(t, h, inputs)

    def _calculated(self) -> dict[str, float]:
        """Values of calculated parameters, after ``_configure``."""
        return {}

    def _core_state(self) -> Any:
        """The core's dynamic state, JSON-serialisable (None when it has none)."""
        return self.core.get_state() if hasattr(self.core, "get_state") else None

    def _restore_core_state(self, state: Any) -> None:
        """Restore what :meth:`_core_state` returned (through JSON: tuples come back as lists)."""
        if state is not None:
            self.core.set_state(state)

    # -- value access --------------------------------------------------------------------
    def _get(self, vr: int) -> Any:
        if self._stale:
            self._refresh()
        return self._values[vr]

    def _set_one(self, vr: int, value: Any) -> None:
        self._set_many((vr,), (value,))

    def _set_many(self, vrs: Any, values: Any) -> None:
        if not self._settable_vrs.issuperset(vrs):
            bad = next(i for i in vrs if i not in self._settable_vrs)
            what = f"{self._rows[bad].causality} {self._names[bad]}" if 0 <= bad < len(self._names) \
                else f"vr {bad} (no such variable)"
            raise StateError(f"{self.instance_name}: {what} cannot be set; only inputs and parameters can")
        if not self._initializing and not self._fixed_vrs.isdisjoint(vrs):
            name = self._names[next(i for i in vrs if i in self._fixed_vrs)]
            raise ParameterError(f"{self.instance_name}: parameter {name} is fixed; it can only "
                                 "be set before the end of initialization")
        v = self._values
        for vr, x in zip(vrs, values):
            v[vr] = x
        if self._initializing:
            self._stale = True
            if not self._param_vrs.isdisjoint(vrs):
                self._params_dirty = True
        elif not self._param_vrs.isdisjoint(vrs):
            self._params_dirty = True

    def _check_kind(self, kind: str, vrs: Any) -> None:
        allowed = self._kind_vrs[kind]
        if not allowed.issuperset(vrs):
            bad = [self._names[i] if 0 <= i < len(self._names) else f"vr {i}"
                   for i in vrs if i not in allowed]
            raise TypeError(f"{self.instance_name}: {', '.join(bad)} is not of type "
                            f"{self.TYPE_NAMES.get(kind, kind)}")

    # get_real, set_real and do_step catch inline what _guarded would: they run every step
    def get_real(self, vrs: list[int]) -> list[float]:
        try:
            if self._stale:
                self._refresh()
            if vrs == self._out_list:  # the usual call of a master: every output, in order
                return self._values[self._out_slice]
            self._check_kind("Real", vrs)
            v = self._values
            return [v[i] for i in vrs]
        except BaseException:
            _compensate_pythonfmu(self)
            raise

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        try:
            if self._phase is STEPPING:
                if vrs == self._in_list:  # every input, in order
                    self._values[self._in_slice] = values
                    return
                prefix = self._in_prefixes.get(len(vrs))
                if prefix is not None and vrs == prefix[0]:  # the first inputs, in order
                    self._values[prefix[1]] = values
                    return
            self._allow(self._call("set_real"), _SETTABLE)
            self._check_kind("Real", vrs)
            self._set_many(vrs, values)
        except BaseException:
            _compensate_pythonfmu(self)
            raise

    def _get_as(self, kind: str, cast: Callable[[Any], Any], vrs: list[int]) -> list[Any]:
        """The values of ``vrs``, all of table kind ``kind``, as ``cast`` makes them."""
        self._check_kind(kind, vrs)
        if self._stale:
            self._refresh()
        return [cast(self._values[i]) for i in vrs]

    def _set_as(self, op: str, kind: str, cast: Callable[[Any], Any], vrs: list[int],
                values: list[Any]) -> None:
        """Set ``vrs``, all of table kind ``kind``, to ``values`` as ``cast`` makes them (``op``
        names the call in a refusal)."""
        self._allow(self._call(op), _SETTABLE)
        self._check_kind(kind, vrs)
        self._set_many(vrs, [cast(x) for x in values])

    get_integer = _typed_get("Integer", int)
    set_integer = _typed_set("set_integer", "Integer", int)
    get_boolean = _typed_get("Boolean", bool)
    set_boolean = _typed_set("set_boolean", "Boolean", bool)

    # -- life cycle ----------------------------------------------------------------------
    def _make_params(self) -> Any:
        fields = {f.name for f in dataclasses.fields(self.PARAMS)}
        kw = {self._names[i]: self._values[i] for i in self._param_vrs if self._names[i] in fields}
        try:
            return self.PARAMS(**kw)
        except (ParameterError, ValueError, TypeError) as err:
            self._fail(f"bad parameter: {err}")

    def _apply_params(self, keep_state: bool) -> None:
        self.params = self._make_params()
        self._configure(self.params, keep_state)
        for name, value in self._calculated().items():
            self._values[self._vr[name]] = value
        self._params_dirty = False

    def _refresh(self) -> None:
        """Bring parameters and (in initialization mode) the outputs up to date."""
        if self._params_dirty:
            self._apply_params(keep_state=not self._initializing)
        if self._initializing:
            inputs = self._inputs(None)
            try:
                outs = self._initial_outputs(self._t_start, inputs)
            except QuadFmuError as err:
                self._fail(f"initialization: {err}")
            v = self._values
            for vr, y in zip(self._out_vrs, outs):
                v[vr] = y
        self._stale = False

    def _inputs(self, t: float | None) -> list[float]:
        v = self._values
        cut = self._in_slice
        inputs = v[cut] if cut is not None else [v[i] for i in self._in_vrs]
        if not math.isfinite(sum(inputs)):  # one C-level pass; name the culprit only on failure
            where = "initialization" if t is None else f"t = {t!r}"
            for name, x in zip(self.INPUTS, inputs):
                if not math.isfinite(x):
                    self._fail(f"{where}: input {name} is not finite ({x!r})", InputError)
        return inputs

    def _fail(self, message: str, kind: type[QuadFmuError] = ParameterError) -> None:
        """Log ``message`` as an error and raise it (PythonFMU answers fmi2Fatal and hands
        the exception text to the importer's logger). The instance enters the error state."""
        text = f"{self.instance_name}: {message}"
        self.log(text, self.ERROR_STATUS)
        self._phase = ERROR
        raise kind(text)

    def _allow(self, call: str, phases: frozenset[str]) -> None:
        """Refuse ``call`` (log it, raise :class:`StateError`) unless the state allows it."""
        if self._phase not in phases:
            text = (f"{self.instance_name}: {call} is not allowed in the {self._phase_name(self._phase)} "
                    f"state (allowed in: {', '.join(self._phase_name(p) for p in _ORDER if p in phases)}); "
                    "nothing was changed")
            self.log(text, self.ERROR_STATUS)
            raise StateError(text)

    def _refuse_step(self, message: str) -> bool:
        """Log why a step is refused; returns the front end's refusal (False makes PythonFMU
        0.7.0 answer fmi2Discard; pythonfmu3 takes an fmi3Error status)."""
        self.log(f"{self.instance_name}: {self._call('do_step')} refused: {message}; nothing was changed",
                 self.ERROR_STATUS)
        return self.REFUSED_STEP

    def _vet_step(self, current_time: float, step_size: float) -> str | None:
        """Why a step may not be taken now, or None."""
        if self._phase is not STEPPING:
            return (f"it is allowed only in the {self._phase_name(STEPPING)} state, not in the "
                    f"{self._phase_name(self._phase)} state"
                    + (f" (call {self._call('exit_initialization_mode')} first)" if self._phase in (
                        INSTANTIATED, INITIALIZATION) else ""))
        if not 0.0 < step_size <= MAX_STEP_SIZE:
            return (f"communicationStepSize {step_size!r} s is outside (0, {MAX_STEP_SIZE:g}] s, the "
                    "range this FMU declares")
        if not math.isfinite(current_time):
            return f"currentCommunicationPoint {current_time!r} s is not a finite time"
        if not abs(current_time - self._t_next) <= TIME_TOLERANCE * max(1.0, abs(self._t_next)):
            return (f"currentCommunicationPoint {current_time!r} s does not continue where the last step "
                    f"ended ({self._t_next!r} s); restore an FMU state to go back in time")
        return self._step_limit(step_size)

    def _step_limit(self, step_size: float) -> str | None:
        """A model's own bound on one step (the plant's substep count), or None."""
        return None

    @_guarded
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._start_at(start_time, stop_time)

    def _start_at(self, start_time: float, stop_time: float | None = None) -> None:
        self._allow(self._call("setup_experiment"), _INSTANTIATED)
        if not math.isfinite(start_time):
            self._allow(f"{self._call('setup_experiment')} with a non-finite startTime", frozenset())
        if stop_time is not None and not stop_time >= start_time:
            text = (f"{self.instance_name}: {self._call('setup_experiment')} refused: stopTime "
                    f"{stop_time!r} s is not at or after startTime {start_time!r} s; nothing was changed")
            self.log(text, self.ERROR_STATUS)
            raise StateError(text)
        self._t_start = float(start_time)
        self._t_next = self._t_start
        self._clock = (self._t_start, math.nan, 0)
        self._stale = True

    @_guarded
    def enter_initialization_mode(self) -> None:
        self._allow(self._call("enter_initialization_mode"), _INSTANTIATED)
        self._initializing = True
        self._stale = True
        self._phase = INITIALIZATION

    @_guarded
    def exit_initialization_mode(self) -> None:
        self._allow(self._call("exit_initialization_mode"), _INITIALIZATION)
        self._refresh()
        self._initializing = False
        self._phase = STEPPING
        self._t_next = self._t_start
        self._clock = (self._t_start, math.nan, 0)

    @_guarded
    def terminate(self) -> None:
        self._allow(self._call("terminate"), _STEPPING_OR_ERROR)
        self._phase = TERMINATED

    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            t_next = self._t_next
            # "not <=" so that a NaN time is vetted (and refused) too
            if (self._phase is not STEPPING or step_size != self._h_vetted
                    or (current_time != t_next  # the usual case: exactly where the last step ended
                        and not abs(current_time - t_next) <= TIME_TOLERANCE * max(1.0, abs(t_next)))):
                why = self._vet_step(current_time, step_size)
                if why is not None:
                    return self._refuse_step(why)
                self._h_vetted = step_size
            # The step's time is this FMU's own, t_next (the host's is within the tolerance of
            # it, or the step was refused above): base + k * h over steps of one size h, as the
            # project's master counts, so that a host that sums its steps (t += h, as Ecos
            # does) gives the same numbers as one that multiplies (docs/interop.md, "The host's
            # clock"). A step size within the tolerance of h is h; another starts a new count
            # where the last step ended.
            current_time = t_next
            base, h, k = self._clock
            if step_size != h:
                if abs(step_size - h) <= TIME_TOLERANCE * h:  # False while h is NaN
                    step_size = h
                else:
                    base, h, k = current_time, step_size, 0
            if self._params_dirty or self._stale:
                self._refresh()
            # _inputs() without its call on the usual path (a contiguous run, or no input)
            cut = self._in_slice
            if cut is not None:
                inputs = self._values[cut]
                if not _isfinite(sum(inputs)):
                    inputs = self._inputs(current_time)  # names the input at fault
            elif self._in_vrs:
                inputs = self._inputs(current_time)
            else:
                inputs = []
            try:
                outs = self._step(current_time, step_size, inputs)
            except QuadFmuError as err:
                self._fail(f"t = {current_time!r}: {err}", type(err))
            cut = self._out_slice
            if cut is not None:
                self._values[cut] = outs
            else:
                v = self._values
                for vr, y in zip(self._out_vrs, outs):
                    v[vr] = y
            self._clock = (base, h, k + 1)
            self._t_next = base + (k + 1) * h
            return self.STEP_DONE
        except BaseException:
            _compensate_pythonfmu(self)
            raise

    # -- FMU state -----------------------------------------------------------------------
    @_guarded
    def _get_fmu_state(self) -> dict[str, Any]:
        return {"fmu": type(self).__name__, "version": __version__, "format": STATE_FORMAT,
                "values": list(self._values), "core": self._core_state(),
                "initializing": self._initializing, "t_start": self._t_start,
                "phase": self._phase, "t_next": self._t_next, "clock": list(self._clock)}

    @classmethod
    def _state_problem(cls, state: Any) -> str | None:
        """Why ``state`` cannot be this FMU's state, or None."""
        if not isinstance(state, dict):
            return "it is not an FMU state of this project's FMUs"
        if state.get("fmu") != cls.__name__:
            return f"it is the state of {state.get('fmu') or 'an unknown FMU'!s}, not of {cls.__name__}"
        if state.get("version") != __version__ or state.get("format") != STATE_FORMAT:
            return (f"it was saved by {cls.__name__} {state.get('version')} (state format "
                    f"{state.get('format')}), this is {__version__} (format {STATE_FORMAT})")
        missing = [k for k in ("values", "core", "initializing", "t_start", "phase", "t_next", "clock")
                   if k not in state]
        if missing:
            return f"it lacks {', '.join(missing)}"
        if len(state["values"]) != len(cls.VARIABLES) + len(cls.EXTRA_ROWS) or state["phase"] not in _ORDER:
            return "its values do not fit this FMU's variables"
        return None

    @classmethod
    def _fmu_state_from_bytes(cls, data: bytes) -> Any:
        """Deserialize, and refuse (fmi2Fatal, nothing changed) a state of another FMU or
        version. PythonFMU calls this on the class: the refusal is raised here only when one
        instance of the class is alive (so its references can be balanced); otherwise the
        state is marked and refused by fmi2SetFMUstate, still before anything is changed."""
        try:
            state = json.loads(bytes(data).decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            state = None
        problem = cls._state_problem(state)
        if problem is None:
            return state
        import gc

        gc.collect()  # freed instances linger in reference cycles (their getters close over them)
        live = [s for s in list(_LIVE) if type(s) is cls]
        if len(live) == 1:
            call = live[0]._call("deserialize_fmu_state")
            live[0].log(f"{live[0].instance_name}: {call} refused: {problem}", live[0].ERROR_STATUS)
            _compensate_pythonfmu(live[0])
            raise StateError(f"{call} refused: {problem}")
        return {"refused": problem}

    @_guarded
    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        problem = state.get("refused") if isinstance(state, dict) and "refused" in state \
            else self._state_problem(state)
        if problem is not None:
            self._allow(f"{self._call('set_fmu_state')} of this state ({problem})", frozenset())
        saved = self._get_fmu_state.__wrapped__(self)
        try:
            self._apply_state(state)
        except BaseException:  # a state damaged inside (its values or core): nothing changes
            self._apply_state(saved)
            raise

    def _apply_state(self, state: dict[str, Any]) -> None:
        self._values = list(state["values"])
        self._initializing = bool(state["initializing"])
        self._t_start = float(state["t_start"])
        self._apply_params(keep_state=False)
        self._restore_core_state(state["core"])
        self._stale = self._initializing
        self._phase = _PHASES[state["phase"]]  # the module's own strings: compared with `is`
        self._t_next = float(state["t_next"])
        base, h, k = state["clock"]
        self._clock = (float(base), float(h), int(k))
        self._h_vetted = math.nan  # vet the next step whatever its size


_ORDER = (INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED, ERROR)
_PHASES = {p: p for p in _ORDER}
_INSTANTIATED = frozenset({INSTANTIATED})
_INITIALIZATION = frozenset({INITIALIZATION})
_SETTABLE = frozenset({INSTANTIATED, INITIALIZATION, STEPPING})
_STEPPING_OR_ERROR = frozenset({STEPPING, ERROR})
_LIVE: weakref.WeakSet[CoreAdapter] = weakref.WeakSet()
"""The instances alive in this process (see :meth:`CoreAdapter._fmu_state_from_bytes`)."""
