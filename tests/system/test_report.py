"""``quadfmu report --quick``: the files it writes, and the seed's claims read from its metrics.

The quick report runs once for the module. The claims are checked against the
raw metrics of the runs, with the thresholds of the task, not against the report's own
verdicts only.

The tests of the quick report are marked slow: its 108 runs on a Dask cluster are minutes of
CPU, more than the README's test command can spend (it must stay under 6 minutes on a 2-core
machine, set-up included). ``.ci/run`` runs them after it (``pytest -m slow``).
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from quadfmu.cli import main
from quadfmu.studies.report.classify import edge, flags, status
from quadfmu.studies.report.plan import ABLATION

QUICK_REPORT = pytest.mark.slow  # needs the quick report (the module docstring says why)
PNG = b"\x89PNG\r\n\x1a\n"
PROGRESS = re.compile(r"^\[\s*\d+/\d+\] .+ \d+\.\d\d s  \(elapsed +\d+\.\d s\)")


@pytest.fixture(scope="module")
def report(built, tmp_path_factory):
    """Run the quick report into a temporary folder; return (folder, stdout, metrics.json).
    It runs the session's FMUs (``--ssp``): its own build, the default, runs in the slow pass
    (the README's *Slow* report block)."""
    base = tmp_path_factory.mktemp("report")
    out = base / "out"
    out.mkdir()
    (out / "figures").mkdir()
    (out / "figures" / "stale.png").write_bytes(PNG)  # left by an earlier report: must go
    (out / ".quadfmu-report.json").write_text(  # the earlier report's manifest: it is the report's
        json.dumps({"tool": "quadfmu report", "files": ["figures/stale.png"]}))
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        rc = main(["report", "--quick", "--ssp", str(built.ssp), "--output-dir", str(out),
                   "--headline", str(base / "headline.md")])
    assert rc == 0
    data = json.loads((out / "metrics.json").read_text())
    return out, stdout.getvalue(), data


@pytest.fixture(scope="module")
def ablation(report):
    return {row: rec["metrics"] for row, rec in report[2]["ablation"].items()}


def _all_runs(node):
    """Every run record (a dict with "metrics" and "engine") anywhere in metrics.json."""
    if isinstance(node, dict):
        if "metrics" in node and "engine" in node:
            yield node
        for value in node.values():
            yield from _all_runs(value)
    elif isinstance(node, list):
        for value in node:
            yield from _all_runs(value)


@QUICK_REPORT
def test_report_md_and_html_reference_figures_that_exist(report):
    out, _, _ = report
    md = (out / "report.md").read_text()
    page = (out / "report.html").read_text()
    in_md = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    in_html = re.findall(r'<img src="([^"]+)"', page)
    assert len(in_md) >= 8 and in_md == in_html
    for name in in_md:
        path = out / name
        assert path.is_file() and path.read_bytes()[:8] == PNG and path.stat().st_size > 10_000, name
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(Path(n).name for n in in_md)
    assert page.startswith("<!DOCTYPE html>") and "<table>" in page
    assert not re.search(r'(src|href)="https?://', page), "the HTML must be self-contained"
    for section in ("1. The seed's experiment", "2. Ablation", "3. Sweeps", "4. Multi-axis manoeuvre",
                    "5. Parameter uncertainty",
                    "6. Free flight: the outer position loop (the seed's future work)",
                    "7. Beyond the ideal loop: motors, sensors and faults",
                    "8. The seed's claims", "9. Reproduction"):
        assert f"## {section}" in md and f"<h2>{section}</h2>" in page


@QUICK_REPORT
def test_progress_has_one_line_per_run_with_its_time(report):
    _, stdout, data = report
    lines = [ln for ln in stdout.splitlines() if PROGRESS.match(ln)]
    assert len(lines) == data["distinct_runs"]
    assert data["distinct_runs"] >= 80
    # the first line announces the count the progress lines count up to, and the direct-engine
    # cross-check is shown outside the count
    announced = int(re.search(r"plan, (\d+) runs", stdout.splitlines()[0]).group(1))
    counters = [tuple(map(int, re.match(r"^\[\s*(\d+)/(\d+)\]", ln).groups())) for ln in lines]
    assert counters == [(i, announced) for i in range(1, announced + 1)]
    assert [ln for ln in stdout.splitlines() if ln.lstrip().startswith("[check] cross-check")]


@QUICK_REPORT
def test_every_run_went_through_the_fmus_and_the_direct_engine_agrees(report):
    _, _, data = report
    runs = list(_all_runs(data))
    assert len(runs) >= data["distinct_runs"]
    assert all(r["engine"] == "fmpy" and r["wall_time"] > 0.0 and r["error"] is None for r in runs)
    cross = data["cross_check"]
    assert cross["columns"] >= 10 and cross["max_abs_difference"] == 0.0  # Gauss-Seidel: bit-identical


@QUICK_REPORT
def test_the_boundary_layer_chatters_at_least_100_times_less_than_the_switching_law(ablation):
    bl, sw, none = ablation["imperfect_mode2"], ablation["imperfect_mode1"], ablation["imperfect_mode0"]
    assert sw["chattering_index"] >= 100.0 * bl["chattering_index"]
    assert bl["chattering_index"] <= 1.5 * none["chattering_index"]  # as smooth as no robust term
    assert bl["saturation_share"] == 0.0 and sw["saturation_share"] > 0.1


@QUICK_REPORT
def test_the_robust_term_cuts_the_rms_pitch_error_at_least_four_times(ablation):
    bl, none = ablation["imperfect_mode2"], ablation["imperfect_mode0"]
    assert none["rms_theta_error"] >= 4.0 * bl["rms_theta_error"]
    assert bl["rms_theta_error"] <= 0.002
    # exact compensation does not replace it: the same error without the robust term
    assert ablation["exact_mode0"]["rms_theta_error"] >= 4.0 * ablation["exact_mode2"]["rms_theta_error"]


@QUICK_REPORT
def test_parasitic_roll_and_yaw_stay_below_2_mrad(report, ablation):
    bl = ablation["imperfect_mode2"]
    assert bl["max_abs_phi"] < 0.002 and bl["max_abs_psi"] < 0.002
    assert report[2]["uncertainty"]["spread"]["max_parasitic"]["max"] < 0.002


@QUICK_REPORT
def test_the_epsilon_sweep_finds_where_the_1_ms_loop_starts_to_chatter(report, ablation):
    data = report[2]
    sweep = data["sweeps"]["epsilon"]["gauss-seidel"]
    ref = ablation["imperfect_mode0"]
    nominal = data["experiment"]["geometry"]["epsilon"]
    points = sorted((e["epsilon"], e["metrics"]) for e in sweep["runs"])

    def bad(m):
        chatters = m["chattering_index"] > 10.0 * ref["chattering_index"] or m["saturation_share"] > 0
        return m["diverged"] or chatters

    flags_ = [bad(m) for _, m in points]
    assert flags_[0] and not flags_[-1]
    limit = max(eps for (eps, _), b in zip(points, flags_) if b)
    assert all(b == (eps <= limit) for (eps, _), b in zip(points, flags_))  # chatters below, smooth above
    assert limit < nominal and not bad(dict(points)[nominal])
    assert sweep["broken_below"]["bad"] == limit and sweep["broken_below"]["monotone"]
    # and the limit sits where the sampled loop gain of docs/design.md puts it
    predicted = data["sweeps"]["epsilon"]["predicted_min_gs"]
    assert limit < predicted <= min(eps for eps, _ in points if eps > limit)


@QUICK_REPORT
def test_coarse_steps_break_both_laws_and_jacobi_breaks_the_layer_sooner(report):
    st = report[2]["sweeps"]["step"]

    def runs(alg, mode):
        return {e["step"]: e for e in st[f"{alg}/{mode}"]["runs"]}

    for alg in ("gauss-seidel", "jacobi"):
        assert runs(alg, 2)[0.001]["status"] == "ok"  # the seed's 1 ms holds under both
    gs, jac = st["gauss-seidel/2"]["chatters_from"], st["jacobi/2"]["chatters_from"]
    assert gs["bad"] is not None and jac["bad"] is not None and jac["bad"] < gs["bad"] <= 0.02
    assert runs("gauss-seidel", 2)[gs["bad"]]["flags"]["worse than u = 0"]
    switching = runs("gauss-seidel", 1)
    rms = {h: e["metrics"]["rms_theta_error"] for h, e in switching.items()}
    assert rms[0.02] > 10 * rms[0.0005]  # the switching law degrades as the step grows
    assert st["gauss-seidel/1"]["worse_than_u0_from"]["bad"] is not None


@QUICK_REPORT
def test_verdicts_are_the_ones_the_numbers_give(report):
    out, _, data = report
    claims = data["claims"]
    for cid in ("tracking", "parasitic", "chattering", "small_epsilon"):
        assert claims[cid]["verdict"] == "holds", claims[cid]
    assert claims["sampling"]["verdict"].startswith("holds")
    md = (out / "report.md").read_text()
    for claim in claims.values():
        assert f"| {claim['claim']} | **{claim['verdict']}** |" in md
    assert any("boundary-layer law breaks at a coarse step" in c for c in data["contradictions"])


@QUICK_REPORT
def test_report_tables_print_the_numbers_of_metrics_json(report):
    out, _, data = report
    md = (out / "report.md").read_text()
    for row_id, label, *_ in ABLATION:
        rec = data["ablation"][row_id]
        line = next(ln for ln in md.splitlines() if ln.startswith(f"| {label} |"))
        cells = [c.strip() for c in line.strip("|").split(" | ")]
        assert cells[1] == f"{1e3 * rec['metrics']['rms_theta_error']:.3g}"
        assert cells[-1] == f"{rec['wall_time']:.2f}"


@QUICK_REPORT
def test_headline_snippet_links_the_figure_and_holds_the_ablation_table(report):
    out, _, _ = report
    text = (out.parent / "headline.md").read_text()
    link = re.search(r"!\[[^\]]*\]\(([^)]+)\)", text).group(1)
    assert link.endswith("figures/ablation.png")
    assert (out.parent / link).resolve() == (out / "figures" / "ablation.png").resolve()  # beside the snippet
    assert "| row | RMS e_θ (mrad) |" in text and text.count("\n| ") >= len(ABLATION) + 1


def test_edge_and_status_helpers():
    assert edge([1, 2, 3, 4], [True, True, False, False], "low").to_json() == {
        "bad": 2, "good": 3, "monotone": True, "isolated": []}
    assert edge([1, 2, 3, 4], [False, True, False, True], "high").to_json() == {
        "bad": 4, "good": 3, "monotone": False, "isolated": [2]}
    assert edge([1, 2], [False, False], "high").bad is None
    ref = {"chattering_index": 20.0, "rms_theta_error": 0.009, "saturation_share": 0.0, "diverged": False}
    run = {**ref, "chattering_index": 201.0, "rms_theta_error": 0.001}
    assert status(flags(run, ref)) == "chatters" and status(flags(ref, ref)) == "off target"
    assert status(flags({**run, "chattering_index": 20.0}, ref)) == "ok"


def test_importing_the_report_module_stays_light():
    code = ("import sys, quadfmu.studies.report.command; "
            "print(sorted({'numpy', 'matplotlib', 'fmpy'} & set(sys.modules)))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"


def test_a_run_that_blows_up_is_recorded_as_diverged_with_its_error(built):
    from quadfmu.studies.report.runs import simulate, spec

    wild = spec("wild", "absurd gain at a coarse step", {"controller.rho": 1e4, "controller.Omega_max": 1e9},
                step=0.02)
    record = simulate(built.ssp, wild, keep=False)
    assert record.error is not None and "at t =" in record.error
    assert record.metrics["diverged"] and record.wall > 0.0
