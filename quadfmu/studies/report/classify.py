"""Classification of runs against their robust_mode-0 reference, and the edges of the sweeps."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from quadfmu.models.scenario import STEP, Scenario
from quadfmu.studies.report.plan import CHATTER_FACTOR, TARGET_RMS

STATUS_ORDER = ("diverged", "chatters", "worse than u = 0", "off target", "ok")


def _gt(x: float, y: float) -> bool:
    return bool(x > y) if not (math.isnan(x) or math.isnan(y)) else False


def flags(m: Mapping[str, Any], ref: Mapping[str, Any]) -> dict[str, bool]:
    """The four conditions of the module docstring, against the robust_mode-0 run ``ref``."""
    return {
        "diverged": bool(m["diverged"]),
        "chatters": (_gt(m["chattering_index"], CHATTER_FACTOR * ref["chattering_index"])
                     or _gt(m["saturation_share"], 0.0)),
        "worse than u = 0": _gt(m["rms_theta_error"], ref["rms_theta_error"]),
        "off target": _gt(m["rms_theta_error"], TARGET_RMS),
    }


def status(f: Mapping[str, bool]) -> str:
    """The first condition that holds, in the order of STATUS_ORDER."""
    return next((s for s in STATUS_ORDER[:-1] if f[s]), "ok")


def broken(f: Mapping[str, bool]) -> bool:
    """Chatters or diverged: the loop has left its designed, smooth operation."""
    return f["diverged"] or f["chatters"]


@dataclass(frozen=True)
class Edge:
    """Where a sweep turns bad, walking in from its bad end: ``bad`` is the last bad value of
    that first stretch and ``good`` the good value after it (None if there is none);
    ``isolated`` lists the bad values beyond, and ``monotone`` says there are none."""

    bad: float | None
    good: float | None
    monotone: bool
    isolated: tuple[float, ...] = ()

    def to_json(self) -> dict[str, Any]:
        return {"bad": self.bad, "good": self.good, "monotone": self.monotone,
                "isolated": list(self.isolated)}


def edge(values: Sequence[float], bad: Sequence[bool], bad_side: str) -> Edge:
    """The edge of a sweep whose bad values lie at its ``bad_side`` ("low" or "high") end."""
    pairs = sorted(zip(values, bad), reverse=bad_side == "high")
    run = 0
    while run < len(pairs) and pairs[run][1]:
        run += 1
    last_bad = pairs[run - 1][0] if run else None
    first_good = pairs[run][0] if run < len(pairs) else None
    isolated = tuple(v for v, b in pairs[run:] if b)
    return Edge(last_bad, first_good, not isolated, isolated)


def loop_gain_limits(scenario: Scenario, step: float = STEP) -> dict[str, float]:
    """The sampled loop gain G = h rho b / (epsilon cos theta_max) of docs/design.md, and the
    epsilon, rho and h at which it reaches 2 (Gauss-Seidel) and 1 (Jacobi)."""
    from quadfmu.models.controller import axis_gains

    p = scenario.controller
    b = max(g.b for g in axis_gains(p))
    k = b / math.cos(max(abs(p.theta_start), abs(p.theta_end)))
    return {"G": step * p.rho * k / p.epsilon,
            "epsilon_min_gs": step * p.rho * k / 2.0, "epsilon_min_jacobi": step * p.rho * k,
            "rho_max_gs": 2.0 * p.epsilon / (step * k), "rho_max_jacobi": p.epsilon / (step * k),
            "step_max_gs": 2.0 * p.epsilon / (p.rho * k), "step_max_jacobi": p.epsilon / (p.rho * k)}


def same_runs(a: Sequence[Mapping[str, Any]], b: Sequence[Mapping[str, Any]]) -> bool:
    return len(a) == len(b) and all(
        math.isclose(x["rms_theta_error"], y["rms_theta_error"], rel_tol=1e-9) for x, y in zip(a, b))


