"""``quadfmu report``: the seed's evaluation, reproduced through the FMUs, and taken further.

One command builds the FMUs and the SSP into a temporary folder (or takes ``--ssp``). It runs
every experiment through the FMPy master (:func:`quadfmu.master.simulate_system`) and writes
these files into ``--output-dir``:

* ``report.md`` and ``report.html``: the same document, rendered from one structure;
* ``figures/*.png``;
* ``metrics.json``: the parameters, step, algorithm, wall time and metrics of every run, the
  thresholds found by the sweeps and the verdicts on the seed's claims.

Every number in the report comes from these runs, or from the parameters they used. The
verdicts are derived from the numbers with the thresholds below. ``--quick`` runs coarser
sweeps. The words used throughout have these meanings:

* **chatters**: the chattering index is above ``CHATTER_FACTOR`` times that of the run without
  the robust term (robust_mode 0) with the same step, algorithm and disturbances, or a rotor
  sits at a mixer limit at some point;
* **diverged**: the flag of :func:`quadfmu.metrics.compute_metrics` (the attitude is non-finite
  or beyond pi/2), or the run stopped on an error;
* **worse than u = 0**: the RMS pitch error is above that of the robust_mode-0 run under the
  same conditions;
* **off target**: the RMS pitch error is above ``TARGET_RMS``.

Heavy modules (numpy, matplotlib, FMPy) are imported inside the functions that need them, so
``quadfmu --help`` stays fast.
"""

from __future__ import annotations

import argparse
import contextlib
import html
import json
import math
import os
import re
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadfmu.errors import QuadFmuError, SimulationError
from quadfmu.scenario import STEP, STOP_TIME, Scenario

# ---------------------------------------------------------------------------------------------
# Thresholds and the experiment plan
# ---------------------------------------------------------------------------------------------

TARGET_RMS = 2e-3
"""Tracking target on the RMS pitch error (rad)."""
PARASITIC_LIMIT = 2e-3
"""Largest parasitic roll or yaw that counts as "(almost) zero" (rad)."""
CHATTER_FACTOR = 10.0
"""A run chatters when its chattering index exceeds this multiple of the robust_mode-0 run."""
ROBUST_RATIO = 4.0
"""The robust term must cut the RMS pitch error at least this many times against u = 0."""
SMOOTH_FACTOR = 1.5
"""Chattering "eliminated": at most this multiple of the chattering index without robust term."""
SWITCHING_RATIO = 100.0
"""The switching law must chatter at least this many times more than the boundary layer."""
SAME_RELATIVE = 0.01
"""Two RMS errors closer than this relative difference are reported as the same."""

GS, JACOBI = "gauss-seidel", "jacobi"
WIND_TORQUES = ("wind.tau_pulse_amp_x", "wind.tau_step_y", "wind.tau_sin_amp_z")
"""The three disturbance torque terms of the default scenario."""
ROTOR_DRAG = ("plant.Kmx", "plant.Kmy", "plant.Kmz")
MANOEUVRE = {
    "controller.phi_t0": 1.0, "controller.phi_t1": 3.0, "controller.phi_start": 0.0,
    "controller.phi_end": 0.4,
    "controller.theta_t0": 1.0, "controller.theta_t1": 4.0, "controller.theta_start": 0.0,
    "controller.theta_end": 0.5,
    "controller.psi_t0": 2.0, "controller.psi_t1": 5.0, "controller.psi_start": 0.0,
    "controller.psi_end": 1.0,
}
"""The multi-axis manoeuvre: roll, pitch and yaw references at once (rad, s)."""
UNCERTAIN = {
    "m": ("plant.m",), "inertia": ("plant.Ix", "plant.Iy", "plant.Iz"), "d": ("plant.d",),
    "b": ("plant.b",), "k": ("plant.k",),
}
"""Plant parameters set apart from the controller's (nominal) estimates, one factor at a time."""

RECORD = (("plant.phi", "plant.theta", "plant.psi")
          + tuple(f"controller.Omega{i}" for i in range(1, 5))
          + ("controller.z_norm", "controller.n_saturated"))
"""What every run records: enough for :func:`quadfmu.metrics.compute_metrics`."""
RECORD_KEPT = RECORD + ("controller.e_theta", "controller.e_theta_dot", "controller.z_theta",
                        "controller.u_phi", "controller.u_theta", "controller.u_psi")
"""What the runs drawn in figures record."""

STATUS_ORDER = ("diverged", "chatters", "worse than u = 0", "off target", "ok")
BREAK_STYLE = {"chatters": ("x", "black"), "diverged": ("s", "tab:red")}
"""Markers of the runs that break, in the sweep figures."""
DISPLAY_FLOOR = 1e-3
"""||z|| below this fraction of epsilon is drawn at it (log axis)."""


@dataclass(frozen=True)
class Plan:
    """The grids of one report (quick or full)."""

    quick: bool
    epsilons: tuple[float, ...]
    rhos: tuple[float, ...]
    steps: tuple[float, ...]
    scales: tuple[float, ...]
    levels: tuple[float, ...]


def make_plan(quick: bool) -> Plan:
    """The quick plan (CI) or the full one."""
    nominal = Scenario().controller.epsilon
    n_eps = 7 if quick else 17
    eps = {float(f"{10.0 ** (-5.0 + 4.0 * i / (n_eps - 1)):.3g}") for i in range(n_eps)} | {nominal}
    if quick:
        return Plan(True, tuple(sorted(eps)), (2.0, 5.0, 10.0, 20.0, 40.0, 60.0, 80.0),
                    (5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2), (0.5, 1.0, 2.0, 5.0, 10.0),
                    (0.7, 0.9, 1.1, 1.3))
    return Plan(False, tuple(sorted(eps)),
                (2.0, 4.0, 6.0, 8.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 50.0, 55.0, 60.0,
                 70.0, 80.0, 100.0),
                (5e-4, 1e-3, 1.25e-3, 1.6e-3, 2e-3, 2.5e-3, 4e-3, 5e-3, 1e-2, 2e-2, 5e-2),
                (0.5, 1.0, 1.5, 2.0, 3.0, 5.0, 7.0, 10.0), (0.7, 0.9, 1.1, 1.3))


# ---------------------------------------------------------------------------------------------
# Runs
# ---------------------------------------------------------------------------------------------


