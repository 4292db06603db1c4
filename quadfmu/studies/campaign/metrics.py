"""What one campaign run measures, under the table's column names.

The attitude metrics are :func:`quadfmu.studies.metrics.compute_metrics`'s, the ones of
``quadfmu report``, renamed to stable column names (SI: rad, rad/s², rad²/s); the status uses
:func:`quadfmu.studies.report.classify.flags` against a reference run without robust term.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from quadfmu.studies.report.runs import RECORD

ATTITUDE_METRICS = {
    "rms_e_theta": "rms_theta_error",
    "max_e_theta": "max_theta_error",
    "max_abs_phi": "max_abs_phi",
    "max_abs_psi": "max_abs_psi",
    "chattering": "chattering_index",
    "saturated_fraction": "saturation_share",
    "rms_e_phi": "rms_phi_error",
    "rms_e_psi": "rms_psi_error",
    "control_effort": "control_effort",
    "in_layer_fraction": "boundary_layer_share",
}
"""Column name -> field of :class:`quadfmu.studies.metrics.Metrics`."""
UNITS = {"rms_e_theta": "rad", "max_e_theta": "rad", "max_abs_phi": "rad", "max_abs_psi": "rad",
         "chattering": "rad/s²", "saturated_fraction": "", "rms_e_phi": "rad", "rms_e_psi": "rad",
         "control_effort": "rad²/s", "in_layer_fraction": ""}
STATUSES = ("ok", "off_target", "chatters", "diverged", "failed")
__all__ = ["ATTITUDE_METRICS", "RECORD", "STATUSES", "UNITS", "attitude_metrics", "extra_metric",
           "status_of"]


def attitude_metrics(result: Any, overrides: Mapping[str, Any]) -> tuple[dict[str, float], bool]:
    """The attitude metrics of a run and its ``diverged`` flag (NaN and True if the run has
    fewer than two rows). The references come from the scenario with the run's overrides of
    plant, controller and wind parameters."""
    from quadfmu.models.scenario import COMPONENTS, Scenario
    from quadfmu.studies.metrics import compute_metrics

    if result is None or len(result) < 2:
        return {k: math.nan for k in ATTITUDE_METRICS}, True
    known = Scenario().parameters()
    scenario = Scenario().with_overrides({k: v for k, v in overrides.items()
                                          if k.partition(".")[0] in COMPONENTS and k in known})
    m = compute_metrics(result, scenario).as_dict()
    return {k: float(m[f]) for k, f in ATTITUDE_METRICS.items()}, bool(m["diverged"])


def extra_metric(result: Any, signal: str, stat: str, after: float = 0.0) -> float:
    """A statistic of one recorded signal over t >= after (NaN if nothing is recorded)."""
    if result is None or len(result) < 1:
        return math.nan
    t = result.array("time")
    x = result.array(signal)[t >= after - 1e-12]
    if x.size == 0:
        return math.nan
    if stat == "rms":
        return float(np.sqrt(np.mean(x**2)))
    if stat == "max_abs":
        return float(np.max(np.abs(x)))
    if stat == "max":
        return float(np.max(x))
    if stat == "min":
        return float(np.min(x))
    if stat == "mean":
        return float(np.mean(x))
    if stat == "final":
        return float(x[-1])
    if stat == "final_abs":
        return float(abs(x[-1]))
    raise ValueError(f"unknown statistic {stat!r}")


def status_of(row: Mapping[str, Any], reference: Mapping[str, Any] | None, attitude: bool,
              order: Sequence[str] = STATUSES) -> str:
    """failed, diverged, chatters, off_target or ok: the report's conditions in its order
    (diverged, chatters, off target), against the reference's attitude metrics; without a
    reference only saturation counts as chattering."""
    from quadfmu.studies.report.classify import flags

    if row.get("error"):
        return "failed"
    if not attitude:
        return "diverged" if row.get("diverged") else "ok"
    metrics = {f: row[k] for k, f in ATTITUDE_METRICS.items()}
    metrics["diverged"] = bool(row.get("diverged"))
    ref = ({f: reference[k] for k, f in ATTITUDE_METRICS.items()} if reference is not None
           else {"chattering_index": math.inf, "rms_theta_error": math.inf})
    f = flags(metrics, ref)
    if f["diverged"]:
        return "diverged"
    if f["chatters"]:
        return "chatters"
    if f["off target"]:
        return "off_target"
    return "ok"
