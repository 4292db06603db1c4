"""The direct engine: the closed loop over the core models, with no FMI in between.

A scenario with a ``position`` loop is the flight system: the order is then wind, position,
controller, plant (the position loop samples the plant at t_k and the controller reads its
commands of t_k), and the columns gain ``position.*``.

It is the reference that runs through the FMUs must reproduce, so it follows the
co-simulation master's semantics exactly (Gauss-Seidel in the order wind, controller, plant,
fixed communication step h, time t_k = t_0 + k h from an integer counter):

* at t_k the wind generator and the controller sample: the controller reads the plant's
  outputs at t_k; both hold their outputs over [t_k, t_k+1] (zero-order hold);
* the plant integrates over [t_k, t_k+1] with those inputs held;
* the row recorded at t_k+1 holds what an FMI master reads there: the plant's outputs at
  t_k+1 and the held controller and wind outputs (computed at t_k). The row at t_0 holds
  the values after initialization (everything computed at t_0).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

from quadfmu.interrupt import STOP, Interrupted, stop_on_signals
from quadfmu.models import controller as ctrl_mod
from quadfmu.models import plant as plant_mod
from quadfmu.models import position as position_mod
from quadfmu.models import sensors as sensors_mod
from quadfmu.models import wind as wind_mod
from quadfmu.models.controller import RobustIDC
from quadfmu.models.errors import ParameterError, QuadFmuError, SimulationError
from quadfmu.models.plant import Quadrotor
from quadfmu.models.position import PositionController
from quadfmu.models.scenario import STEP, STOP_TIME, Scenario
from quadfmu.models.sensors import Sensors
from quadfmu.models.wind import WindGenerator
from quadfmu.results import Recorder, Result, ResultsWriteError

COLUMNS = (("time",)
           + tuple(f"plant.{n}" for n in plant_mod.OUTPUT_NAMES)
           + tuple(f"controller.{n}" for n in ctrl_mod.OUTPUT_NAMES)
           + tuple(f"wind.{n}" for n in wind_mod.OUTPUT_NAMES))
"""Columns of a direct-engine result of the stand, in order."""
FLIGHT_COLUMNS = COLUMNS + tuple(f"position.{n}" for n in position_mod.OUTPUT_NAMES)
"""Columns of a direct-engine result of the flight system, in order."""
SENSOR_COLUMNS = tuple(f"sensors.{n}" for n in sensors_mod.OUTPUT_NAMES)
"""What a scenario with sensors adds at the end of its columns."""


def step_count(start: float, stop: float, step: float) -> int:
    """Number of communication steps from start to stop; refuses a stop time that is not
    a whole number of steps away (to 1e-9 relative), since t_k = start + k step."""
    if not (math.isfinite(step) and step > 0.0):
        raise ParameterError(f"step size must be finite and > 0, got {step!r}")
    if not (math.isfinite(stop) and math.isfinite(start) and stop > start):
        raise ParameterError(f"stop time must be finite and after the start time {start!r}, got {stop!r}")
    n = round((stop - start) / step)
    if n < 1 or abs(n * step - (stop - start)) > 1e-9 * max(1.0, abs(stop - start)):
        raise ParameterError(
            f"stop time {stop!r} is not a whole number of {step!r} s steps after {start!r}")
    return n


def simulate_direct(scenario: Scenario | None = None, stop_time: float = STOP_TIME,
                    step: float = STEP, start_time: float = 0.0, record_every: int = 1,
                    progress: Callable[[int, int], None] | None = None,
                    algorithm: str = "gauss-seidel", record: Iterable[str] | None = None,
                    recorder: Recorder | None = None) -> Result | None:
    """Run the closed loop and return every ``record_every``-th communication point.

    ``algorithm`` "gauss-seidel" (default) is the order wind, controller, plant: the plant
    integrates with the controller output computed at t_k. "jacobi" steps all three from
    the values visible at t_k, so the plant integrates with the controller and wind outputs
    of the previous step (those of initialization at k = 0), as a Jacobi master does.

    ``record`` selects columns (default: all of :data:`COLUMNS`, or :data:`FLIGHT_COLUMNS`
    for a scenario with a position loop). The values go to
    ``recorder`` (default: one that keeps everything in memory); the result is what it
    keeps (None if it keeps nothing). On an error inside the loop a
    :class:`SimulationError` is raised that names the component and the time, with the
    rows computed so far in its ``result`` attribute; a SIGINT or SIGTERM stops the run at
    the next communication point with :class:`~quadfmu.interrupt.Interrupted`, likewise."""
    scenario = scenario if scenario is not None else Scenario()
    if record_every < 1:
        raise ParameterError(f"record_every must be >= 1, got {record_every!r}")
    if algorithm not in ("gauss-seidel", "jacobi"):
        raise ParameterError(f"algorithm must be gauss-seidel or jacobi, got {algorithm!r}")
    jacobi = algorithm == "jacobi"
    n = step_count(start_time, stop_time, step)
    flight = scenario.position is not None
    sensed = scenario.sensors is not None
    all_columns = (FLIGHT_COLUMNS if flight else COLUMNS) + (SENSOR_COLUMNS if sensed else ())
    columns, pick = _selection(record, all_columns)
    recorder = recorder if recorder is not None else Recorder()
    meta = {"engine": "direct", "step": step, "start_time": start_time, "stop_time": stop_time,
            "algorithm": algorithm, "record_every": record_every, "system": scenario.system,
            "parameters": scenario.parameters()}
    if sensed:
        _simulate_sensed(scenario, n, step, start_time, record_every, progress, algorithm, recorder,
                         columns, pick, meta)
        return recorder.result
    if flight:
        _simulate_flight(scenario, n, step, start_time, record_every, progress, algorithm, recorder,
                         columns, pick, meta)
        return recorder.result
    plant = Quadrotor(scenario.plant)
    controller = RobustIDC(scenario.controller)
    wind = WindGenerator(scenario.wind)

    t = start_time
    stop = STOP
    compute = controller.compute
    wind_step = wind.step
    plant_step = plant.step
    plant_outputs = plant.outputs
    stage = "wind"
    k = 0
    with stop_on_signals(), recorder.recording(columns, meta) as rec:
        record_row = rec.record
        record_parts = rec.record_parts
        y_plant = plant.outputs()
        y_ctrl = controller.compute(t, *y_plant[:6])
        y_wind = wind.output(t)
        values = y_plant + y_ctrl + y_wind
        record_row(t, values if pick is None else [values[i] for i in pick])
        try:
            for k in range(n):
                t = start_time + k * step
                if stop[0]:
                    raise Interrupted(stop[0], f"at t = {t!r} s")
                if jacobi:  # the plant's inputs as they were before this step's samples
                    held = (y_ctrl[0], y_ctrl[1], y_ctrl[2], y_ctrl[3]) + y_wind
                stage = "wind"
                y_wind = wind_step(t, step)
                stage = "controller"
                y_ctrl = compute(t, y_plant[0], y_plant[1], y_plant[2], y_plant[3], y_plant[4],
                                 y_plant[5])
                stage = "plant"
                if jacobi:
                    plant_step(step, held)
                else:
                    plant_step(step, y_ctrl[:4] + y_wind)
                y_plant = plant_outputs()
                if (k + 1) % record_every == 0:
                    stage = "recording"
                    if pick is None:
                        record_parts(start_time + (k + 1) * step, y_plant, y_ctrl, y_wind)
                    else:
                        values = y_plant + y_ctrl + y_wind
                        record_row(start_time + (k + 1) * step, [values[i] for i in pick])
                if progress is not None and k % 1000 == 0:
                    progress(k, n)
        except ResultsWriteError:
            raise
        except QuadFmuError as err:
            raise SimulationError(f"{stage} failed at t = {t!r} s (step {k}): {err}") from err
    if progress is not None:
        progress(n, n)
    return recorder.result


def _simulate_flight(scenario: Scenario, n: int, step: float, start_time: float, record_every: int,
                     progress: Callable[[int, int], None] | None, algorithm: str, recorder: Recorder,
                     columns: tuple[str, ...], pick: list[int] | None, meta: dict) -> None:
    """The loop of :func:`simulate_direct` with the position loop between wind and controller."""
    jacobi = algorithm == "jacobi"
    plant = Quadrotor(scenario.plant)
    controller = RobustIDC(scenario.controller)
    wind = WindGenerator(scenario.wind)
    position = PositionController(scenario.position)
    stop = STOP
    t = start_time
    stage = "wind"
    k = 0
    with stop_on_signals(), recorder.recording(columns, meta) as rec:
        record_row = rec.record
        y_plant = plant.outputs()
        y_pos = position.initial(t, y_plant[9:15] + (y_plant[2],))
        y_ctrl = controller.compute(t, *y_plant[:6], *y_pos[:10])
        y_wind = wind.output(t)
        values = y_plant + y_ctrl + y_wind + y_pos
        record_row(t, values if pick is None else [values[i] for i in pick])
        try:
            for k in range(n):
                t = start_time + k * step
                if stop[0]:
                    raise Interrupted(stop[0], f"at t = {t!r} s")
                if jacobi:
                    held_ctrl = y_ctrl[:4] + y_wind
                    held_cmd = y_pos[:10]
                stage = "wind"
                y_wind = wind.step(t, step)
                stage = "position"
                y_pos = position.step(t, step, y_plant[9:15] + (y_plant[2],))
                stage = "controller"
                y_ctrl = controller.compute(t, *y_plant[:6], *(held_cmd if jacobi else y_pos[:10]))
                stage = "plant"
                plant.step(step, held_ctrl if jacobi else y_ctrl[:4] + y_wind)
                y_plant = plant.outputs()
                if (k + 1) % record_every == 0:
                    stage = "recording"
                    values = y_plant + y_ctrl + y_wind + y_pos
                    record_row(start_time + (k + 1) * step,
                               values if pick is None else [values[i] for i in pick])
                if progress is not None and k % 1000 == 0:
                    progress(k, n)
        except ResultsWriteError:
            raise
        except QuadFmuError as err:
            raise SimulationError(f"{stage} failed at t = {t!r} s (step {k}): {err}") from err
    if progress is not None:
        progress(n, n)


def _simulate_sensed(scenario: Scenario, n: int, step: float, start_time: float, record_every: int,
                     progress: Callable[[int, int], None] | None, algorithm: str, recorder: Recorder,
                     columns: tuple[str, ...], pick: list[int] | None, meta: dict) -> None:
    """The loop of :func:`simulate_direct` with the sensors between plant and controller, on
    the stand or in flight: the order is wind, (position,) sensors, controller, plant. The
    sensors sample the plant at t_k; under Jacobi the controller reads the sensors' outputs of
    the previous step, as a Jacobi master gives them."""
    jacobi = algorithm == "jacobi"
    plant = Quadrotor(scenario.plant)
    controller = RobustIDC(scenario.controller)
    wind = WindGenerator(scenario.wind)
    sensors = Sensors(scenario.sensors)
    position = PositionController(scenario.position) if scenario.position is not None else None
    stop = STOP
    t = start_time
    stage = "wind"
    k = 0
    with stop_on_signals(), recorder.recording(columns, meta) as rec:
        record_row = rec.record
        y_plant = plant.outputs()
        y_sens = sensors.initial(t, y_plant[:9] + y_plant[12:15])
        if position is not None:
            y_pos = position.initial(t, y_plant[9:15] + (y_plant[2],))
            y_ctrl = controller.compute(t, *y_sens[:6], *y_pos[:10])
        else:
            y_pos = ()
            y_ctrl = controller.compute(t, *y_sens[:6])
        y_wind = wind.output(t)
        values = y_plant + y_ctrl + y_wind + y_pos + y_sens
        record_row(t, values if pick is None else [values[i] for i in pick])
        try:
            for k in range(n):
                t = start_time + k * step
                if stop[0]:
                    raise Interrupted(stop[0], f"at t = {t!r} s")
                held_ctrl = y_ctrl[:4] + y_wind
                held_cmd = y_pos[:10]
                held_sens = y_sens[:6]
                stage = "wind"
                y_wind = wind.step(t, step)
                if position is not None:
                    stage = "position"
                    y_pos = position.step(t, step, y_plant[9:15] + (y_plant[2],))
                stage = "sensors"
                y_sens = sensors.step(t, step, y_plant[:9] + y_plant[12:15])
                stage = "controller"
                measured = held_sens if jacobi else y_sens[:6]
                if position is not None:
                    y_ctrl = controller.compute(t, *measured, *(held_cmd if jacobi else y_pos[:10]))
                else:
                    y_ctrl = controller.compute(t, *measured)
                stage = "plant"
                plant.step(step, held_ctrl if jacobi else y_ctrl[:4] + y_wind)
                y_plant = plant.outputs()
                if (k + 1) % record_every == 0:
                    stage = "recording"
                    values = y_plant + y_ctrl + y_wind + y_pos + y_sens
                    record_row(start_time + (k + 1) * step,
                               values if pick is None else [values[i] for i in pick])
                if progress is not None and k % 1000 == 0:
                    progress(k, n)
        except ResultsWriteError:
            raise
        except QuadFmuError as err:
            raise SimulationError(f"{stage} failed at t = {t!r} s (step {k}): {err}") from err
    if progress is not None:
        progress(n, n)


def _selection(record: Iterable[str] | None,
               outputs: tuple[str, ...]) -> tuple[tuple[str, ...], list[int] | None]:
    """The recorded columns and their indices among ``outputs`` after time (None: all)."""
    if record is None:
        return outputs, None
    wanted = set(record) - {"time"}
    unknown = sorted(wanted - set(outputs))
    if unknown:
        raise ParameterError(f"cannot record {', '.join(unknown)}: not an output; "
                             f"outputs: {', '.join(outputs[1:])}")
    pick = [i - 1 for i, c in enumerate(outputs) if c in wanted]
    return ("time",) + tuple(outputs[i + 1] for i in pick), pick