def _text(value: object) -> str:
    """A parameter value as the master's override text."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))  # type: ignore[arg-type]


@dataclass(frozen=True)
class RunSpec:
    """One run: its key in the report, a label for the progress line, and its settings."""

    key: str
    label: str
    overrides: tuple[tuple[str, str], ...] = ()
    step: float = STEP
    algorithm: str = GS
    keep: bool = False
    """Keep the recorded signals (for figures)."""

    def params(self) -> dict[str, str]:
        return dict(self.overrides)

    def scenario(self) -> Scenario:
        return Scenario().with_overrides(self.params())

    def config(self) -> tuple[Any, ...]:
        """What makes two runs the same run: changed parameters, step and algorithm."""
        default = Scenario().parameters()
        changed = tuple(sorted((k, v) for k, v in self.scenario().parameters().items()
                               if v != default[k]))
        return changed, self.step, self.algorithm


def spec(key: str, label: str, overrides: Mapping[str, object] | None = None,
         step: float = STEP, algorithm: str = GS, keep: bool = False) -> RunSpec:
    items = tuple((k, _text(v)) for k, v in (overrides or {}).items())
    return RunSpec(key, label, items, step, algorithm, keep)


@dataclass
class RunRecord:
    """What one run gave: metrics, wall time and (for kept runs) the signals."""

    spec: RunSpec
    metrics: dict[str, Any]
    wall: float
    engine: str
    error: str | None = None
    messages: int = 0
    signals: dict[str, Any] | None = None

    def __getitem__(self, name: str) -> Any:
        return self.metrics[name]

    def to_json(self) -> dict[str, Any]:
        return {"label": self.spec.label, "parameters": self.spec.params(),
                "step": self.spec.step, "algorithm": self.spec.algorithm,
                "engine": self.engine, "wall_time": self.wall, "error": self.error,
                "fmu_messages": self.messages, "metrics": dict(self.metrics)}


def _nan_metrics() -> dict[str, Any]:
    from quadfmu.metrics import Metrics

    names = [f for f in Metrics.__dataclass_fields__ if f != "diverged"]
    return {**{n: math.nan for n in names}, "diverged": True}


def _metrics(result: Any, scenario: Scenario, failed: bool) -> dict[str, Any]:
    from quadfmu.metrics import compute_metrics

    if result is None or len(result) < 2:
        return _nan_metrics()
    metrics = compute_metrics(result, scenario).as_dict()
    if failed:
        metrics["diverged"] = True
    return metrics


def simulate(ssp: Path, run: RunSpec, keep: bool) -> RunRecord:
    """One run through the FMUs and the FMPy master."""
    from quadfmu.master import simulate_system
    from quadfmu.results import Result

    messages: list[Any] = []
    error = None
    started = time.perf_counter()
    try:
        result = simulate_system(ssp, step=run.step, algorithm=run.algorithm,
                                 parameters=run.params(), record=RECORD_KEPT if keep else RECORD,
                                 logger=messages.append)
    except SimulationError as err:
        result = err.result if isinstance(err.result, Result) else None
        error = str(err).splitlines()[0]
    wall = time.perf_counter() - started
    metrics = _metrics(result, run.scenario(), error is not None)
    signals = ({n: result.array(n) for n in result.names}
               if keep and result is not None and len(result) > 1 else None)
    noisy = sum(1 for m in messages if getattr(m, "status", "ok") != "ok")
    return RunRecord(run, metrics, wall, "fmpy", error, noisy, signals)


class Runner:
    """Runs a list of specs once per distinct configuration, printing one line per run."""

    def __init__(self, ssp: Path, out: Any = None) -> None:
        self.ssp = ssp
        self.out = out if out is not None else sys.stdout
        self.records: dict[str, RunRecord] = {}
        self.started = time.perf_counter()
        self.count = 0

    def log(self, text: str) -> None:
        print(text, file=self.out, flush=True)

    def progress(self, index: int, total: int, label: str, wall: float, note: str = "") -> None:
        elapsed = time.perf_counter() - self.started
        self.log(f"[{index:3d}/{total}] {label:<62} {wall:6.2f} s  (elapsed {elapsed:6.1f} s)"
                 + (f"  {note}" if note else ""))

    def run_all(self, specs: Sequence[RunSpec]) -> None:
        groups: dict[tuple[Any, ...], list[RunSpec]] = {}
        keys: set[str] = set()
        for s in specs:
            if s.key in keys:
                raise QuadFmuError(f"report plan: duplicate run key {s.key!r}")
            keys.add(s.key)
            groups.setdefault(s.config(), []).append(s)
        total = len(groups)
        for index, group in enumerate(groups.values(), start=1):
            record = simulate(self.ssp, group[0], keep=any(s.keep for s in group))
            note = ("DIVERGED " if record["diverged"] else "") + (record.error or "")
            self.progress(index, total, group[0].label, record.wall, note)
            for s in group:
                self.records[s.key] = record
        self.count = total

    def __getitem__(self, key: str) -> RunRecord:
        return self.records[key]

    def master_time(self) -> float:
        """Wall time spent in the master, over the distinct runs."""
        return sum(r.wall for r in {id(r): r for r in self.records.values()}.values())


# ---------------------------------------------------------------------------------------------
# The runs of each section
# ---------------------------------------------------------------------------------------------

NO_WIND_TORQUE = {k: 0.0 for k in WIND_TORQUES}
EXACT = {"controller.exact_compensation": True}
ABLATION = (
    ("ideal", "ideal IDC: exact compensation, no wind torque, u = 0",
     {**EXACT, **NO_WIND_TORQUE, "controller.robust_mode": 0}, "ideal IDC", ("k", ":")),
    ("ideal_no_drag", "ideal IDC and no rotational drag (K_m = 0), u = 0",
     {**EXACT, **NO_WIND_TORQUE, **{k: 0.0 for k in ROTOR_DRAG}, "controller.robust_mode": 0},
     "ideal IDC, K_m = 0", ("0.6", "-")),
    ("imperfect_mode0", "imperfect compensation (eq. 40), u = 0", {"controller.robust_mode": 0},
     "eq. 40, u = 0", ("tab:purple", "-")),
    ("imperfect_mode1", "imperfect compensation (eq. 40), switching law (eq. 33)",
     {"controller.robust_mode": 1}, "eq. 40, switching", ("tab:orange", "-")),
    ("imperfect_mode2", "imperfect compensation (eq. 40), boundary layer (eq. 38)",
     {"controller.robust_mode": 2}, "eq. 40, boundary layer", ("tab:blue", "-")),
    ("exact_mode0", "exact compensation, disturbances, u = 0", {**EXACT, "controller.robust_mode": 0},
     "exact, u = 0", ("tab:red", "--")),
    ("exact_mode2", "exact compensation, disturbances, boundary layer (eq. 38)",
     {**EXACT, "controller.robust_mode": 2}, "exact, boundary layer", ("tab:cyan", "--")),
)
"""Ablation rows: id, label, overrides (the rest is the default scenario), short name, (colour, line)."""
MULTI_AXIS = (
    ("imperfect_mode0", "imperfect compensation, u = 0", {"controller.robust_mode": 0}),
    ("imperfect_mode2", "imperfect compensation, boundary layer", {"controller.robust_mode": 2}),
    ("exact_mode0", "exact compensation, u = 0", {**EXACT, "controller.robust_mode": 0}),
    ("exact_mode2", "exact compensation, boundary layer", {**EXACT, "controller.robust_mode": 2}),
)
MULTI_STYLE = (("tab:purple", "-"), ("tab:blue", "-"), ("tab:red", "--"), ("tab:cyan", "--"))
MODE_COLOUR = {0: "0.4", 1: "tab:orange", 2: "tab:blue"}
ALG_COLOUR = {"gauss-seidel": "tab:blue", "jacobi": "tab:red"}
ALG_LINE = {"gauss-seidel": "-", "jacobi": "--"}
MODE_NAMES = {0: "u = 0", 1: "switching (eq. 33)", 2: "boundary layer (eq. 38)"}
ALG_SHORT = {GS: "GS", JACOBI: "Jacobi"}


def ablation_specs() -> list[RunSpec]:
    return [spec(f"ablation/{rid}", f"ablation: {label}", ov, keep=True) for rid, label, ov, *_ in ABLATION]


def epsilon_key(alg: str, eps: float) -> str:
    return f"epsilon/{alg}/{eps:g}"


def epsilon_specs(plan: Plan) -> list[RunSpec]:
    return [spec(epsilon_key(alg, e), f"epsilon sweep: epsilon = {e:.3g}, boundary layer, 1 ms "
                 f"{ALG_SHORT[alg]}",
                 {"controller.robust_mode": 2, "controller.epsilon": e}, algorithm=alg)
            for alg in (GS, JACOBI) for e in plan.epsilons]


def rho_specs(plan: Plan) -> list[RunSpec]:
    return [spec(f"rho/{alg}/{r:g}", f"rho sweep: rho = {r:g}, boundary layer, 1 ms {ALG_SHORT[alg]}",
                 {"controller.robust_mode": 2, "controller.rho": r}, algorithm=alg)
            for alg in (GS, JACOBI) for r in plan.rhos]


def step_key(alg: str, mode: int, h: float) -> str:
    return f"step/{alg}/{mode}/{h:g}"


def step_specs(plan: Plan) -> list[RunSpec]:
    steps = sorted(set(plan.steps) | {STEP})
    return [spec(step_key(alg, mode, h),
                 f"step sweep: h = {1e3 * h:g} ms, {MODE_NAMES[mode]}, {ALG_SHORT[alg]}",
                 {"controller.robust_mode": mode}, step=h, algorithm=alg)
            for alg in (GS, JACOBI) for mode in (0, 1, 2) for h in steps]


def disturbance_overrides(scale: float) -> dict[str, float]:
    params = Scenario().parameters()
    return {k: scale * params[k] for k in WIND_TORQUES}


def disturbance_specs(plan: Plan) -> list[RunSpec]:
    return [spec(f"disturbance/{mode}/{s:g}", f"disturbance sweep: x{s:g}, {MODE_NAMES[mode]}",
                 {"controller.robust_mode": mode, **disturbance_overrides(s)})
            for mode in (0, 2) for s in plan.scales]


def multi_axis_specs() -> list[RunSpec]:
    return [spec(f"multi/{rid}", f"multi-axis manoeuvre: {label}", {**MANOEUVRE, **ov}, keep=True)
            for rid, label, ov in MULTI_AXIS]


def uncertainty_overrides(factor: str, level: float) -> dict[str, float]:
    params = Scenario().parameters()
    names = [n for f in (UNCERTAIN if factor == "all" else {factor: UNCERTAIN[factor]}).values()
             for n in f]
    return {n: level * params[n] for n in names}


def uncertainty_cases(plan: Plan) -> list[tuple[str, float]]:
    return [(f, lv) for f in UNCERTAIN for lv in plan.levels] + [("all", min(plan.levels)),
                                                                 ("all", max(plan.levels))]


def uncertainty_specs(plan: Plan) -> list[RunSpec]:
    return [spec(f"uncertainty/{f}/{lv:g}", f"plant uncertainty: {f} x{lv:g}, boundary layer",
                 {"controller.robust_mode": 2, **uncertainty_overrides(f, lv)})
            for f, lv in uncertainty_cases(plan)]


def all_specs(plan: Plan) -> list[RunSpec]:
    return (ablation_specs() + epsilon_specs(plan) + rho_specs(plan) + step_specs(plan)
            + disturbance_specs(plan) + multi_axis_specs() + uncertainty_specs(plan))


# ---------------------------------------------------------------------------------------------
# Classification and thresholds
# ---------------------------------------------------------------------------------------------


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
    from quadfmu.controller import axis_gains

    p = scenario.controller
    b = max(g.b for g in axis_gains(p))
    k = b / math.cos(max(abs(p.theta_start), abs(p.theta_end)))
    return {"G": step * p.rho * k / p.epsilon,
            "epsilon_min_gs": step * p.rho * k / 2.0, "epsilon_min_jacobi": step * p.rho * k,
            "rho_max_gs": 2.0 * p.epsilon / (step * k), "rho_max_jacobi": p.epsilon / (step * k),
            "step_max_gs": 2.0 * p.epsilon / (p.rho * k), "step_max_jacobi": p.epsilon / (p.rho * k)}


# ---------------------------------------------------------------------------------------------
# Formatting and the document
# ---------------------------------------------------------------------------------------------


def mrad(x: float) -> str:
    return "n/a" if x is None or math.isnan(x) else f"{1e3 * x:.3g}"


def g3(x: float | None) -> str:
    return "n/a" if x is None or math.isnan(x) else f"{x:.3g}"


def pct(x: float) -> str:
    return "n/a" if x is None or math.isnan(x) else f"{100.0 * x:.1f}"


def ms(h: float | None) -> str:
    return "n/a" if h is None else f"{1e3 * h:.3g} ms"


def _inline_html(text: str) -> str:
    out = html.escape(text, quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    out = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)
    out = re.sub(r"(?<![*\w])\*([^*]+)\*(?![*\w])", r"<em>\1</em>", out)
    return re.sub(r"\[([^\]]+)\]\(([^)]+)\)", r'<a href="\2">\1</a>', out)


class Doc:
    """A document as a list of blocks, rendered to Markdown and to HTML."""

    def __init__(self) -> None:
        self.blocks: list[tuple[str, Any]] = []
        self.figures: list[str] = []

    def heading(self, level: int, text: str) -> None:
        self.blocks.append(("h", (level, text)))

    def para(self, text: str) -> None:
        self.blocks.append(("p", text))

    def bullets(self, items: Sequence[str]) -> None:
        self.blocks.append(("ul", list(items)))

    def table(self, header: Sequence[str], rows: Sequence[Sequence[str]]) -> tuple[str, Any]:
        block = ("table", ([str(h) for h in header], [[str(c) for c in r] for r in rows]))
        self.blocks.append(block)
        return block

    def figure(self, path: str, caption: str) -> None:
        self.figures.append(path)
        self.blocks.append(("fig", (path, f"Figure {len(self.figures)}. {caption}")))

    def ref(self, name: str) -> str:
        """"Fig. N" of the figure file ``name`` (as numbered in this document)."""
        return f"Fig. {self.figures.index(f'figures/{name}') + 1}"

    @staticmethod
    def table_markdown(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
        def cells(items: Sequence[str]) -> str:
            return "| " + " | ".join(c.replace("|", "\\|") for c in items) + " |"

        lines = [cells(header), "|" + "|".join("---" for _ in header) + "|"]
        return "\n".join(lines + [cells(r) for r in rows])

    def markdown(self) -> str:
        parts = []
        for kind, body in self.blocks:
            if kind == "h":
                parts.append("#" * body[0] + " " + body[1])
            elif kind == "p":
                parts.append(body)
            elif kind == "ul":
                parts.append("\n".join(f"* {item}" for item in body))
            elif kind == "table":
                parts.append(self.table_markdown(*body))
            elif kind == "fig":
                parts.append(f"![{body[1]}]({body[0]})\n\n*{body[1]}*")
        return "\n\n".join(parts) + "\n"

    def html(self, title: str) -> str:
        parts = []
        for kind, body in self.blocks:
            if kind == "h":
                parts.append(f"<h{body[0]}>{_inline_html(body[1])}</h{body[0]}>")
            elif kind == "p":
                parts.append(f"<p>{_inline_html(body)}</p>")
            elif kind == "ul":
                parts.append("<ul>" + "".join(f"<li>{_inline_html(i)}</li>" for i in body) + "</ul>")
            elif kind == "table":
                head = "".join(f"<th>{_inline_html(h)}</th>" for h in body[0])
                rows = "".join("<tr>" + "".join(f"<td>{_inline_html(c)}</td>" for c in r) + "</tr>"
                               for r in body[1])
                parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
            elif kind == "fig":
                parts.append(f'<figure><img src="{html.escape(body[0])}" alt="{html.escape(body[1])}">'
                             f"<figcaption>{_inline_html(body[1])}</figcaption></figure>")
        style = ("body{font-family:sans-serif;max-width:70em;margin:2em auto;padding:0 1em;"
                 "line-height:1.45;color:#222}table{border-collapse:collapse;margin:1em 0;"
                 "font-size:.9em}th,td{border:1px solid #bbb;padding:.25em .5em;text-align:left}"
                 "th{background:#eee}img{max-width:100%}figure{margin:1.5em 0}figcaption"
                 "{font-style:italic;font-size:.9em}code{background:#f3f3f3;padding:0 .2em}")
        return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>'
                f"{html.escape(title)}</title><style>{style}</style></head><body>\n"
                + "\n".join(parts) + "\n</body></html>\n")


# ---------------------------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------------------------


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 9, "axes.titlesize": 10, "legend.fontsize": 8,
                         "axes.grid": True, "grid.alpha": 0.3})
    return plt


def _save(fig: Any, figdir: Path, name: str) -> str:
    fig.tight_layout()
    fig.savefig(figdir / name, dpi=100)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return f"figures/{name}"


def _tick(v: float) -> str:
    """A log-axis tick: plain for 0.001 to 9999, a power of ten beyond."""
    if v <= 0.0 or 1e-3 <= v < 1e4:
        return f"{v:g}"
    return rf"$10^{{{round(math.log10(v))}}}$"


def _plain_log_ticks(ax: Any, which: str = "y") -> None:
    """Tick labels 0.5, 1, 2, 10 instead of 5x10^-1 on a log axis (minor ones on short spans)."""
    from matplotlib.ticker import FuncFormatter, NullFormatter

    axis = ax.yaxis if which == "y" else ax.xaxis
    lo, hi = ax.get_ylim() if which == "y" else ax.get_xlim()
    axis.set_major_formatter(FuncFormatter(lambda v, _: _tick(v)))
    if hi / lo > (1e3 if which == "x" else 1e2):
        axis.set_minor_formatter(NullFormatter())
        return

    def minor(v: float, _: Any) -> str:
        lead = round(v / 10.0 ** math.floor(math.log10(v)))
        return f"{v:g}" if lead in (2, 5) else ""

    axis.set_minor_formatter(FuncFormatter(minor))


def _break_markers(ax: Any, xs: Sequence[float], ys: Sequence[float], statuses: Sequence[str],
                   seen: set[str]) -> None:
    """Mark the runs that chatter or diverged (each status labelled once per axes)."""
    for x, y, s in zip(xs, ys, statuses):
        if s not in BREAK_STYLE:
            continue
        marker, colour = BREAK_STYLE[s]
        label = s if s not in seen else None
        seen.add(s)
        ax.plot([x], [y], marker=marker, color=colour, ms=8, mew=2, ls="none", label=label, zorder=3)


def fig_seed_experiment(runs: Runner, figdir: Path) -> str:
    """Seed Figs. 5-6: pitch, pitch error, parasitic roll and yaw, rotor speeds."""
    from quadfmu.metrics import reference

    plt = _pyplot()
    rec2, rec0 = runs["ablation/imperfect_mode2"], runs["ablation/imperfect_mode0"]
    s2, s0 = rec2.signals, rec0.signals
    t = s2["time"]
    ref = reference(rec2.spec.scenario(), "theta", t)
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    ax = axes[0, 0]
    ax.plot(t, ref, "k--", lw=1.2, label=r"$\theta_{ref}$")
    ax.plot(t, s2["plant.theta"], lw=1.2, label=r"$\theta$, boundary layer")
    ax.set(ylabel="pitch (rad)", title="(a) Pitch reference and response")
    ax.legend(loc="lower right")
    ax = axes[0, 1]
    ax.plot(t, 1e3 * (ref - s2["plant.theta"]), lw=1.1, label="boundary layer (eq. 38)")
    ax.plot(t, 1e3 * (ref - s0["plant.theta"]), lw=1.0, color="0.55", label="u = 0")
    ax.set(ylabel=r"pitch error $e_\theta$ (mrad)", title="(b) Pitch error, imperfect compensation")
    ax.legend(loc="lower left")
    ax = axes[1, 0]
    for axis, lab, col in (("phi", r"$\phi$", "tab:blue"), ("psi", r"$\psi$", "tab:red")):
        ax.plot(t, 1e3 * s2[f"plant.{axis}"], lw=1.2, color=col, label=f"{lab}, boundary layer")
        ax.plot(t, 1e3 * s0[f"plant.{axis}"], lw=0.8, color=col, alpha=0.45, ls="--",
                label=f"{lab}, u = 0")
    ax.set(ylabel="parasitic angle (mrad)", xlabel="time (s)", title="(c) Parasitic roll and yaw")
    ax.legend(loc="upper right", ncol=2)
    ax = axes[1, 1]
    for i in range(1, 5):
        ax.plot(t, s2[f"controller.Omega{i}"], lw=1.0, label=rf"$\Omega_{i}$")
    ax.set(ylabel="rotor speed (rad/s)", xlabel="time (s)",
           title="(d) Propeller angular velocities, boundary layer")
    ax.legend(loc="upper left", ncol=4)
    fig.suptitle("The seed's experiment through the FMUs (FMPy master, 1 ms, Gauss-Seidel)")
    return _save(fig, figdir, "seed_experiment.png")


def fig_robust_term(runs: Runner, figdir: Path) -> str:
    """The robust term and ||z|| against epsilon."""
    import numpy as np

    plt = _pyplot()
    rec = runs["ablation/imperfect_mode2"]
    s, eps = rec.signals, rec.spec.scenario().controller.epsilon
    t = s["time"]
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    ax = axes[0]
    for axis, lab in (("phi", r"$u_\phi$"), ("theta", r"$u_\theta$"), ("psi", r"$u_\psi$")):
        ax.plot(t, s[f"controller.u_{axis}"], lw=1.0, label=lab)
    ax.set(ylabel=r"robust term u (rad/s$^2$)", title="(a) Robust term of eq. (38)")
    ax.legend(loc="lower left")
    ax = axes[1]
    floor = DISPLAY_FLOOR * eps
    ax.semilogy(t, np.maximum(s["controller.z_norm"], floor), lw=1.0, label=r"$\|z\|$")
    ax.semilogy(t, np.maximum(np.abs(s["controller.z_theta"]), floor), lw=0.8, alpha=0.7,
                label=r"$|z_\theta|$")
    ax.axhline(eps, color="k", ls="--", lw=1.0, label=rf"$\epsilon$ = {eps:g}")
    ax.set(ylabel=r"$\|z\|$ (no unit: the scaling of P)", xlabel="time (s)",
           title=r"(b) $\|z\|$ against the layer $\|z\| < \epsilon$")
    ax.legend(loc="lower right")
    return _save(fig, figdir, "robust_term.png")


def _layer_band(ax: Any, geometry: Mapping[str, float], e_lim: float) -> None:
    import numpy as np

    e = np.linspace(-e_lim, e_lim, 50)
    line = geometry["lambda_s"] * e
    ax.fill_between(1e3 * e, 1e3 * (line - geometry["eps_t"]), 1e3 * (line + geometry["eps_t"]),
                    color="tab:green", alpha=0.15, label=r"layer $|a e + b \dot e| < \epsilon$")
    ax.plot(1e3 * e, 1e3 * line, "g-", lw=1.2, label=r"sliding line $a e + b \dot e = 0$")


def _annotate_layer(ax: Any, geometry: Mapping[str, float]) -> None:
    eps_t, eps_w = 1e3 * geometry["eps_t"], 1e3 * abs(geometry["eps_w"])
    arrow = {"arrowstyle": "<->", "color": "k"}
    ax.annotate("", xy=(0, eps_t), xytext=(0, 0), arrowprops=arrow)
    ax.text(0.03 * eps_w, 0.5 * eps_t, r"$\epsilon_t$", fontsize=11)
    ax.annotate("", xy=(eps_w, 0), xytext=(0, 0), arrowprops=arrow)
    ax.text(0.45 * eps_w, -0.25 * eps_t, r"$|\epsilon_w|$", fontsize=11)
    ax.set_ylim(-2.0 * eps_t, 2.0 * eps_t)


def fig_phase_portrait(runs: Runner, figdir: Path, geometry: Mapping[str, float]) -> str:
    """Seed Fig. 4: (e_theta, e_theta_dot) with the sliding line and the per-axis layer."""
    import numpy as np

    plt = _pyplot()
    traj = {"boundary layer (eq. 38)": (runs["ablation/imperfect_mode2"].signals, "tab:blue"),
            "u = 0": (runs["ablation/imperfect_mode0"].signals, "0.45")}
    fig, axes = plt.subplots(1, 3, figsize=(16, 5))

    def extent(names: Sequence[str], col: str) -> float:
        return 1.25 * max(float(np.max(np.abs(traj[n][0][col]))) for n in names)

    views = ((axes[0], 1.5 * abs(geometry["eps_w"]), None, list(traj)),
             (axes[1], extent(list(traj), "controller.e_theta"),
              extent(list(traj), "controller.e_theta_dot"), list(traj)),
             (axes[2], extent(["boundary layer (eq. 38)"], "controller.e_theta"),
              extent(["boundary layer (eq. 38)"], "controller.e_theta_dot"), ["boundary layer (eq. 38)"]))
    for ax, e_lim, de_lim, names in views:
        _layer_band(ax, geometry, e_lim)
        for name in names:
            s, col = traj[name]
            ax.plot(1e3 * s["controller.e_theta"], 1e3 * s["controller.e_theta_dot"], lw=0.9,
                    color=col, label=name)
        ax.set(xlabel=r"$e_\theta$ (mrad)", ylabel=r"$\dot e_\theta$ (mrad/s)",
               xlim=(-1e3 * e_lim, 1e3 * e_lim))
        if de_lim is not None:
            ax.set_ylim(-1e3 * de_lim, 1e3 * de_lim)
    _annotate_layer(axes[0], geometry)
    axes[0].set_title(rf"(a) Eq. (39): $\epsilon_t$ = {1e3 * geometry['eps_t']:.3g} mrad/s, "
                      rf"$\lambda_s$ = {geometry['lambda_s']:.3g} 1/s, $\epsilon_w$ = "
                      f"{1e3 * geometry['eps_w']:.3g} mrad")
    axes[1].set_title("(b) Zoom on both trajectories")
    axes[2].set_title("(c) Zoom on the boundary-layer trajectory")
    axes[0].legend(loc="lower left")
    fig.suptitle(r"Pitch error phase portrait; shaded: the per-axis layer $|z_\theta| < \epsilon$, "
                 r"the drawable approximation of $\|z\| < \epsilon$")
    return _save(fig, figdir, "phase_portrait.png")


def fig_ablation(runs: Runner, figdir: Path) -> str:
    """Headline: pitch error of each ablation row, rotor-speed chattering, RMS bars."""
    from quadfmu.metrics import reference

    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8), gridspec_kw={"width_ratios": [1.3, 1.0, 1.0]})
    ax = axes[0]
    for rid, _, _, short, (colour, style) in ABLATION:
        rec = runs[f"ablation/{rid}"]
        t = rec.signals["time"]
        err = reference(rec.spec.scenario(), "theta", t) - rec.signals["plant.theta"]
        ax.plot(t, 1e3 * err, lw=1.1, color=colour, ls=style, label=short)
    ax.set(xlabel="time (s)", ylabel=r"pitch error $e_\theta$ (mrad)", title="(a) Pitch error")
    ax.legend(loc="upper right", ncol=2, fontsize=7)
    ax = axes[1]
    t0, t1 = 5.0, 5.05
    for rid in ("imperfect_mode1", "imperfect_mode2"):
        row = next(r for r in ABLATION if r[0] == rid)
        s = runs[f"ablation/{rid}"].signals
        sel = (s["time"] >= t0) & (s["time"] <= t1)
        ax.step(s["time"][sel], s["controller.Omega1"][sel], where="post", lw=1.0, color=row[4][0],
                label=row[3])
    ax.set(xlabel="time (s)", ylabel=r"$\Omega_1$ (rad/s)", ylim=(-20, 680),
           title=f"(b) Rotor 1 speed over [{t0:g}, {t1:g}] s")
    ax.legend(loc="upper right")
    ax = axes[2]
    values = [runs[f"ablation/{r[0]}"]["rms_theta_error"] for r in ABLATION]
    ys = list(range(len(ABLATION)))
    ax.barh(ys, [1e3 * v for v in values], color=[r[4][0] for r in ABLATION],
            hatch=None, edgecolor="k", lw=0.5)
    ax.axvline(1e3 * TARGET_RMS, color="k", ls="--", lw=1.0, label=f"target {mrad(TARGET_RMS)} mrad")
    ax.set_yticks(ys, [r[3] for r in ABLATION])
    ax.invert_yaxis()
    for y, v in zip(ys, values):
        ax.text(1e3 * v, y, f" {mrad(v)}", va="center", fontsize=8)
    ax.set(xlabel="RMS pitch error (mrad)", title="(c) RMS pitch error", xlim=(0, 1.15e3 * max(values)))
    ax.legend(loc="lower right")
    fig.suptitle("Ablation: seed scenario through the FMUs (1 ms, Gauss-Seidel)")
    return _save(fig, figdir, "ablation.png")


@dataclass(frozen=True)
class Series:
    """One line of a sweep figure."""

    label: str
    xs: Sequence[float]
    entries: Sequence[Mapping[str, Any]]
    colour: str = "tab:blue"
    style: str = "-"


def fig_sweep(figdir: Path, name: str, title: str, xlabel: str, series: Sequence[Series],
              vlines: Sequence[tuple[float, str, str]]) -> str:
    """A sweep: RMS pitch error and chattering index against the swept value (log-log), one line
    per series, the runs that chatter or diverged marked, and vertical reference lines."""
    plt = _pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    seen: set[str] = set()
    for s in series:
        rms = [1e3 * e["metrics"]["rms_theta_error"] for e in s.entries]
        chat = [e["metrics"]["chattering_index"] for e in s.entries]
        sts = [e["status"] for e in s.entries]
        for ax, ys in ((top, rms), (bottom, chat)):
            ax.plot(s.xs, ys, ls=s.style, color=s.colour, marker="o", ms=3.5, lw=1.2,
                    label=s.label if ax is top else None)
        _break_markers(top, s.xs, rms, sts, seen)
        _break_markers(bottom, s.xs, chat, sts, set(BREAK_STYLE))
    top.axhline(1e3 * TARGET_RMS, color="k", ls=":", lw=1.0, label=f"target {mrad(TARGET_RMS)} mrad")
    for x, lab, style in vlines:
        for ax in (top, bottom):
            ax.axvline(x, color="0.35", ls=style, lw=1.0, label=lab if ax is top else None)
    for ax in (top, bottom):
        ax.set(xscale="log", yscale="log")
        _plain_log_ticks(ax, "y")
    _plain_log_ticks(bottom, "x")
    top.set(ylabel="RMS pitch error (mrad)")
    bottom.set(ylabel="chattering index (rad/s$^2$)", xlabel=xlabel)
    top.legend(loc="best", fontsize=7, ncol=2)
    fig.suptitle(title)
    return _save(fig, figdir, name)


def fig_disturbance(figdir: Path, sweep: Mapping[str, Any]) -> str:
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    scales = sweep["scales"]
    seen: set[str] = set()
    for mode, colour in (("0", "0.4"), ("2", "tab:blue")):
        entries = sweep["runs"][mode]
        rms = [1e3 * e["metrics"]["rms_theta_error"] for e in entries]
        axes[0].plot(scales, rms, "o-", color=colour, label=MODE_NAMES[int(mode)])
        _break_markers(axes[0], scales, rms, [e["status"] for e in entries], seen)
    axes[0].axhline(1e3 * TARGET_RMS, color="k", ls=":", label=f"target {mrad(TARGET_RMS)} mrad")
    axes[0].set(xscale="log", yscale="log", ylabel="RMS pitch error (mrad)",
                title="(a) Tracking against the disturbance amplitude")
    _plain_log_ticks(axes[0], "y")
    axes[0].legend(loc="upper left", fontsize=7)
    axes[1].plot(scales, sweep["ratio"], "o-", label="RMS(u = 0) / RMS(boundary layer)")
    axes[1].axhline(ROBUST_RATIO, color="k", ls=":", label=f"ratio {ROBUST_RATIO:g}")
    axes[1].set(xlabel="scale on the three wind torque terms (-)", ylabel="error ratio (-)",
                title="(b) What the robust term buys", ylim=(0, None))
    _plain_log_ticks(axes[1], "x")
    axes[1].legend(loc="lower right")
    return _save(fig, figdir, "sweep_disturbance.png")


def fig_multi_axis(runs: Runner, figdir: Path) -> str:
    from quadfmu.metrics import reference

    plt = _pyplot()
    fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex=True)
    base = runs["multi/imperfect_mode2"]
    t = base.signals["time"]
    for row, (axis, sym) in enumerate((("phi", r"\phi"), ("theta", r"\theta"), ("psi", r"\psi"))):
        ref = reference(base.spec.scenario(), axis, t)
        ax = axes[row, 0]
        ax.plot(t, ref, "k--", lw=1.2, label=rf"${sym}_{{ref}}$")
        ax.plot(t, base.signals[f"plant.{axis}"], lw=1.0, label=rf"${sym}$, imperfect, boundary layer")
        ax.set_ylabel(rf"${sym}$ (rad)")
        ax.legend(loc="lower right")
        ax = axes[row, 1]
        for (rid, label, _), (colour, style) in zip(MULTI_AXIS, MULTI_STYLE):
            s = runs[f"multi/{rid}"].signals
            ax.plot(t, 1e3 * (ref - s[f"plant.{axis}"]), lw=1.0, color=colour, ls=style, label=label)
        ax.set_ylabel(rf"error in ${sym}$ (mrad)")
        if row == 0:
            ax.legend(loc="upper right", fontsize=7)
    axes[0, 0].set_title("References and response")
    axes[0, 1].set_title("Tracking errors")
    axes[2, 0].set_xlabel("time (s)")
    axes[2, 1].set_xlabel("time (s)")
    fig.suptitle("Multi-axis manoeuvre (1 ms, Gauss-Seidel)")
    return _save(fig, figdir, "multi_axis.png")


def _factor_groups(factors: Mapping[str, Sequence[Mapping[str, Any]]]) -> list[tuple[str, str]]:
    """(factor, legend label); a factor whose runs equal an earlier one's joins its label."""
    groups: list[tuple[str, str]] = []
    for f, entries in factors.items():
        twin = next((i for i, (g, _) in enumerate(groups) if _same_runs(factors[g], entries)), None)
        if twin is None:
            groups.append((f, "all together" if f == "all" else f))
        else:
            groups[twin] = (groups[twin][0], f"{groups[twin][1]} = {f}")
    return groups


