"""The figures of runs that the README and docs/ quote (times, speeds, counts), from one source.

A figure in the text is written between markers, ``<!--fig NAME-->TEXT<!--/fig-->`` (GitHub
shows only ``93 s``). Its value comes from one recorded source, never typed by hand:

* ``report.*``: the committed report's ``docs/report/metrics.json``, written by
  ``quadfmu report --output-dir docs/report`` (its wall time, run count, date and machine);
* ``plan.*``: counted from the report's plan in the code (runs of the full and quick plans);
* every other name: ``docs/figures.json``, where the benchmark scripts record what they
  measured (each entry with its value, text, unit, date, machine and load, and the script).

``.venv/bin/python benchmarks/figures.py`` lists every marker whose text differs from its
source, by file and line; ``--write`` rewrites those texts from the sources. A benchmark that
records figures (:func:`record`) rewrites the texts itself. ``tests/system/test_docs_figures.py``
fails while a text is stale, naming the place, and when a marker names no figure.

To quote a new figure: have its benchmark call ``record({"NAME": (value, "text", "unit")})``,
then put ``<!--fig NAME--><!--/fig-->`` where the text quotes it and run ``--write``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import sys
from collections.abc import Callable, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "docs" / "figures.json"
METRICS = ROOT / "docs" / "report" / "metrics.json"
MARKER = re.compile(r"<!--fig ([\w.-]+)-->(.*?)<!--/fig-->")


def texts() -> list[Path]:
    """The files whose markers are checked: the README, CONTRIBUTING.md and docs/*.md."""
    return [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted((ROOT / "docs").glob("*.md"))]


def machine() -> dict[str, object]:
    """What the figures were measured on: host, CPU, cores and the load average then."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "load_average": round(os.getloadavg()[0], 2)}


def _report_metrics() -> dict:
    return json.loads(METRICS.read_text())


def _plan_runs(quick: bool) -> str:
    sys.path.insert(0, str(ROOT))
    from quadfmu.studies.report.flight import flight_specs
    from quadfmu.studies.report.plan import all_specs, make_plan
    from quadfmu.studies.report.runs import Runner

    plan = make_plan(quick)
    return str(len(Runner.groups(all_specs(plan) + flight_specs(quick))))


DERIVED: dict[str, Callable[[], str]] = {
    "report.runs": lambda: str(_report_metrics()["distinct_runs"]),
    "report.wall": lambda: f"{_report_metrics()['wall_time']:.0f} s",
    "plan.full_runs": lambda: _plan_runs(False),
    "plan.quick_runs": lambda: _plan_runs(True),
}
"""Figures computed from the committed report and the code, by name."""


def recorded() -> dict[str, dict]:
    """docs/figures.json: name -> {value, text, unit, date, machine, script}."""
    return json.loads(FIGURES.read_text())["figures"] if FIGURES.is_file() else {}


def value(name: str, table: Mapping[str, dict] | None = None) -> str:
    """The text of figure ``name`` from its source; KeyError if there is none."""
    if name in DERIVED:
        return DERIVED[name]()
    table = recorded() if table is None else table
    return table[name]["text"]


def stale(paths: list[Path] | None = None) -> list[tuple[Path, int, str, str, str | None]]:
    """(file, line, name, text, source's text or None) of every marker that differs."""
    table = recorded()
    out = []
    for path in paths or texts():
        for n, line in enumerate(path.read_text().splitlines(), start=1):
            for m in MARKER.finditer(line):
                try:
                    want = value(m.group(1), table)
                except KeyError:
                    want = None
                if want != m.group(2):
                    out.append((path, n, m.group(1), m.group(2), want))
    return out


def write(paths: list[Path] | None = None) -> list[Path]:
    """Rewrite every marker's text from its source; returns the files changed. A marker that
    names no figure is left as it is (``stale`` reports it)."""
    table = recorded()
    changed = []

    def fill(m: re.Match) -> str:
        try:
            return f"<!--fig {m.group(1)}-->{value(m.group(1), table)}<!--/fig-->"
        except KeyError:
            return m.group(0)

    for path in paths or texts():
        text = path.read_text()
        new = MARKER.sub(fill, text)
        if new != text:
            path.write_text(new)
            changed.append(path)
    return changed


def record(figures: Mapping[str, tuple[float, str, str]], script: str, write_texts: bool = True) -> None:
    """Record measured figures in docs/figures.json, ``{name: (value, text, unit)}``, with the
    date, the machine and ``script``; then rewrite the texts that quote them."""
    data = json.loads(FIGURES.read_text()) if FIGURES.is_file() else {"figures": {}}
    when = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    where = machine()
    for name, (val, text, unit) in figures.items():
        data["figures"][name] = {"value": val, "text": text, "unit": unit, "date": when, "machine": where,
                                 "script": script}
    data["figures"] = dict(sorted(data["figures"].items()))
    FIGURES.write_text(json.dumps(data, indent=1, ensure_ascii=False) + "\n")
    if write_texts:
        for path in write():
            print(f"updated the figures quoted in {path.relative_to(ROOT)}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="rewrite the stale texts from their sources")
    args = parser.parse_args(argv)
    if args.write:
        for path in write():
            print(f"updated {path.relative_to(ROOT)}")
    problems = stale()
    for path, n, name, text, want in problems:
        print(f"{path.relative_to(ROOT)}:{n}: figure {name} reads {text!r}, "
              + (f"its source says {want!r}" if want is not None else "but no source has that figure"))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
