"""Figures of merit of a closed-loop run (analysis side: uses numpy).

Errors are measured against the reference evaluated at each recorded time, from the
scenario's controller parameters, so they do not depend on which controller FMU ran or on
what it exposes.
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from quadfmu.models.controller import AXES
from quadfmu.models.scenario import Scenario
from quadfmu.models.trajectory import CubicSegment
from quadfmu.results import Result


@dataclass(frozen=True)
class Metrics:
    """Scalar summary of one run (angles in rad, speeds in rad/s, times in s)."""

    rms_theta_error: float
    """RMS of theta_ref - theta over the run."""
    max_theta_error: float
    """Largest |theta_ref - theta|."""
    rms_phi_error: float
    rms_psi_error: float
    max_abs_phi: float
    """Largest |phi - phi_ref| (the parasitic roll when phi_ref = 0)."""
    max_abs_psi: float
    """Largest |psi - psi_ref| (the parasitic yaw when psi_ref = 0)."""
    control_effort: float
    """Integral of sum Omega_i^2 over the run (rad^2/s)."""
    chattering_index: float
    """Total variation of the four rotor speeds per second of flight (rad/s per s)."""
    boundary_layer_share: float
    """Share of samples with ||z|| < epsilon (NaN if the run does not record z_norm)."""
    saturation_share: float
    """Share of samples with at least one rotor at a mixer limit (NaN if not recorded)."""
    diverged: bool
    """True if any recorded plant attitude is non-finite or beyond pi/2 in roll or pitch."""

    def as_dict(self) -> dict[str, float | bool]:
        return asdict(self)


_REFERENCES: dict[tuple[Any, ...], np.ndarray] = {}
"""Recent references by segment and time grid: runs of one campaign or report share them."""


def reference(scenario: Scenario, axis: str, time: np.ndarray) -> np.ndarray:
    """The reference angle of one axis at the given times (a read-only array)."""
    p = scenario.controller
    args = (getattr(p, f"{axis}_t0"), getattr(p, f"{axis}_t1"),
            getattr(p, f"{axis}_start"), getattr(p, f"{axis}_end"))
    time = np.ascontiguousarray(time, dtype=float)
    key = (*args, hashlib.sha1(time.tobytes()).digest())
    ref = _REFERENCES.get(key)
    if ref is None:
        seg = CubicSegment(*args)
        ref = np.array([seg(float(t))[0] for t in time])
        ref.flags.writeable = False
        if len(_REFERENCES) >= 32:
            _REFERENCES.clear()
        _REFERENCES[key] = ref
    return ref


def compute_metrics(result: Result, scenario: Scenario, plant: str = "plant",
                    controller: str = "controller") -> Metrics:
    """Metrics of a run whose result has ``plant.phi/theta/psi`` and ``controller.Omega1..4``."""
    time = result.array("time")
    errors = {}
    for axis in AXES:
        errors[axis] = reference(scenario, axis, time) - result.array(f"{plant}.{axis}")
    omegas = np.stack([result.array(f"{controller}.Omega{i}") for i in range(1, 5)])
    duration = float(time[-1] - time[0])
    tv = float(np.sum(np.abs(np.diff(omegas, axis=1)))) / duration
    squares = np.sum(omegas**2, axis=0)
    effort = float(np.sum(0.5 * (squares[1:] + squares[:-1]) * np.diff(time)))
    names = set(result.names)
    z_col, sat_col = f"{controller}.z_norm", f"{controller}.n_saturated"
    layer = (float(np.mean(result.array(z_col) < scenario.controller.epsilon))
             if z_col in names else float("nan"))
    sat = float(np.mean(result.array(sat_col) > 0)) if sat_col in names else float("nan")
    attitude = np.stack([result.array(f"{plant}.{a}") for a in ("phi", "theta")])
    diverged = bool(not np.all(np.isfinite(attitude)) or np.max(np.abs(attitude)) > np.pi / 2)

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.mean(x**2)))

    return Metrics(
        rms_theta_error=rms(errors["theta"]),
        max_theta_error=float(np.max(np.abs(errors["theta"]))),
        rms_phi_error=rms(errors["phi"]),
        rms_psi_error=rms(errors["psi"]),
        max_abs_phi=float(np.max(np.abs(errors["phi"]))),
        max_abs_psi=float(np.max(np.abs(errors["psi"]))),
        control_effort=effort,
        chattering_index=tv,
        boundary_layer_share=layer,
        saturation_share=sat,
        diverged=diverged,
    )