def fig_uncertainty(figdir: Path, unc: Mapping[str, Any]) -> str:
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.3))
    panels = (("rms_theta_error", 1e3, "RMS pitch error (mrad)"),
              ("max_parasitic", 1e3, r"max parasitic $|\phi|$, $|\psi|$ (mrad)"),
              ("chattering_index", 1.0, "chattering index (rad/s$^2$)"))
    nominal = unc["nominal"]
    for ax, (name, scale, label) in zip(axes, panels):
        for factor, legend in _factor_groups(unc["factors"]):
            pts = sorted([(1.0, nominal[name])] + [(e["level"], e[name]) for e in unc["factors"][factor]])
            together = factor == "all"
            ax.plot([p[0] for p in pts], [scale * p[1] for p in pts], lw=1.0, label=legend,
                    ls=":" if together else "-", marker="s" if together else "o",
                    color="k" if together else None)
        ax.set(xlabel="plant value / controller estimate (-)", ylabel=label)
    axes[0].axhline(1e3 * TARGET_RMS, color="tab:red", ls="--", lw=1.0,
                    label=f"target {mrad(TARGET_RMS)} mrad")
    axes[1].axhline(1e3 * PARASITIC_LIMIT, color="tab:red", ls="--", lw=1.0,
                    label=f"limit {mrad(PARASITIC_LIMIT)} mrad")
    axes[0].legend(loc="upper right", fontsize=7)
    axes[1].legend(loc="center right", fontsize=7)
    fig.suptitle("Plant parameters off the controller's estimates (boundary layer, 1 ms)")
    return _save(fig, figdir, "uncertainty.png")


