"""The report files (``report.md``, ``report.json``, an overlay PNG per failing case) and
the terminal summary."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from quadfmu.fmi.shared.contract import off_text
from quadfmu.studies.outdir import OutputDir
from quadfmu.studies.validate.model import (
    DIAGNOSIS_BUDGET,
    NOT_RUN,
    SIGNALS,
    CaseReport,
    SignalCheck,
    ValidationReport,
)
from quadfmu.studies.validate.plan import cases


def output_dir_of(out: str | Path, force: bool = False) -> OutputDir:
    """The folder the report goes to, owned by this tool file by file (:mod:`quadfmu.studies.outdir`)."""
    return OutputDir(out, "validate", force=force, writes=("report.md", "report.json"))


def write_report(report: ValidationReport, plots: Mapping[str, Mapping[str, Any]], out: Path,
                 force: bool = False) -> Path:
    """``report.md``, ``report.json`` and a PNG per failing case into ``out``, a folder this
    tool owns file by file (:mod:`quadfmu.studies.outdir`)."""
    outdir = output_dir_of(out, force)
    with outdir.staging() as stage:
        for case in report.cases:
            if case.name in plots:
                case.plot = _plot_case(case, plots[case.name], stage / f"{case.name}.png").name
        (stage / "report.json").write_text(json.dumps(report.as_dict(), indent=2) + "\n")
        (stage / "report.md").write_text(_markdown(report))
        outdir.commit(stage)
    return out / "report.md"


def _cell(s: SignalCheck) -> str:
    mark = "pass" if s.passed else ("**FAIL**" if s.band_outliers else "**FAIL** (in band)")
    return f"{s.max_error:.1e} {mark}"


KIND_LABEL = {"required": "required (its own built-in values are compared with ours)",
              "effect": "optional effects (left out of the plant)", "mode": "mode",
              "initial": "initial conditions", "solver": "our solver's (no bearing on it)",
              "unknown": "not in the contract"}


def _context_lines(report: ValidationReport) -> list[str]:
    """The settings, what the plant lacks and --align, said once."""
    lines = []
    for kind, names in report.missing_by_kind().items():
        lines.append(f"parameters it lacks, {KIND_LABEL.get(kind, kind)}: {', '.join(names)}")
    if report.aligned:
        offs = ", ".join(f"{k} = {off_text(v)}" for k, v in report.aligned.items())
        lines.append(f"--align: on our plant {offs} (effects the plant lacks, switched off)")
    for side in ("plant", "reference"):
        if report.settings.get(side):
            values = ", ".join(f"{k} = {v}" for k, v in report.settings[side].items())
            lines.append(f"--param {side}: {values}")
    if report.undeclared_units:
        lines.append(f"warning: no declared unit, not checked: {', '.join(report.undeclared_units)}")
    return lines


def _not_run_groups(report: ValidationReport) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for c in report.cases:
        if c.status == NOT_RUN:
            out.setdefault(c.message, []).append(c.name)
    return out


def _markdown(report: ValidationReport) -> str:
    tol = report.tolerance
    lines = [f"# Plant validation: {Path(report.candidate).name}", "",
             f"* candidate: `{report.candidate}`", f"* reference: `{report.reference}`",
             f"* tolerance: |y - y_ref| <= {tol.atol:g} + {tol.rtol:g} max|y_ref|, and inside the "
             f"cross-check band (dx = {tol.band_dx} samples of 1000, dy = {tol.band_dy:g} of the range)",
             f"* result: **{report.verdict}**", ""]
    if report.mismatches:
        lines += ["## Contract mismatches", ""] + [f"* {m}" for m in report.mismatches] + [""]
        return "\n".join(lines)
    lines += [f"* {line}" for line in _context_lines(report)] + [""]
    lines += ["## Max error per case and signal", "",
              "| case | status | " + " | ".join(SIGNALS) + " |",
              "|---|---|" + "---|" * len(SIGNALS)]
    for c in report.cases:
        by_name = {s.signal: s for s in c.signals}
        cells = [_cell(by_name[n]) if n in by_name else "" for n in SIGNALS]
        lines.append(f"| {c.name} | {c.status} | " + " | ".join(cells) + " |")
    lines += ["", "## Cases", ""]
    for c in report.cases:
        text = f"* **{c.name}** ({c.status}): {c.description}"
        if c.message:
            text += f". {'Not run: ' if c.status == NOT_RUN else ''}{c.message}"
        for note in c.notes:
            text += f". Adapted: {note}"
        if c.diagnosis:
            text += f". Diagnosis: {c.diagnosis['text']}"
        if c.plot:
            text += f" ![{c.name}]({c.plot})"
        lines.append(text)
    if report.timing:
        lines += ["", _timing_line(report)]
    return "\n".join(lines) + "\n"


def _timing_line(report: ValidationReport) -> str:
    suite, diag = report.timing.get("suite_s", 0.0), report.timing.get("diagnosis_s", 0.0)
    ratio = (suite + diag) / suite if suite > 0 else 1.0
    return (f"time: suite {suite:.1f} s, diagnosis {diag:.1f} s ({ratio:.2f}x the suite alone; "
            f"budget {1 + report.timing.get('budget', DIAGNOSIS_BUDGET):g}x)")


def _plot_case(case: CaseReport, data: Mapping[str, Any], path: Path, most: int = 6) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    worst = sorted(data, key=lambda n: -(data[n][4].max_error / max(data[n][4].allowed, 1e-300)))[:most]
    fig, axes = plt.subplots(len(worst), 1, figsize=(8, 2.2 * len(worst)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], worst):
        t, y, y_ref, (t_band, y_min, y_max), check = data[name]
        ax.fill_between(t_band, y_min, y_max, color="0.85", label="cross-check band")
        ax.plot(t, y_ref, "k-", lw=1.2, label="reference")
        ax.plot(t, y, "r--", lw=1.2, label="candidate")
        ax.set_ylabel(name)
        ax.set_title(f"{name}: max error {check.max_error:.2e} (allowed {check.allowed:.1e})", fontsize=9)
    axes[0, 0].legend(fontsize=8, loc="best")
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(f"{case.name}: {case.description}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def summary(report: ValidationReport) -> str:
    """A few lines for the terminal; each reason and setting said once."""
    tol = report.tolerance
    lines = [f"quadfmu validate: {Path(report.candidate).name} against {Path(report.reference).name} "
             f"(rtol {tol.rtol:g}, atol {tol.atol:g}, band dy {tol.band_dy:g})"]
    if report.refused:
        lines.append("  REFUSED, nothing was run (the plant contract is in docs/interface.md):")
        lines += [f"    - {m}" for m in report.mismatches]
        return "\n".join(lines)
    lines += [f"  {line}" for line in _context_lines(report)]
    width = max(len(c.name) for c in cases())  # one column for every subset of the suite
    for c in report.cases:
        if c.status == NOT_RUN:
            continue
        if c.status == "error":
            detail = c.message.splitlines()[0] if c.message else ""
        else:
            s = max(c.signals, key=lambda s: s.max_error / max(s.allowed, 1e-300))
            fails = [x.signal for x in c.signals if not x.passed]
            detail = (f"failing: {', '.join(fails)}; " if fails else "") + \
                f"worst {s.signal} {s.max_error:.1e} (allowed {s.allowed:.1e})"
        lines.append(f"  {c.name:<{width}} {c.status.upper():<8} {detail}")
        if c.diagnosis:
            lines.append(f"  {'':<{width}} {'':<8} {c.diagnosis['text']}")
    for reason, names in _not_run_groups(report).items():
        lines.append(f"  NOT RUN  {', '.join(names)}: {reason}")
    adapted: dict[str, list[str]] = {}
    for c in report.cases:
        for note in c.notes:
            adapted.setdefault(note, []).append(c.name)
    for note, names in adapted.items():
        lines.append(f"  ADAPTED  {', '.join(names)}: {note}")
    if report.timing:
        lines.append(f"  {_timing_line(report)}")
    n_fail = sum(c.status in ("fail", "error") for c in report.cases)
    n_not = sum(c.status == NOT_RUN for c in report.cases)
    n = len(report.cases)
    if report.verdict == "FAILED":
        lines.append(f"FAILED: {n_fail} of {n} cases" + (f" ({n_not} not run)" if n_not else ""))
    elif report.verdict == "INCOMPLETE":
        lines.append(f"INCOMPLETE: {n - n_not} of {n} cases compared and passed, {n_not} not run "
                     "(the plant cannot take what they need)")
    else:
        lines.append("PASSED")
    return "\n".join(lines)
