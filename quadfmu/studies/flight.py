"""Metrics of a free-flight run (the flight system's result columns), shared by the tests, the
report, ``quadfmu validate`` and campaigns.

Errors are measured row by row against the reference the position loop recorded in the same
row (``position.x_ref`` ..., computed at the row's time), so a metric does not depend on which
position-loop FMU ran."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

FLIGHT_RECORD = (
    ("plant.phi", "plant.theta", "plant.psi", "plant.x", "plant.y", "plant.z", "plant.vx", "plant.vy",
     "plant.vz")
    + tuple(f"controller.Omega{i}" for i in range(1, 5))
    + ("controller.e_phi", "controller.e_theta", "controller.e_psi", "controller.n_saturated",
       "controller.z_norm", "position.x_ref", "position.y_ref", "position.z_ref", "position.phi_cmd",
       "position.theta_cmd", "position.thrust_cmd", "position.tilt_cmd", "position.tilt_limited",
       "wind.wind_x", "wind.wind_y", "wind.wind_z")
)
"""What a flight run records: enough for :func:`flight_metrics` and the report's figures."""

HOLD_WINDOW = 2.0
"""The final hold is judged over the last 2 s of a run (s)."""


@dataclass(frozen=True)
class FlightMetrics:
    diverged: bool
    """A non-finite value, or the vehicle more than 50 m from its reference."""
    rms_horizontal_error: float
    """RMS of the horizontal distance to the reference (m)."""
    max_horizontal_error: float
    """Largest horizontal distance to the reference (m)."""
    max_altitude_error: float
    """Largest |z_ref - z| (m)."""
    rms_altitude_error: float
    """RMS of z_ref - z (m)."""
    final_distance: float
    """Mean 3-D distance to the last reference point over the last :data:`HOLD_WINDOW` s (m)."""
    max_roll: float
    """Largest |phi| (rad)."""
    max_pitch: float
    """Largest |theta| (rad)."""
    max_tilt: float
    """Largest tilt of the body from level, acos(cos phi cos theta) (rad)."""
    rms_attitude_error: float
    """RMS of sqrt(e_phi^2 + e_theta^2) of the attitude loop (rad)."""
    omega_min: float
    """Smallest rotor-speed command (rad/s)."""
    omega_max: float
    """Largest rotor-speed command (rad/s)."""
    saturated_percent: float
    """Share of samples with a rotor at a mixer limit (%)."""

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def flight_metrics(result: Any) -> FlightMetrics:
    """The metrics of a flight result (a :class:`quadfmu.results.Result` or any object with
    ``array(name)`` and ``names``)."""
    col = result.array
    t = col("time")
    x, y, z = col("plant.x"), col("plant.y"), col("plant.z")
    xr, yr, zr = col("position.x_ref"), col("position.y_ref"), col("position.z_ref")
    phi, theta = col("plant.phi"), col("plant.theta")
    eh = np.hypot(xr - x, yr - y)
    ez = zr - z
    omegas = np.vstack([col(f"controller.Omega{i}") for i in range(1, 5)])
    att = np.hypot(col("controller.e_phi"), col("controller.e_theta"))
    everything = np.concatenate([x, y, z, phi, theta, omegas.ravel()])
    diverged = (not bool(np.all(np.isfinite(everything)))) or bool(np.nanmax(np.hypot(eh, ez)) > 50.0)
    last = t >= t[-1] - HOLD_WINDOW - 1e-9
    dist = np.sqrt((x[last] - xr[-1]) ** 2 + (y[last] - yr[-1]) ** 2 + (z[last] - zr[-1]) ** 2)
    sat = col("controller.n_saturated")

    def f(value: Any) -> float:
        v = float(value)
        return v if math.isfinite(v) else math.nan

    return FlightMetrics(
        diverged=diverged,
        rms_horizontal_error=f(np.sqrt(np.mean(eh ** 2))),
        max_horizontal_error=f(np.max(eh)),
        max_altitude_error=f(np.max(np.abs(ez))),
        rms_altitude_error=f(np.sqrt(np.mean(ez ** 2))),
        final_distance=f(np.mean(dist)),
        max_roll=f(np.max(np.abs(phi))),
        max_pitch=f(np.max(np.abs(theta))),
        max_tilt=f(np.max(np.arccos(np.clip(np.cos(phi) * np.cos(theta), -1.0, 1.0)))),
        rms_attitude_error=f(np.sqrt(np.mean(att ** 2))),
        omega_min=f(np.min(omegas)),
        omega_max=f(np.max(omegas)),
        saturated_percent=f(100.0 * np.mean(sat > 0)),
    )