# ---------------------------------------------------------------------------------------------
# Sections
# ---------------------------------------------------------------------------------------------


@dataclass
class Context:
    plan: Plan
    runs: Runner
    figdir: Path
    doc: Doc = field(default_factory=Doc)
    data: dict[str, Any] = field(default_factory=dict)
    ablation_table: tuple[str, Any] | None = None
    headline_figure: str = ""


def entry(rec: RunRecord, ref: RunRecord | None = None, **extra: Any) -> dict[str, Any]:
    """A run's JSON record, with its flags and status against ``ref`` (robust_mode 0)."""
    out = {**extra, **rec.to_json()}
    if ref is not None:
        f = flags(rec.metrics, ref.metrics)
        out["flags"] = f
        out["status"] = status(f)
    return out


def section_intro(ctx: Context) -> None:
    sc = Scenario()
    p, w = sc.controller, sc.wind
    doc = ctx.doc
    doc.heading(1, "Robust inverse dynamics attitude control: reproduction report")
    doc.para(f"Generated by `quadfmu report{' --quick' if ctx.plan.quick else ''}` "
             f"({'quick' if ctx.plan.quick else 'full'} plan): {ctx.runs.count} distinct runs "
             "through the three FMUs and the FMPy master (`quadfmu.master.simulate_system`), "
             "Gauss-Seidel in the order wind, controller, plant unless stated. Every number "
             "below comes from these runs; `metrics.json` holds them all, and the verdicts of "
             "the last section are computed from them with stated thresholds.")
    doc.para(f"**Default scenario** (the seed's experiment): pitch reference {p.theta_start:g} to "
             f"{p.theta_end:g} rad along a cubic over [{p.theta_t0:g}, {p.theta_t1:g}] s, roll and "
             f"yaw references zero, {STOP_TIME:g} s at a {ms(STEP)} communication step, on the stand. "
             f"Disturbance torques: a {w.tau_pulse_amp_x:g} N·m 1-cosine roll pulse from "
             f"{w.tau_pulse_start_x:g} s over {w.tau_pulse_length_x:g} s, a {w.tau_step_y:g} N·m pitch "
             f"step at {w.tau_step_time_y:g} s and {w.tau_sin_amp_z:g} sin(2π·{w.tau_sin_freq_z:g} t) "
             f"N·m in yaw. Controller: imperfect compensation (eq. 40), ω = {p.omega_theta:g} rad/s, "
             f"ζ = {p.zeta_theta:g}, ρ = {p.rho:g} rad/s², ε = {p.epsilon:g}, rotor limits "
             f"[{p.Omega_min:g}, {p.Omega_max:g}] rad/s.")
    doc.para(f"**Words used below.** *chatters*: chattering index above {CHATTER_FACTOR:g}× that of "
             "the run without robust term (robust_mode 0) under the same step, algorithm and "
             "disturbances, or any rotor at a mixer limit; *diverged*: attitude non-finite or beyond "
             f"π/2, or the run stopped on an error; *worse than u = 0*: RMS pitch error above that "
             f"of the robust_mode-0 run; *off target*: RMS pitch error above {mrad(TARGET_RMS)} mrad.")


def section_experiment(ctx: Context) -> None:
    import numpy as np

    from quadfmu.controller import axis_gains, boundary_layer_geometry

    rec = ctx.runs["ablation/imperfect_mode2"]
    p = rec.spec.scenario().controller
    g = axis_gains(p)[1]
    eps_t, lam, eps_w = boundary_layer_geometry(g.a, g.b, p.epsilon)
    geometry = {"a": g.a, "b": g.b, "epsilon": p.epsilon, "eps_t": eps_t, "lambda_s": lam, "eps_w": eps_w}
    s = rec.signals
    z_theta = s["controller.z_theta"]
    line_residual = float(np.max(np.abs(z_theta - (g.a * s["controller.e_theta"]
                                                   + g.b * s["controller.e_theta_dot"]))))
    axis_share = float(np.mean(np.abs(z_theta) < p.epsilon))
    m = rec.metrics
    ctx.data["experiment"] = {"run": entry(rec), "geometry": geometry,
                              "pitch_axis_layer_share": axis_share,
                              "max_abs_z_theta_over_epsilon": float(np.max(np.abs(z_theta))) / p.epsilon,
                              "max_z_norm_over_epsilon": float(np.max(s["controller.z_norm"])) / p.epsilon,
                              "gains": {"kp": g.kp, "kd": g.kd, "layer_stiffness": p.rho * g.a / p.epsilon,
                                        "layer_damping": p.rho * g.b / p.epsilon},
                              "z_theta_line_residual": line_residual}
    doc = ctx.doc
    doc.heading(2, "1. The seed's experiment")
    doc.para(f"With the boundary layer law the RMS pitch error is {mrad(m['rms_theta_error'])} mrad "
             f"(largest {mrad(m['max_theta_error'])} mrad); the parasitic roll stays within "
             f"{mrad(m['max_abs_phi'])} mrad and the yaw within {mrad(m['max_abs_psi'])} mrad. The "
             f"rotor speeds are smooth (chattering index {g3(m['chattering_index'])} rad/s²) and no "
             f"rotor reaches a limit ({pct(m['saturation_share'])} % of the time). The run took "
             f"{rec.wall:.2f} s of wall time.")
    doc.figure(fig_seed_experiment(ctx.runs, ctx.figdir),
               "The seed's Figs. 5-6 through the FMUs: (a) pitch reference and response, (b) pitch "
               "error with and without the robust term, (c) parasitic roll and yaw, (d) rotor speeds.")
    doc.figure(fig_robust_term(ctx.runs, ctx.figdir),
               "(a) The robust term u of eq. (38); (b) ‖z‖ and |z_θ| against ε (log scale; values below "
               f"{DISPLAY_FLOOR:g} ε are drawn at {DISPLAY_FLOOR:g} ε).")
    doc.para(f"**Boundary layer (eqs. 37-39).** On the pitch axis a = {g.a:.4g} and b = {g.b:.4g} "
             f"(from `axis_gains`), so with ε = {p.epsilon:g} the layer thickness is ε_t = ε/b = "
             f"{1e3 * eps_t:.4g} mrad/s, the sliding line's slope λ_s = -a/b = {lam:.4g} 1/s and the "
             f"layer width ε_w = ε_t/λ_s = {1e3 * eps_w:.4g} mrad (`boundary_layer_geometry`). The "
             "layer of eq. (38) is ‖z‖ < ε for the 3-vector z; the per-axis band |a e_θ + b ė_θ| < ε "
             "drawn below is its drawable approximation (it contains the true layer). "
             f"‖z‖ < ε holds {pct(m['boundary_layer_share'])} % of the time and |z_θ| < ε "
             f"{pct(axis_share)} %; the largest |z_θ| is "
             f"{100 * ctx.data['experiment']['max_abs_z_theta_over_epsilon']:.3g} % of ε. The "
             f"controller's z_θ matches a e_θ + b ė_θ to {line_residual:.1e}.")
    doc.figure(fig_phase_portrait(ctx.runs, ctx.figdir, geometry),
               "Phase portrait of the pitch error (e_θ, ė_θ) as in the seed's Fig. 4, drawn from the "
               "computed a, b and ε: (a) the whole layer, (b) a zoom on the trajectories.")


