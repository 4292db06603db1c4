"""The sweep sections: epsilon, rho, the communication step and the disturbance amplitude."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from quadfmu.models.scenario import STEP, Scenario
from quadfmu.studies.report.classify import Edge, broken, edge, loop_gain_limits
from quadfmu.studies.report.doc import Doc, g3, mrad, ms, pct
from quadfmu.studies.report.figures import (
    ALG_COLOUR,
    ALG_LINE,
    MODE_COLOUR,
    Series,
    fig_disturbance,
    fig_sweep,
)
from quadfmu.studies.report.plan import (
    ALG_SHORT,
    MODE_NAMES,
    ROBUST_RATIO,
    TARGET_RMS,
    WIND_TORQUES,
    epsilon_key,
    step_key,
)
from quadfmu.studies.report.runs import GS, JACOBI, Runner, RunRecord
from quadfmu.studies.report.sections import Context, entry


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
               "(`quadfmu.studies.design.rho_bound`) and the predicted sampling limits.")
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
    from quadfmu.studies.design import rho_bound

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


