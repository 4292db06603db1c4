"""The thresholds of the verdicts and the experiment plan: which runs each section needs."""

from __future__ import annotations

from dataclasses import dataclass

from quadfmu.models.scenario import STEP, Scenario
from quadfmu.studies.report.runs import GS, JACOBI, RunSpec, spec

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