ABLATION_HEADER = ("row", "RMS e_θ (mrad)", "max e_θ (mrad)", "max |φ| (mrad)", "max |ψ| (mrad)",
                   "effort (10⁶ rad²/s)", "chattering (rad/s²)", "in layer (%)", "saturated (%)",
                   "wall (s)")


def ablation_row(label: str, rec: RunRecord) -> list[str]:
    m = rec.metrics
    return [label, mrad(m["rms_theta_error"]), mrad(m["max_theta_error"]), mrad(m["max_abs_phi"]),
            mrad(m["max_abs_psi"]), f"{m['control_effort'] / 1e6:.4g}", g3(m["chattering_index"]),
            pct(m["boundary_layer_share"]), pct(m["saturation_share"]), f"{rec.wall:.2f}"]


def section_ablation(ctx: Context) -> None:
    runs = ctx.runs
    rows = {r[0]: runs[f"ablation/{r[0]}"] for r in ABLATION}
    ctx.data["ablation"] = {rid: entry(rec, runs["ablation/imperfect_mode0"], label=label)
                            for (rid, label, *_), rec in zip(ABLATION, rows.values())}
    doc = ctx.doc
    doc.heading(2, "2. Ablation")
    doc.para("Same scenario, one change per row; \"in layer\" is the share of time with ‖z‖ < ε "
             f"(ε = {Scenario().controller.epsilon:g}, also for the rows that do not use it), "
             "\"saturated\" the share with a rotor at a mixer limit, \"wall\" the run's wall time "
             "through the FMUs.")
    ctx.ablation_table = doc.table(ABLATION_HEADER, [ablation_row(label, rows[rid])
                                                     for rid, label, *_ in ABLATION])
    ctx.headline_figure = fig_ablation(runs, ctx.figdir)
    doc.figure(ctx.headline_figure,
               "Ablation: (a) pitch error of each row, (b) rotor 1 speed of the switching and the "
               "boundary-layer laws over 50 ms, (c) RMS pitch error per row.")
    doc.bullets(ablation_notes(rows))


def ablation_notes(rows: Mapping[str, RunRecord]) -> list[str]:
    r0, r1, r2 = rows["imperfect_mode0"], rows["imperfect_mode1"], rows["imperfect_mode2"]
    ideal, bare, e0 = rows["ideal"], rows["ideal_no_drag"], rows["exact_mode0"]
    sc = Scenario()
    hover = sc.controller.m * sc.controller.g / sc.controller.b * STOP_TIME
    rel = abs(e0["rms_theta_error"] - r0["rms_theta_error"]) / r0["rms_theta_error"]
    same = "the same" if rel < SAME_RELATIVE else "different"
    return [
        f"The boundary layer cuts the RMS pitch error {r0['rms_theta_error'] / r2['rms_theta_error']:.3g}× "
        f"against u = 0; the switching law cuts it {r0['rms_theta_error'] / r1['rms_theta_error']:.3g}×, "
        f"but its chattering index is {r1['chattering_index'] / r2['chattering_index']:.3g}× that of the "
        f"boundary layer and its rotors sit at a limit {pct(r1['saturation_share'])} % of the time.",
        f"The \"ideal\" IDC (exact compensation, no wind torque, u = 0) still has an RMS error of "
        f"{mrad(ideal['rms_theta_error'])} mrad; with the rotational drag K_m Θ̇ removed as well it is "
        f"{mrad(bare['rms_theta_error'])} mrad. The drag is a disturbance torque (τ_D, eq. 18) that "
        "neither compensation models, so the robust term has work to do even with an exact model.",
        f"Exact and imperfect compensation without robust term give {same} RMS error "
        f"({mrad(e0['rms_theta_error'])} and {mrad(r0['rms_theta_error'])} mrad, {100 * rel:.2g} % apart): "
        "in the seed's pure-pitch manoeuvre (φ = 0, p = r = 0) the pitch row of M = I_B T_ω is I_y and "
        "the pitch component of N vanishes, so eq. (40) loses little on the pitch axis.",
        f"The effort ∫ΣΩ² dt is fixed by the constant thrust m̂g/b̂ at {hover / 1e6:.4g}×10⁶ rad²/s "
        "over the run; it departs from that only when rotors saturate.",
    ]


def _sweep_entries(runs: Runner, keys: Sequence[str], ref: RunRecord, values: Sequence[float],
                   name: str) -> list[dict[str, Any]]:
    return [entry(runs[k], ref, **{name: v}) for k, v in zip(keys, values)]


def _edge_of(entries: Sequence[Mapping[str, Any]], name: str, test: Callable[[Mapping[str, Any]], bool],
             side: str) -> Edge:
    return edge([e[name] for e in entries], [test(e) for e in entries], side)


def _broken(e: Mapping[str, Any]) -> bool:
    return broken(e["flags"])


def _off(e: Mapping[str, Any]) -> bool:
    return e["flags"]["off target"]


def _worse(e: Mapping[str, Any]) -> bool:
    return e["flags"]["worse than u = 0"] or e["flags"]["diverged"]


def sweep_table(doc: Doc, header: str, key: str, entries: Sequence[Mapping[str, Any]],
                fmt: Callable[[float], str]) -> None:
    doc.table((header, "RMS e_θ (mrad)", "max |φ| (mrad)", "chattering (rad/s²)", "in layer (%)",
               "saturated (%)", "status"),
              [[fmt(e[key]), mrad(e["metrics"]["rms_theta_error"]),
                mrad(e["metrics"]["max_abs_phi"]), g3(e["metrics"]["chattering_index"]),
                pct(e["metrics"]["boundary_layer_share"]), pct(e["metrics"]["saturation_share"]),
                e["status"]] for e in entries])


def section_epsilon(ctx: Context, limits: Mapping[str, float]) -> None:
    runs, plan = ctx.runs, ctx.plan
    out: dict[str, Any] = {"predicted_min_gs": limits["epsilon_min_gs"],
                           "predicted_min_jacobi": limits["epsilon_min_jacobi"]}
    series = []
    for alg in (GS, JACOBI):
        entries = _sweep_entries(runs, [epsilon_key(alg, e) for e in plan.epsilons],
                                 runs[step_key(alg, 0, STEP)], plan.epsilons, "epsilon")
        out[alg] = {"runs": entries, "broken_below": _edge_of(entries, "epsilon", _broken, "low").to_json(),
                    "off_target_above": _edge_of(entries, "epsilon", _off, "high").to_json(),
                    "diverged": [e["epsilon"] for e in entries if e["flags"]["diverged"]]}
        series.append(Series(ALG_SHORT[alg], plan.epsilons, entries, ALG_COLOUR[alg], ALG_LINE[alg]))
    ctx.data["sweeps"]["epsilon"] = out
    doc = ctx.doc
    doc.heading(3, f"3.1 Boundary-layer thickness ε ({ms(STEP)}, boundary layer)")
    doc.para(epsilon_text(out))
    doc.figure(fig_sweep(ctx.figdir, "sweep_epsilon.png", f"ε sweep (ρ = {Scenario().controller.rho:g}, "
                         f"{ms(STEP)})", "boundary-layer thickness ε", series,
                         [(limits["epsilon_min_gs"], "predicted G = 2 (GS)", "--"),
                          (limits["epsilon_min_jacobi"], "predicted G = 1 (Jacobi)", "-.")]),
               "ε sweep under Gauss-Seidel and Jacobi exchange: RMS pitch error and chattering index; "
               "crosses mark the runs that chatter.")
    sweep_table(doc, "ε", "epsilon", out[GS]["runs"], g3)
    doc.para("Table: the Gauss-Seidel runs; the Jacobi runs are in `metrics.json` and the figure.")


def epsilon_text(out: Mapping[str, Any]) -> str:
    parts = []
    for alg in (GS, JACOBI):
        low, diverged = Edge(**out[alg]["broken_below"]), out[alg]["diverged"]
        if low.bad is None:
            parts.append(f"Under {ALG_SHORT[alg]} no ε of the sweep makes the loop chatter or diverge.")
            continue
        kind = "diverges" if diverged else "chatters against the rotor limits (none diverges)"
        parts.append(f"Under {ALG_SHORT[alg]} the {ms(STEP)} loop {kind} for ε ≤ {low.bad:.3g}"
                     + (f" and is smooth from ε = {low.good:.3g} up" if low.good is not None else "")
                     + ("" if low.monotone else " (not monotonically: some larger ε break too)") + ".")
    parts.append(f"The sampled loop gain reaches its limit at ε = {out['predicted_min_gs']:.3g} "
                 f"(Gauss-Seidel, G = 2) and {out['predicted_min_jacobi']:.3g} (Jacobi, G = 1).")
    high = Edge(**out[GS]["off_target_above"])
    parts.append(f"On the wide side the RMS error exceeds the {mrad(TARGET_RMS)} mrad target from "
                 f"ε = {high.bad:.3g} (on target at {high.good:.3g}): the layer trades accuracy for "
                 "smoothness."
                 if high.bad is not None and high.good is not None else
                 "No ε of the sweep puts the error above target on the wide side.")
    return " ".join(parts)


PREDICTIONS = (
    ("ε_min, Gauss-Seidel (G = 2)", "epsilon", GS, "broken_below", "predicted_min_gs"),
    ("ε_min, Jacobi (G = 1)", "epsilon", JACOBI, "broken_below", "predicted_min_jacobi"),
    ("ρ_max, Gauss-Seidel (G = 2)", "rho", GS, "broken_above", "predicted_max_gs"),
    ("ρ_max, Jacobi (G = 1)", "rho", JACOBI, "broken_above", "predicted_max_jacobi"),
    ("h_max, boundary layer, Gauss-Seidel (G = 2)", "step", f"{GS}/2", "chatters_from", "predicted_max_gs"),
    ("h_max, boundary layer, Jacobi (G = 1)", "step", f"{JACOBI}/2", "chatters_from", "predicted_max_jacobi"),
)
"""The sampling limits predicted from G, and where the sweeps found them."""


