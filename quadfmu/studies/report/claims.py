"""The verdicts on the seed's claims, and the findings beyond them."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from quadfmu.models.scenario import STEP
from quadfmu.studies.report.doc import g3, mrad, ms, pct
from quadfmu.studies.report.plan import (
    PARASITIC_LIMIT,
    ROBUST_RATIO,
    SMOOTH_FACTOR,
    SWITCHING_RATIO,
    TARGET_RMS,
)
from quadfmu.studies.report.runs import GS, JACOBI
from quadfmu.studies.report.sections import Context


def _claim(cid: str, claim: str, verdict: str, evidence: str, where: str) -> dict[str, str]:
    return {"id": cid, "claim": claim, "verdict": verdict, "evidence": evidence, "where": where}


def _verdict(checks: Sequence[bool]) -> str:
    """A claim tested by several checks: it holds if all pass, in part if some do."""
    return "holds" if all(checks) else "holds in part" if any(checks) else "does not hold"


def claim_tracking(d: Mapping[str, Any], fig: Callable[[str], str]) -> dict[str, str]:
    m2, m0 = d["ablation"]["imperfect_mode2"]["metrics"], d["ablation"]["imperfect_mode0"]["metrics"]
    ratio = m0["rms_theta_error"] / m2["rms_theta_error"]
    unc = d["uncertainty"]
    single = max(e["rms_theta_error"] for f, es in unc["factors"].items() if f != "all" for e in es)
    together = unc["factors"]["all"]
    dist = d["sweeps"]["disturbance"]["off_target_from"]
    checks = [m2["rms_theta_error"] <= TARGET_RMS, ratio >= ROBUST_RATIO, single <= TARGET_RMS]
    verdict = _verdict(checks)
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
    verdict = _verdict(checks)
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
    doc.heading(2, "8. The seed's claims")
    doc.para("Each verdict is computed from the runs above with the thresholds given in the evidence.")
    doc.table(("claim", "verdict", "evidence", "where"),
              [[c["claim"], f"**{c['verdict']}**", c["evidence"], c["where"]] for c in claims])
    doc.heading(3, "Beyond, or against, the seed")
    doc.bullets(found or ["Nothing in these runs contradicts the seed."])


def section_reproduction(ctx: Context, cross: Mapping[str, Any], total: float) -> None:
    ctx.data["cross_check"] = cross
    doc = ctx.doc
    doc.heading(2, "9. Reproduction")
    diff = cross["max_abs_difference"]
    same = "bit-identical" if diff == 0.0 else f"equal to {diff:.1e}"
    doc.para(f"Cross-check: the boundary-layer row run again in the direct engine (`simulate_direct`, no "
             f"FMI) is {same} to the FMU run over the {cross['columns']} recorded columns "
             f"({cross['wall_time']:.2f} s against {cross['fmu_wall_time']:.2f} s of wall time).")
    doc.para(f"Regenerate with `quadfmu report --output-dir DIR{' --quick' if ctx.plan.quick else ''}`; "
             f"this one took {total:.0f} s of wall time for {ctx.runs.count} runs and the cross-check "
             f"({ctx.runs.master_time():.0f} s inside the master; the figures and files are written after). "
             "The thresholds are module constants "
             "of `quadfmu/studies/report/plan.py`. Environment: "
             + ", ".join(f"{k} {v}" for k, v in ctx.data["environment"].items()) + ".")


