"""The default scenarios and ``component.name=value`` overrides.

Two systems: the stand (the seed's experiment: ``plant``, ``controller`` and ``wind``) and
free flight (the same three with the plant off the stand, plus the outer loop ``position``;
:func:`flight_scenario`). The components have these names everywhere: in the SSP, in the
result columns, and in parameter overrides such as ``controller.robust_mode=0``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from .errors import ParameterError
from .params import ControllerParams, PlantParams, with_overrides
from .position import FLIGHT_KD, PositionParams
from .sensors import SensorParams
from .wind import MODERATE_W20, WindParams, default_scenario_wind

COMPONENTS = ("plant", "controller", "wind")
FLIGHT_COMPONENTS = COMPONENTS + ("position",)
SYSTEM_NAMES = ("stand", "flight", "stand_sensed", "flight_sensed", "stand_observer", "flight_observer")
"""Every system, by the name ``--system`` takes."""

MOTOR_OVERRIDES: dict[str, Any] = {
    "plant.tau_m": 0.05,
    "plant.motor_Omega_max": 600.0,
}
"""What the sensed systems set on the plant (their .ssv sets say the same): a motor time
constant of the 4.5 kg class (docs/design.md, "Motors") and the speed limit of the mixer.
The sensors' own defaults are the MPU-6000 class (quadfmu/models/sensors.py)."""

OBSERVER_LAW: dict[str, Any] = {
    "controller.robust_mode": 3,
    "controller.epsilon_phi": 0.02,
    "controller.epsilon_theta": 0.02,
    "controller.epsilon_psi": 0.5,
    "controller.omega_psi": 3.0,
}
"""The observer-based robust IDC (robust_mode 3, docs/design.md "The observer-based law"):
the observer at its defaults (15 rad/s, tau_m 50 ms, one step of delay), per-axis layers wide
enough for the gyro noise (the yaw's widest: its mixer needs 9.7 times the rotor speed per
rad/s^2 of the pitch's) and a slower yaw error (3 rad/s), whose sampled loop keeps its damping
with tau_m up to 200 ms."""

DATASHEET_SENSORS: dict[str, Any] = {
    "sensors.dlpf_cfg": 0,
    "sensors.mahony_kp": 0.1,
}
"""The sensors as the MPU-6000's datasheet gives them (its densities one-sided, through its
widest DLPF: :data:`quadfmu.models.sensors.DATASHEET_OVERRIDES`), with the Mahony filter's
crossover at 0.1 rad/s: in flight the accelerometer sees the thrust axis, and a slower pull
towards it keeps the tilt estimate through the square's accelerations."""

OBSERVER_OVERRIDES: dict[str, Any] = {**DATASHEET_SENSORS, **OBSERVER_LAW}
"""What the observer systems (``stand_observer``, ``flight_observer``) set over the sensed
systems' sets: the observer-based law and the sensors as the datasheet gives them."""

STOP_TIME = 10.0
"""Length of the default scenario (s)."""
STEP = 1e-3
"""Communication step of the default scenario (s), the seed's 1 ms."""
FLIGHT_STOP_TIME = 30.0
"""Length of the default flight mission (s): the square, then a hold."""

FLIGHT_OVERRIDES: dict[str, Any] = {
    "plant.on_stand": False,
    "plant.z0": -1.0,
    "plant.Kdx": FLIGHT_KD[0],
    "plant.Kdy": FLIGHT_KD[1],
    "plant.Kdz": FLIGHT_KD[2],
    "controller.external_references": True,
    "wind.turbulence_w20": MODERATE_W20,
    "wind.altitude": 1.0,
    "wind.tau_pulse_amp_x": 0.0,
    "wind.tau_step_y": 0.0,
    "wind.tau_sin_amp_z": 0.0,
}
"""What the flight system changes from the components' defaults (its .ssv sets say the same):
the plant flies from hover at 1 m altitude over the origin with the drag of
:data:`~quadfmu.models.position.FLIGHT_KD`, the controller takes its references and thrust
from the position loop, and the wind is the (3, 0, 0) m/s mean with moderate Dryden
turbulence (the stand's torque disturbances off). The position loop's defaults are the
mission: the 2 m square, then a hold."""


@dataclass(frozen=True)
class Scenario:
    """Parameters of the three components of one closed-loop run."""

    plant: PlantParams = field(default_factory=PlantParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    wind: WindParams = field(default_factory=default_scenario_wind)
    position: PositionParams | None = None
    """The outer position loop; None on the stand."""
    sensors: SensorParams | None = None
    """The sensors between plant and controller; None: the controller reads the plant."""

    @property
    def components(self) -> tuple[str, ...]:
        base = COMPONENTS if self.position is None else FLIGHT_COMPONENTS
        return base if self.sensors is None else base + ("sensors",)

    @property
    def system(self) -> str:
        """``stand``, ``flight``, ``stand_sensed`` or ``flight_sensed``."""
        base = "stand" if self.position is None else "flight"
        return base if self.sensors is None else base + "_sensed"

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A copy with ``{"controller.rho": 10, ...}`` applied (values may be strings)."""
        per_component: dict[str, dict[str, Any]] = {c: {} for c in self.components}
        for key, value in overrides.items():
            comp, _, name = key.partition(".")
            if comp not in per_component or not name:
                raise ParameterError(
                    f"parameter {key!r} must be written component.name with component one of "
                    f"{', '.join(self.components)}")
            per_component[comp][name] = value
        changes = {}
        for comp, values in per_component.items():
            if values:
                try:
                    changes[comp] = with_overrides(getattr(self, comp), values)
                except ParameterError as err:
                    raise ParameterError(f"{comp}: {err}") from None
                except ValueError as err:  # a domain check of the parameter class
                    raise ParameterError(f"{comp}: {err}") from None
        return dataclasses.replace(self, **changes)

    def parameters(self) -> dict[str, Any]:
        """Every parameter as ``{"plant.m": 4.493, ...}``."""
        out: dict[str, Any] = {}
        for comp in self.components:
            params = getattr(self, comp)
            for f in dataclasses.fields(params):
                out[f"{comp}.{f.name}"] = getattr(params, f.name)
        return out


def flight_scenario() -> Scenario:
    """The default flight mission (see :data:`FLIGHT_OVERRIDES`)."""
    return Scenario(position=PositionParams()).with_overrides(FLIGHT_OVERRIDES)


def scenario_for(system: str) -> Scenario:
    """The default scenario of a system (see :data:`SYSTEM_NAMES`)."""
    if system == "stand":
        return Scenario()
    if system == "flight":
        return flight_scenario()
    if system in ("stand_sensed", "flight_sensed"):
        base = scenario_for(system[:-len("_sensed")])
        return dataclasses.replace(base, sensors=SensorParams()).with_overrides(MOTOR_OVERRIDES)
    if system in ("stand_observer", "flight_observer"):
        sensed = system[:-len("_observer")] + "_sensed"
        return scenario_for(sensed).with_overrides(OBSERVER_OVERRIDES)
    raise ParameterError(f"unknown system {system!r}; known: {', '.join(SYSTEM_NAMES)}")


def parse_assignments(items: Iterable[str]) -> dict[str, str]:
    """``["controller.rho=10", ...]`` -> ``{"controller.rho": "10", ...}``."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise ParameterError(f"--param {item!r} must look like component.name=value")
        out[key.strip()] = value.strip()
    return out