def predictions(sweeps: Mapping[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for label, sweep, series, edge_name, pred_name in PREDICTIONS:
        e, pred = sweeps[sweep][series][edge_name], sweeps[sweep][pred_name]
        inside = (e["bad"] is not None and e["good"] is not None
                  and min(e["bad"], e["good"]) <= pred <= max(e["bad"], e["good"]))
        rows.append({"limit": label, "sweep": sweep, "predicted": pred, "smooth": e["good"],
                     "chatters": e["bad"], "inside": inside})
    return rows


def section_predictions(ctx: Context) -> None:
    rows = predictions(ctx.data["sweeps"])
    ctx.data["sweeps"]["predictions"] = rows

    def fmt(row: Mapping[str, Any], x: float | None) -> str:
        return ms(x) if row["sweep"] == "step" else g3(x)

    doc = ctx.doc
    doc.heading(3, "3.5 Sampling limits: predicted and found")
    doc.table(("limit", "predicted", "last smooth value", "first chattering value", "inside the bracket"),
              [[r["limit"], fmt(r, r["predicted"]), fmt(r, r["smooth"]), fmt(r, r["chatters"]),
                "yes" if r["inside"] else "no"] for r in rows])
    doc.para(f"{sum(r['inside'] for r in rows)} of {len(rows)} predicted limits lie between the last smooth "
             "and the first chattering value of their sweep.")


def section_rho(ctx: Context, limits: Mapping[str, float], rho_min: float) -> None:
    runs, plan = ctx.runs, ctx.plan
    out: dict[str, Any] = {"rho_min_eq35": rho_min, "predicted_max_gs": limits["rho_max_gs"],
                           "predicted_max_jacobi": limits["rho_max_jacobi"]}
    series = []
    for alg in (GS, JACOBI):
        ref = runs[step_key(alg, 0, STEP)]
        entries = _sweep_entries(runs, [f"rho/{alg}/{r:g}" for r in plan.rhos], ref, plan.rhos, "rho")
        out[alg] = {"runs": entries, "broken_above": _edge_of(entries, "rho", _broken, "high").to_json(),
                    "off_target_below": _edge_of(entries, "rho", _off, "low").to_json()}
        series.append(Series(ALG_SHORT[alg], plan.rhos, entries, ALG_COLOUR[alg], ALG_LINE[alg]))
    ctx.data["sweeps"]["rho"] = out
    doc = ctx.doc
    doc.heading(3, "3.2 Robust gain ρ (1 ms, boundary layer)")
    doc.para(rho_text(out))
    title = f"ρ sweep (ε = {Scenario().controller.epsilon:g}, {ms(STEP)})"
    vlines = [(rho_min, "ρ_min of eq. (35)", ":"), (limits["rho_max_gs"], "predicted G = 2 (GS)", "--"),
              (limits["rho_max_jacobi"], "predicted G = 1 (Jacobi)", "-.")]
    doc.figure(fig_sweep(ctx.figdir, "sweep_rho.png", title, "robust gain ρ (rad/s²)", series, vlines),
               "ρ sweep under Gauss-Seidel and Jacobi exchange, with the lower bound of eq. (35) "
               "(`quadfmu.design.rho_bound`) and the predicted sampling limits.")
    doc.table(("ρ", "RMS e_θ GS (mrad)", "status GS", "RMS e_θ Jacobi (mrad)", "status Jacobi"),
              [[f"{r:g}", mrad(a["metrics"]["rms_theta_error"]), a["status"],
                mrad(b["metrics"]["rms_theta_error"]), b["status"]]
               for r, a, b in zip(plan.rhos, out[GS]["runs"], out[JACOBI]["runs"])])


def rho_text(out: Mapping[str, Any]) -> str:
    parts = []
    for alg in (GS, JACOBI):
        hi, lo = out[alg]["broken_above"], out[alg]["off_target_below"]
        chat = (f"chatters from ρ = {hi['bad']:g} (smooth at {hi['good']:g})" if hi["bad"] is not None
                and hi["good"] is not None else "does not chatter in the sweep" if hi["bad"] is None
                else "chatters at every ρ of the sweep")
        off = (f"misses the {mrad(TARGET_RMS)} mrad target for ρ ≤ {lo['bad']:g}" if lo["bad"] is not None
               else "meets the target at every smooth ρ")
        parts.append(f"Under {ALG_SHORT[alg]} the loop {chat} and {off}.")
    parts.append(f"Eq. (35) asks for ρ ≥ {out['rho_min_eq35']:.3g}, and the seed gives no upper "
                 f"bound; the sampled loop gain predicts one at ρ = {out['predicted_max_gs']:.3g} "
                 f"(Gauss-Seidel, G = 2) and {out['predicted_max_jacobi']:.3g} (Jacobi, G = 1).")
    return " ".join(parts)


def section_step(ctx: Context, limits: Mapping[str, float]) -> None:
    runs = ctx.runs
    steps = sorted(set(ctx.plan.steps) | {STEP})
    out: dict[str, Any] = {"steps": steps, "predicted_max_gs": limits["step_max_gs"],
                           "predicted_max_jacobi": limits["step_max_jacobi"]}
    series = []
    for alg in (GS, JACOBI):
        for mode in (0, 1, 2):
            entries = [entry(runs[step_key(alg, mode, h)], runs[step_key(alg, 0, h)], step=h) for h in steps]
            out[f"{alg}/{mode}"] = {"runs": entries,
                                    "chatters_from": _edge_of(entries, "step", _broken, "high").to_json(),
                                    "worse_than_u0_from": _edge_of(entries, "step", _worse, "high").to_json()}
            series.append(Series(f"{MODE_NAMES[mode]}, {ALG_SHORT[alg]}", [1e3 * h for h in steps], entries,
                                 MODE_COLOUR[mode], ALG_LINE[alg]))
    ctx.data["sweeps"]["step"] = out
    doc = ctx.doc
    doc.heading(3, "3.3 Communication step h")
    doc.para("The plant substeps internally at ≤ 1 ms, so only the controller's sampling changes. "
             + step_text(out))
    p = Scenario().controller
    doc.figure(fig_sweep(ctx.figdir, "sweep_step.png",
                         f"Communication-step sweep (ρ = {p.rho:g}, ε = {p.epsilon:g})",
                         "communication step h (ms)", series,
                         [(1e3 * limits["step_max_gs"], "predicted G = 2 (GS)", "--"),
                          (1e3 * limits["step_max_jacobi"], "predicted G = 1 (Jacobi)", "-.")]),
               "Step sweep for u = 0, the switching law and the boundary layer, under Gauss-Seidel and "
               "Jacobi exchange.")
    rows = []
    for h_index, h in enumerate(steps):
        row = [ms(h)]
        for alg in (GS, JACOBI):
            for mode in (0, 1, 2):
                e = out[f"{alg}/{mode}"]["runs"][h_index]
                text = mrad(e["metrics"]["rms_theta_error"])
                row.append(text if mode == 0 else f"{text} ({e['status']})")
        rows.append(row)
    header = [f"{MODE_NAMES[m].split(' (')[0]} {ALG_SHORT[a]}" for a in (GS, JACOBI) for m in (0, 1, 2)]
    doc.table(["h"] + header, rows)
    doc.para("Cells: RMS pitch error in mrad (status against the u = 0 run of the same step and algorithm).")


def _step_phrase(edge_json: Mapping[str, Any], what: str) -> str:
    if edge_json["bad"] is None:
        return f"never {what} up to the largest step"
    if edge_json["good"] is None:
        return f"{what} at every step of the sweep"
    also = edge_json.get("isolated") or []
    return (f"{what} from h = {ms(edge_json['bad'])} (not at {ms(edge_json['good'])}"
            + (f", but also at {', '.join(ms(h) for h in also)}" if also else "") + ")")


def step_text(out: Mapping[str, Any]) -> str:
    parts = []
    for alg in (GS, JACOBI):
        for mode in (1, 2):
            d = out[f"{alg}/{mode}"]
            parts.append(f"{MODE_NAMES[mode].capitalize()}, {ALG_SHORT[alg]}: "
                         f"{_step_phrase(d['chatters_from'], 'chatters')}, and "
                         f"{_step_phrase(d['worse_than_u0_from'], 'tracks worse than u = 0')}.")
    parts.append(f"Predicted limit of the boundary layer (docs/design.md): h = {ms(out['predicted_max_gs'])} "
                 f"under Gauss-Seidel, {ms(out['predicted_max_jacobi'])} under Jacobi.")
    return " ".join(parts)


def section_disturbance(ctx: Context) -> None:
    runs, scales = ctx.runs, ctx.plan.scales
    by_mode = {str(mode): [entry(runs[f"disturbance/{mode}/{s:g}"], runs[f"disturbance/0/{s:g}"], scale=s)
                           for s in scales] for mode in (0, 2)}
    ratio = [a["metrics"]["rms_theta_error"] / b["metrics"]["rms_theta_error"]
             for a, b in zip(by_mode["0"], by_mode["2"])]
    off = _edge_of(by_mode["2"], "scale", _off, "high")
    lost = edge(list(scales), [r < ROBUST_RATIO for r in ratio], "high")
    out = {"scales": list(scales), "runs": by_mode, "ratio": ratio, "off_target_from": off.to_json(),
           "ratio_lost_from": lost.to_json()}
    ctx.data["sweeps"]["disturbance"] = out
    doc = ctx.doc
    doc.heading(3, "3.4 Disturbance amplitude")
    doc.para(f"The three wind torque terms ({', '.join(f'`{k}`' for k in WIND_TORQUES)}) scaled together. "
             + disturbance_text(off, lost, ratio))
    doc.figure(fig_disturbance(ctx.figdir, out), "Disturbance sweep: (a) RMS pitch error with and without "
               "the robust term, (b) their ratio.")
    doc.table(("scale", "RMS e_θ u = 0 (mrad)", "RMS e_θ boundary layer (mrad)", "ratio", "max |φ| (mrad)",
               "status"),
              [[f"×{s:g}", mrad(a["metrics"]["rms_theta_error"]), mrad(b["metrics"]["rms_theta_error"]),
                f"{r:.3g}", mrad(b["metrics"]["max_abs_phi"]), b["status"]]
               for s, a, b, r in zip(scales, by_mode["0"], by_mode["2"], ratio)])


def disturbance_text(off: Edge, lost: Edge, ratio: Sequence[float]) -> str:
    first = (f"The boundary layer meets the {mrad(TARGET_RMS)} mrad target up to ×{off.good:g} of the "
             f"seed-scenario torques and misses it from ×{off.bad:g}. " if off.bad is not None and off.good
             else "The boundary layer meets the target over the whole sweep. " if off.bad is None
             else "The boundary layer misses the target at every amplitude. ")
    second = (f"The robust term keeps cutting the error at least {ROBUST_RATIO:g}× up to ×{lost.good:g} "
              f"and loses that from ×{lost.bad:g}." if lost.bad is not None and lost.good is not None else
              f"The robust term cuts the error {min(ratio):.3g}× to {max(ratio):.3g}× at every amplitude: "
              "inside the layer the loop is linear, so the error grows in proportion to the torque.")
    return first + second


def section_sweeps(ctx: Context) -> None:
    from quadfmu.design import rho_bound

    ctx.data["sweeps"] = {}
    limits = loop_gain_limits(Scenario())
    rho_min = rho_bound().rho_min
    ctx.data["sweeps"]["loop_gain"] = limits
    ctx.doc.heading(2, "3. Sweeps")
    ctx.doc.para(f"The design notes (docs/design.md) predict the sampling limit from the loop gain "
                 f"G = h ρ b/(ε cos θ_max) per step, {limits['G']:.3g} at the defaults: the sampled layer "
                 "loop is stable for G < 2 under Gauss-Seidel and G < 1 under Jacobi. The sweeps test it.")
    section_epsilon(ctx, limits)
    section_rho(ctx, limits, rho_min)
    section_step(ctx, limits)
    section_disturbance(ctx)
    section_predictions(ctx)


def section_multi_axis(ctx: Context) -> None:
    runs = ctx.runs
    rows = {rid: runs[f"multi/{rid}"] for rid, _, _ in MULTI_AXIS}
    ref = rows["imperfect_mode0"]
    ctx.data["multi_axis"] = {"manoeuvre": MANOEUVRE,
                              "runs": {rid: entry(rec, ref, label=label)
                                       for (rid, label, _), rec in zip(MULTI_AXIS, rows.values())}}
    doc = ctx.doc
    doc.heading(2, "4. Multi-axis manoeuvre")
    doc.para("Roll 0 → {phi_end:g} rad over [{phi_t0:g}, {phi_t1:g}] s, pitch 0 → {theta_end:g} rad over "
             "[{theta_t0:g}, {theta_t1:g}] s and yaw 0 → {psi_end:g} rad over [{psi_t0:g}, {psi_t1:g}] s, "
             "with the default disturbances: the rates overlap, so the Coriolis and gyroscopic "
             "terms that eq. (40) drops are exercised. The roll and yaw columns now measure the "
             "errors from their references, not parasitic motion.".format(
                 **{k.split(".")[1]: v for k, v in MANOEUVRE.items()}))
    doc.table(ABLATION_HEADER, [ablation_row(label, rows[rid]) for rid, label, _ in MULTI_AXIS])
    r0, r2, e0, e2 = (rows[k] for k in ("imperfect_mode0", "imperfect_mode2", "exact_mode0", "exact_mode2"))
    worst2 = max(r2["max_abs_phi"], r2["max_abs_psi"])
    doc.para(f"Exact compensation alone takes the RMS pitch error from {mrad(r0['rms_theta_error'])} to "
             f"{mrad(e0['rms_theta_error'])} mrad; the boundary layer takes it to "
             f"{mrad(r2['rms_theta_error'])} mrad (imperfect) and {mrad(e2['rms_theta_error'])} mrad "
             "(exact). With the boundary layer and "
             f"imperfect compensation the largest roll or yaw error is {mrad(worst2)} mrad "
             f"({'within' if worst2 < PARASITIC_LIMIT else 'above'} the {mrad(PARASITIC_LIMIT)} mrad "
             "parasitic limit of the single-axis case).")
    doc.figure(fig_multi_axis(runs, ctx.figdir), "Multi-axis manoeuvre: references and response (left), "
               "tracking errors of the four variants (right).")


def _uncertainty_entry(rec: RunRecord, ref: RunRecord, factor: str, level: float) -> dict[str, Any]:
    e = entry(rec, ref, factor=factor, level=level)
    m = rec.metrics
    e.update(rms_theta_error=m["rms_theta_error"], chattering_index=m["chattering_index"],
             max_parasitic=max(m["max_abs_phi"], m["max_abs_psi"]))
    return e


def section_uncertainty(ctx: Context) -> None:
    runs = ctx.runs
    nominal_rec, ref = runs["ablation/imperfect_mode2"], runs["ablation/imperfect_mode0"]
    factors: dict[str, list[dict[str, Any]]] = {}
    for f, lv in uncertainty_cases(ctx.plan):
        factors.setdefault(f, []).append(_uncertainty_entry(runs[f"uncertainty/{f}/{lv:g}"], ref, f, lv))
    nominal = _uncertainty_entry(nominal_rec, ref, "none", 1.0)
    everything = [e for es in factors.values() for e in es]
    spread = {k: {"min": min(e[k] for e in everything), "max": max(e[k] for e in everything)}
              for k in ("rms_theta_error", "max_parasitic", "chattering_index")}
    effect = {f: max(abs(e["rms_theta_error"] - nominal["rms_theta_error"]) for e in es)
              for f, es in factors.items()}
    out = {"levels": list(ctx.plan.levels), "factors": factors, "nominal": nominal, "spread": spread,
           "largest_rms_change": effect, "statuses": sorted({e["status"] for e in everything})}
    ctx.data["uncertainty"] = out
    doc = ctx.doc
    doc.heading(2, "5. Parameter uncertainty")
    factors_text = ", ".join(f"{f} ({', '.join(f'`{n}`' for n in names)})" for f, names in UNCERTAIN.items())
    doc.para("The plant's parameters are set apart from the controller's estimates, which stay nominal: "
             f"{factors_text}, "
             f"one at a time at ×{', ×'.join(f'{lv:g}' for lv in ctx.plan.levels)}, and all together at "
             f"×{min(ctx.plan.levels):g} and ×{max(ctx.plan.levels):g}; boundary layer, 1 ms, default "
             "disturbances. " + uncertainty_text(out))
    doc.table(("quantity", "nominal", "min", "max"),
              [["RMS e_θ (mrad)", mrad(nominal["rms_theta_error"]), mrad(spread["rms_theta_error"]["min"]),
                mrad(spread["rms_theta_error"]["max"])],
               ["max parasitic |φ|, |ψ| (mrad)", mrad(nominal["max_parasitic"]),
                mrad(spread["max_parasitic"]["min"]), mrad(spread["max_parasitic"]["max"])],
               ["chattering (rad/s²)", g3(nominal["chattering_index"]), g3(spread["chattering_index"]["min"]),
                g3(spread["chattering_index"]["max"])]])
    doc.table(["factor"] + [f"×{lv:g}" for lv in ctx.plan.levels],
              [[f] + [mrad(next((e["rms_theta_error"] for e in factors[f] if e["level"] == lv), math.nan))
                      for lv in ctx.plan.levels] for f in factors])
    doc.para("Second table: RMS pitch error (mrad) per case.")
    doc.figure(fig_uncertainty(ctx.figdir, out), "Plant parameters off the controller's estimates: RMS pitch "
               "error, largest parasitic angle and chattering index per factor and level.")


def uncertainty_text(out: Mapping[str, Any]) -> str:
    spread, effect = out["spread"], out["largest_rms_change"]
    still = (f"every case meets the {mrad(TARGET_RMS)} mrad target" if spread["rms_theta_error"]["max"]
             <= TARGET_RMS else f"some cases miss the {mrad(TARGET_RMS)} mrad target")
    none = [f for f, v in effect.items() if v < 1e-9]
    twins = [(a, b) for a in effect for b in effect if a < b and a != "all" and b != "all"
             and _same_runs(out["factors"][a], out["factors"][b])]
    text = (f"The RMS pitch error ranges over {mrad(spread['rms_theta_error']['min'])}-"
            f"{mrad(spread['rms_theta_error']['max'])} mrad: {still}; statuses seen: "
            f"{', '.join(out['statuses'])}.")
    if none:
        text += f" {', '.join(none)} changes nothing on the stand (the centre of mass is fixed)."
    for a, b in twins:
        text += f" {a} and {b} give the same runs: the torques depend on their product only."
    return text


def _same_runs(a: Sequence[Mapping[str, Any]], b: Sequence[Mapping[str, Any]]) -> bool:
    return len(a) == len(b) and all(
        math.isclose(x["rms_theta_error"], y["rms_theta_error"], rel_tol=1e-9) for x, y in zip(a, b))


# ---------------------------------------------------------------------------------------------
# Claims
# ---------------------------------------------------------------------------------------------


def _claim(cid: str, claim: str, verdict: str, evidence: str, where: str) -> dict[str, str]:
    return {"id": cid, "claim": claim, "verdict": verdict, "evidence": evidence, "where": where}


def claim_tracking(d: Mapping[str, Any], fig: Callable[[str], str]) -> dict[str, str]:
    m2, m0 = d["ablation"]["imperfect_mode2"]["metrics"], d["ablation"]["imperfect_mode0"]["metrics"]
    ratio = m0["rms_theta_error"] / m2["rms_theta_error"]
    unc = d["uncertainty"]
    single = max(e["rms_theta_error"] for f, es in unc["factors"].items() if f != "all" for e in es)
    together = unc["factors"]["all"]
    dist = d["sweeps"]["disturbance"]["off_target_from"]
    checks = [m2["rms_theta_error"] <= TARGET_RMS, ratio >= ROBUST_RATIO, single <= TARGET_RMS]
    verdict = "holds" if all(checks) else "holds in part" if any(checks) else "does not hold"
    where_lost = (f"is missed from ×{dist['bad']:g} the seed-scenario torques" if dist["bad"] is not None
                  else "holds over the whole disturbance sweep")
    extremes = ", ".join(f"{mrad(e['rms_theta_error'])} mrad at ×{e['level']:g}" for e in together)
    return _claim("tracking", "Pitch tracking with very good robustness to unmodelled dynamics and "
                  "disturbances", verdict,
                  f"RMS pitch error {mrad(m2['rms_theta_error'])} mrad (target ≤ {mrad(TARGET_RMS)}), "
                  f"{ratio:.3g}× below u = 0 (needed ≥ {ROBUST_RATIO:g}×); ≤ {mrad(single)} mrad with any "
                  f"one plant parameter off by up to {_max_offset(unc['levels'])} (needed ≤ "
                  f"{mrad(TARGET_RMS)}); all parameters off together: {extremes}; the target {where_lost}.",
                  f"ablation table, {fig('ablation.png')}, sections 3.4 and 5")


def _max_offset(levels: Sequence[float]) -> str:
    return f"{100 * max(abs(lv - 1.0) for lv in levels):.0f} %"


def claim_parasitic(d: Mapping[str, Any], fig: Callable[[str], str]) -> dict[str, str]:
    m2, m0 = d["ablation"]["imperfect_mode2"]["metrics"], d["ablation"]["imperfect_mode0"]["metrics"]
    worst = max(m2["max_abs_phi"], m2["max_abs_psi"])
    unc = d["uncertainty"]["spread"]["max_parasitic"]["max"]
    verdict = ("holds" if worst < PARASITIC_LIMIT and unc < PARASITIC_LIMIT
               else "holds in part" if worst < PARASITIC_LIMIT else "does not hold")
    return _claim("parasitic", "Parasitic roll and yaw (almost) zero", verdict,
                  f"max |φ| = {mrad(m2['max_abs_phi'])} mrad, max |ψ| = {mrad(m2['max_abs_psi'])} mrad "
                  f"(limit {mrad(PARASITIC_LIMIT)}; without robust term {mrad(m0['max_abs_phi'])} and "
                  f"{mrad(m0['max_abs_psi'])} mrad); ≤ {mrad(unc)} mrad over the parameter grid.",
                  f"{fig('seed_experiment.png')} (c), ablation table")


def claim_chattering(d: Mapping[str, Any], fig: Callable[[str], str]) -> dict[str, str]:
    a = d["ablation"]
    c0, c1, c2 = (a[f"imperfect_mode{i}"]["metrics"]["chattering_index"] for i in (0, 1, 2))
    s1, s2 = (a[f"imperfect_mode{i}"]["metrics"]["saturation_share"] for i in (1, 2))
    checks = [c2 <= SMOOTH_FACTOR * c0, c1 >= SWITCHING_RATIO * c2]
    verdict = "holds" if all(checks) else "holds in part" if any(checks) else "does not hold"
    return _claim("chattering", "Chattering eliminated by the boundary layer", verdict,
                  f"chattering index {g3(c2)} rad/s² with the boundary layer, {g3(c0)} without robust term "
                  f"(allowed ≤ {SMOOTH_FACTOR:g}×), {g3(c1)} with the switching law ({c1 / c2:.3g}×, needed "
                  f"≥ {SWITCHING_RATIO:g}×); rotors at a limit {pct(s2)} % against {pct(s1)} % of the time.",
                  f"{fig('ablation.png')} (b), ablation table")


def claim_small_epsilon(d: Mapping[str, Any], fig: Callable[[str], str]) -> dict[str, str]:
    eps = d["sweeps"]["epsilon"][GS]
    low, diverged = eps["broken_below"], eps["diverged"]
    predicted = d["sweeps"]["epsilon"]["predicted_min_gs"]
    if low["bad"] is None:
        return _claim("small_epsilon", "Too small ε leads to instability", "does not hold",
                      "no ε of the sweep makes the 1 ms loop chatter or diverge",
                      f"{fig('sweep_epsilon.png')}, section 3.1")
    verdict = "holds" if low["monotone"] else "holds in part"
    bad = [e for e in eps["runs"] if e["epsilon"] <= low["bad"]]
    sat = min(e["metrics"]["saturation_share"] for e in bad)
    nature = ("the attitude diverges at ε = " + ", ".join(f"{x:.3g}" for x in diverged) if diverged else
              f"the layer loop loses stability into a limit cycle at the rotor limits (rotors saturated "
              f"≥ {pct(sat)} % of the time); the attitude stays bounded, no run diverges")
    return _claim("small_epsilon", "Too small ε leads to instability", verdict,
                  f"for ε ≤ {low['bad']:.3g} (smooth from {g3(low['good'])}; predicted G = 2 at "
                  f"{predicted:.3g}) {nature}.", f"{fig('sweep_epsilon.png')}, section 3.1")


def claim_sampling(d: Mapping[str, Any], fig: Callable[[str], str]) -> dict[str, str]:
    st = d["sweeps"]["step"]
    runs = st[f"{GS}/1"]["runs"]
    diverged = [e["step"] for e in runs if e["flags"]["diverged"]]
    worse = [e["step"] for e in runs if e["flags"]["worse than u = 0"]]
    rms = [e["metrics"]["rms_theta_error"] for e in runs]
    if diverged:
        verdict, nature = "holds", f"the loop diverges at h = {', '.join(ms(h) for h in diverged)}"
    elif worse:
        verdict = "holds (bounded: no divergence)"
        nature = (f"at h = {', '.join(ms(h) for h in worse)} the switching law tracks worse than no robust "
                  "term at all; the rotor limits keep the attitude bounded")
    else:
        verdict, nature = "does not hold", "the switching law never tracks worse than u = 0"
    return _claim("sampling", "A low sampling rate can destabilise the switching law", verdict,
                  f"RMS pitch error of the switching law {mrad(rms[0])} mrad at {ms(st['steps'][0])} to "
                  f"{mrad(rms[-1])} mrad at {ms(st['steps'][-1])} (Gauss-Seidel); {nature}.",
                  f"{fig('sweep_step.png')}, section 3.3")


def _finding_coarse_step(d: Mapping[str, Any]) -> str | None:
    st = d["sweeps"]["step"]
    bl = st[f"{GS}/2"]["chatters_from"]
    if bl["bad"] is None:
        return None
    h = bl["bad"]
    sw, ly = (next(e for e in st[f"{GS}/{m}"]["runs"] if e["step"] == h) for m in (1, 2))
    return (f"**The boundary-layer law breaks at a coarse step too.** Under Gauss-Seidel it chatters from "
            f"h = {ms(h)} (smooth at {ms(bl['good'])}; predicted {ms(st['predicted_max_gs'])}); there its "
            f"RMS pitch error is {mrad(ly['metrics']['rms_theta_error'])} mrad against "
            f"{mrad(sw['metrics']['rms_theta_error'])} mrad for the switching law. The seed warns about the "
            "sampling rate only for the switching law.")


def _finding_jacobi(d: Mapping[str, Any]) -> str | None:
    st, rho = d["sweeps"]["step"], d["sweeps"]["rho"]
    gs, jac = st[f"{GS}/2"]["chatters_from"], st[f"{JACOBI}/2"]["chatters_from"]
    if jac["bad"] is None or (gs["bad"] is not None and jac["bad"] >= gs["bad"]):
        return None
    return (f"**Jacobi exchange shrinks the margin.** With every connection one step late (libcosim, "
            f"FMPy's container) the boundary layer chatters from h = {ms(jac['bad'])} (predicted "
            f"{ms(st['predicted_max_jacobi'])}; Gauss-Seidel: {ms(gs['bad'])}), and at {ms(STEP)} from "
            f"ρ = {g3(rho[JACOBI]['broken_above']['bad'])} instead of "
            f"ρ = {g3(rho[GS]['broken_above']['bad'])}.")


def _finding_rho_upper(d: Mapping[str, Any]) -> str | None:
    rho = d["sweeps"]["rho"]
    bad = rho[GS]["broken_above"]["bad"]
    if bad is None:
        return None
    return (f"**ρ has an upper bound.** Eq. (35) bounds ρ from below only (ρ ≥ {rho['rho_min_eq35']:.3g} "
            f"here); at {ms(STEP)} the loop chatters from ρ = {g3(bad)} under Gauss-Seidel (predicted "
            f"{rho['predicted_max_gs']:.3g}): the layer's gain ρ/ε meets the sampling limit.")


def _finding_bounded(d: Mapping[str, Any]) -> str | None:
    eps, st = d["sweeps"]["epsilon"], d["sweeps"]["step"]
    sweep_runs = [e for k, v in list(st.items()) + list(eps.items()) if "/" in k or k in (GS, JACOBI)
                  for e in v["runs"]]
    if eps[GS]["broken_below"]["bad"] is None or any(e["flags"]["diverged"] for e in sweep_runs):
        return None
    return ("**\"Instability\" is bounded.** Neither too small an ε nor too coarse a step makes the "
            "attitude diverge in any run here: the rotor limits (the mixer clips at Ω_max) turn the "
            "unstable sampled layer loop into a limit cycle, the switching law's chattering.")


def _finding_ideal(d: Mapping[str, Any]) -> str | None:
    ideal, bare = d["ablation"]["ideal"]["metrics"], d["ablation"]["ideal_no_drag"]["metrics"]
    if not ideal["rms_theta_error"] > 10 * bare["rms_theta_error"]:
        return None
    return (f"**The ideal IDC is not ideal here.** Exact compensation without wind torques leaves "
            f"{mrad(ideal['rms_theta_error'])} mrad RMS, "
            f"{ideal['rms_theta_error'] / bare['rms_theta_error']:.3g}× "
            "the error without rotational drag: the drag K_m Θ̇ of eq. (18) is outside M̂ and N̂, so "
            "\"exact\" compensation is exact only for the rigid body.")


def _finding_margin(d: Mapping[str, Any]) -> str | None:
    together = [e for e in d["uncertainty"]["factors"]["all"] if e["rms_theta_error"] > TARGET_RMS]
    dist = d["sweeps"]["disturbance"]["off_target_from"]
    if not together and dist["bad"] is None:
        return None
    parts = [f"with every plant parameter at ×{e['level']:g} of the controller's estimates (so the torque "
             f"per commanded torque, ∝ d·b, at ×{e['level'] ** 2:.2g}) the RMS pitch error is "
             f"{mrad(e['rms_theta_error'])} mrad" for e in together]
    if dist["bad"] is not None:
        run = next(e for e in d["sweeps"]["disturbance"]["runs"]["2"] if e["scale"] == dist["bad"])
        parts.append(f"with the wind torques at ×{dist['bad']:g} it is "
                     f"{mrad(run['metrics']['rms_theta_error'])} mrad")
    return (f"**The robustness margin is modest.** Against the {mrad(TARGET_RMS)} mrad target: "
            + "; ".join(parts) + ". Inside the layer the robust term is a linear feedback, so the error "
            "grows with what it has to reject.")


def _finding_linear_layer(d: Mapping[str, Any]) -> str | None:
    ex = d["experiment"]
    if ex["max_z_norm_over_epsilon"] >= 1.0:
        return None
    g = ex["gains"]
    return (f"**The layer is never left.** In the seed's scenario ‖z‖ peaks at "
            f"{100 * ex['max_z_norm_over_epsilon']:.3g} % of ε, so the saturated branch of eq. (38) never "
            f"acts: the boundary-layer law is the linear feedback (ρ/ε) z, which adds a stiffness ρa/ε = "
            f"{g['layer_stiffness']:.3g} 1/s² to K_p = {g['kp']:.3g} and a damping ρb/ε = "
            f"{g['layer_damping']:.3g} 1/s to K_d = {g['kd']:.3g}. That high damping gain is what the "
            "sampling limits of section 3.5 bound.")


FINDINGS = (_finding_linear_layer, _finding_coarse_step, _finding_jacobi, _finding_rho_upper,
            _finding_bounded, _finding_ideal, _finding_margin)


def contradictions(d: Mapping[str, Any]) -> list[str]:
    """What the runs show beyond, or against, the seed: each finding only if the numbers say so."""
    return [text for text in (f(d) for f in FINDINGS) if text is not None]


def section_claims(ctx: Context) -> None:
    d = ctx.data
    claims = [c(d, ctx.doc.ref) for c in (claim_tracking, claim_parasitic, claim_chattering,
                                          claim_small_epsilon, claim_sampling)]
    found = contradictions(d)
    d["claims"] = {c["id"]: c for c in claims}
    d["contradictions"] = found
    doc = ctx.doc
    doc.heading(2, "6. The seed's claims")
    doc.para("Each verdict is computed from the runs above with the thresholds given in the evidence.")
    doc.table(("claim", "verdict", "evidence", "where"),
              [[c["claim"], f"**{c['verdict']}**", c["evidence"], c["where"]] for c in claims])
    doc.heading(3, "Beyond, or against, the seed")
    doc.bullets(found or ["Nothing in these runs contradicts the seed."])


def section_reproduction(ctx: Context, cross: Mapping[str, Any], total: float) -> None:
    ctx.data["cross_check"] = cross
    doc = ctx.doc
    doc.heading(2, "7. Reproduction")
    diff = cross["max_abs_difference"]
    same = "bit-identical" if diff == 0.0 else f"equal to {diff:.1e}"
    doc.para(f"Cross-check: the boundary-layer row run again in the direct engine (`simulate_direct`, no "
             f"FMI) is {same} to the FMU run over the {cross['columns']} recorded columns "
             f"({cross['wall_time']:.2f} s against {cross['fmu_wall_time']:.2f} s of wall time).")
    doc.para(f"Regenerate with `quadfmu report --output-dir DIR{' --quick' if ctx.plan.quick else ''}`; "
             f"this one took {total:.0f} s of wall time for {ctx.runs.count} runs "
             f"({ctx.runs.master_time():.0f} s inside the master). The thresholds are module constants "
             "of `quadfmu/report.py`. Environment: "
             + ", ".join(f"{k} {v}" for k, v in ctx.data["environment"].items()) + ".")


# ---------------------------------------------------------------------------------------------
# The command
# ---------------------------------------------------------------------------------------------


def environment() -> dict[str, str]:
    """Versions of what the runs depend on."""
    import platform

    import fmpy
    import numpy

    return {"python": platform.python_version(), "fmpy": fmpy.__version__, "numpy": numpy.__version__,
            "platform": platform.platform()}


def cross_check(runs: Runner) -> dict[str, Any]:
    """The boundary-layer ablation row again in the direct engine, compared column by column."""
    import numpy as np

    from quadfmu.engine import simulate_direct

    rec = runs["ablation/imperfect_mode2"]
    started = time.perf_counter()
    direct = simulate_direct(rec.spec.scenario(), step=rec.spec.step, algorithm=rec.spec.algorithm)
    wall = time.perf_counter() - started
    cols = [n for n in rec.signals if n in direct.names]
    diff = max(float(np.max(np.abs(rec.signals[n] - direct.array(n)))) for n in cols)
    runs.progress(runs.count + 1, runs.count + 1, "cross-check: the boundary-layer row, direct engine", wall)
    return {"run": rec.spec.key, "columns": len(cols), "max_abs_difference": diff, "wall_time": wall,
            "fmu_wall_time": rec.wall}


@contextlib.contextmanager
def system(ssp: str | None, log: Callable[[str], None]) -> Iterator[Path]:
    """The SSP to run: the one given, or a fresh build in a temporary folder."""
    if ssp is not None:
        path = Path(ssp)
        if not path.is_file():
            raise QuadFmuError(f"--ssp {path} does not exist")
        yield path
        return
    from quadfmu.build import build_all

    with tempfile.TemporaryDirectory(prefix="quadfmu_report_") as tmp:
        started = time.perf_counter()
        built = build_all(Path(tmp) / "fmus", Path(tmp) / "ssp", container=False, log=lambda *_: None)
        log(f"built the FMUs and {built.ssp.name} in {time.perf_counter() - started:.1f} s")
        yield built.ssp


def _json_safe(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if hasattr(value, "item"):  # numpy scalars
        return _json_safe(value.item())
    return value


def clean(out: Path) -> Path:
    """Remove what an earlier report wrote; return the figures folder."""
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    for old in figdir.glob("*.png"):
        old.unlink()
    for name in ("report.md", "report.html", "metrics.json"):
        (out / name).unlink(missing_ok=True)
    return figdir


def headline(ctx: Context, out: Path) -> str:
    """A snippet for the project README: the headline figure and the ablation table."""
    base = Path.cwd()
    fig = Path(os.path.relpath(out / ctx.headline_figure, base)).as_posix()
    report = Path(os.path.relpath(out / "report.md", base)).as_posix()
    table = Doc.table_markdown(*ctx.ablation_table[1]) if ctx.ablation_table else ""
    return (f"![Ablation: pitch error, rotor-speed chattering and RMS error per variant]({fig})\n\n"
            f"{table}\n\nSeed scenario through the FMUs, 1 ms, Gauss-Seidel; from `quadfmu report` "
            f"([{report}]({report})).\n")


def build_report(ctx: Context, cross: Mapping[str, Any], total: float) -> None:
    section_intro(ctx)
    section_experiment(ctx)
    section_ablation(ctx)
    section_sweeps(ctx)
    section_multi_axis(ctx)
    section_uncertainty(ctx)
    section_claims(ctx)
    section_reproduction(ctx, cross, total)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--output-dir", default="report", metavar="DIR",
                        help="where report.md, report.html, figures/ and metrics.json go (default report)")
    parser.add_argument("--quick", action="store_true", help="coarser sweeps (about a minute)")
    parser.add_argument("--ssp", default=None, metavar="SSP",
                        help="run this system instead of building the FMUs and the SSP afresh")
    parser.add_argument("--headline", default=None, metavar="FILE",
                        help="also write a README snippet (headline figure and ablation table), with "
                             "links relative to the current directory")


def run(args: argparse.Namespace) -> int:
    started = time.perf_counter()
    plan = make_plan(args.quick)
    out = Path(args.output_dir)
    specs = all_specs(plan)
    print(f"quadfmu report: {'quick' if plan.quick else 'full'} plan, {len(specs)} experiments "
          f"into {out}", flush=True)
    with system(args.ssp, lambda text: print(text, flush=True)) as ssp:
        runs = Runner(ssp)
        runs.run_all(specs)
    cross = cross_check(runs)
    figdir = clean(out)
    ctx = Context(plan, runs, figdir)
    ctx.data.update(generated_by="quadfmu report", quick=plan.quick, stop_time=STOP_TIME, step=STEP,
                    thresholds={"target_rms": TARGET_RMS, "parasitic_limit": PARASITIC_LIMIT,
                                "chatter_factor": CHATTER_FACTOR, "robust_ratio": ROBUST_RATIO,
                                "smooth_factor": SMOOTH_FACTOR, "switching_ratio": SWITCHING_RATIO},
                    distinct_runs=runs.count, environment=environment())
    build_report(ctx, cross, time.perf_counter() - started)
    total = time.perf_counter() - started
    ctx.data["wall_time"] = total
    (out / "metrics.json").write_text(json.dumps(_json_safe(ctx.data), indent=1, allow_nan=False) + "\n")
    (out / "report.md").write_text(ctx.doc.markdown())
    (out / "report.html").write_text(ctx.doc.html("quadfmu report"))
    if args.headline:
        target = Path(args.headline)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(headline(ctx, out))
    print(f"wrote {out / 'report.md'}, report.html, metrics.json and {len(ctx.doc.figures)} figures "
          f"in {total:.1f} s", flush=True)
    return 0
