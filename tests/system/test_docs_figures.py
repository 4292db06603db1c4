"""The figures of runs that README.md and docs/*.md quote come from one source
(benchmarks/figures.py: docs/report/metrics.json, the report's plan, docs/figures.json), and no
--help text quotes a run's time."""

from __future__ import annotations

import importlib.util
import json
import re
import sys
from pathlib import Path

import pytest

from quadfmu.cli import main

ROOT = Path(__file__).resolve().parents[2]


def _figures():
    spec = importlib.util.spec_from_file_location("quadfmu_bench_figures", ROOT / "benchmarks" / "figures.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


figures = _figures()


def test_every_quoted_figure_is_its_source_s():
    problems = [f"{path.relative_to(ROOT)}:{n}: figure {name} reads {text!r}, "
                + (f"its source says {want!r}" if want is not None else "and no source has it")
                for path, n, name, text, want in figures.stale()]
    assert not problems, ("\n".join(problems)
                          + "\nrun .venv/bin/python benchmarks/figures.py --write (after regenerating "
                            "the source)")


def test_the_results_doc_quotes_the_report_s_time_and_counts_from_their_sources():
    results = (ROOT / "docs" / "results.md").read_text()
    quoted = set(figures.MARKER.findall(results))
    names = {name for name, _ in quoted}
    assert {"report.wall", "report.runs", "plan.quick_runs", "plan.full_runs"} <= names
    # one figure, one text, wherever it is quoted
    texts = {}
    for name, text in quoted:
        texts.setdefault(name, set()).add(text)
    assert all(len(t) == 1 for t in texts.values()), texts


def test_the_committed_report_quotes_the_time_and_runs_of_its_metrics():
    metrics = json.loads((ROOT / "docs" / "report" / "metrics.json").read_text())
    report = (ROOT / "docs" / "report" / "report.md").read_text()
    assert f"took {metrics['wall_time']:.0f} s of wall time for {metrics['distinct_runs']} runs" in report, \
        "docs/report/report.md and metrics.json are of different runs: regenerate docs/report"


def test_recorded_figures_say_when_where_and_by_what():
    for name, entry in figures.recorded().items():
        assert {"value", "text", "unit", "date", "machine", "script"} <= set(entry), name
        assert (ROOT / entry["script"]).is_file(), name


def test_a_stale_or_unknown_figure_is_named_and_write_mends_it(tmp_path, monkeypatch):
    doc = tmp_path / "x.md"
    doc.write_text("full plan: <!--fig plan.full_runs-->1<!--/fig--> runs; <!--fig nope-->3 s<!--/fig-->\n")
    found = figures.stale([doc])
    assert [(n, name, text) for _, n, name, text, _ in found] == [(1, "plan.full_runs", "1"),
                                                                   (1, "nope", "3 s")]
    assert found[1][4] is None
    assert figures.write([doc]) == [doc]
    assert f"<!--fig plan.full_runs-->{figures.value('plan.full_runs')}<!--/fig-->" in doc.read_text()
    assert [name for _, _, name, _, _ in figures.stale([doc])] == ["nope"]


def test_record_keeps_the_date_machine_and_script(tmp_path, monkeypatch):
    monkeypatch.setattr(figures, "FIGURES", tmp_path / "figures.json")
    figures.record({"x.speed": (19.51, "19.5x", "x")}, script="benchmarks/figures.py", write_texts=False)
    entry = figures.recorded()["x.speed"]
    assert entry["text"] == "19.5x" and entry["value"] == 19.51 and entry["machine"]["cores"]
    assert re.match(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC", entry["date"])


TIMES = re.compile(r"about (a|an|\d)|\d+(\.\d+)? ?(min|minutes?|seconds?)\b|x real time|runs/min|took")


@pytest.mark.parametrize("command", ["simulate", "report", "validate", "campaign"])
def test_no_help_text_quotes_a_run_s_time(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    found = TIMES.search(text)
    assert not found, f"quadfmu {command} --help quotes a time of a run: {found and found[0]!r}"
