""":func:`validate`: the stages one after another (contract, plan, run, compare, diagnose,
report), under the interrupt handling that makes a SIGINT or SIGTERM end it with no verdict."""

from __future__ import annotations

import contextlib
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from quadfmu.interrupt import check, on_hard_stop, removing, stop_on_signals
from quadfmu.studies.validate.compare import compare_suite, failed
from quadfmu.studies.validate.contract import check_contract, check_inputs, check_settings, plant_parameters
from quadfmu.studies.validate.diagnose import diagnose_all
from quadfmu.studies.validate.model import (
    DIAGNOSIS_BUDGET,
    NOT_RUN,
    Case,
    Limits,
    Run,
    Tolerance,
    ValidationReport,
)
from quadfmu.studies.validate.plan import aligned, cases, plan_suite
from quadfmu.studies.validate.report import write_report
from quadfmu.studies.validate.runs import Runner, our_plant, run_planned


def validate(candidate: str | Path, reference: str | Path | None = None,
             ssp: str | Path | None = None, output_dir: str | Path | None = None,
             tolerance: Tolerance | None = None, suite: list[Case] | None = None,
             reference_runs: dict[str, Run] | None = None,
             force: bool = False, align: bool = False,
             parameters: Mapping[str, Mapping[str, Any]] | None = None,
             diagnosis: bool = True, limits: Limits | None = None,
             diagnosis_budget: float = DIAGNOSIS_BUDGET) -> tuple[ValidationReport, dict[str, Run]]:
    """Validate ``candidate`` against ``reference`` (default: our plant, built from the sources,
    and the SSP built with it). Returns the report and the reference's runs: pass them back
    as ``reference_runs`` to validate another plant without running the reference again.

    ``parameters`` is ``{"plant": {name: value}, "reference": {name: value}}`` (``--param``);
    ``align`` as ``--align``; ``diagnosis=False`` skips the diagnosis of failed cases, and
    ``diagnosis_budget`` is the multiple of the suite's own wall time it may spend (no rerun
    goes on past it; :data:`DIAGNOSIS_BUDGET` by default).
    Writes ``report.md``, ``report.json`` and plots to ``output_dir`` when given (a folder
    owned file by file: :mod:`quadfmu.studies.outdir`; ``force`` as ``--force``). ``limits``
    bound each run's wall time (:class:`Limits`). A SIGINT or SIGTERM, wherever it lands (in
    the plant's own code too), ends it with :class:`~quadfmu.interrupt.Interrupted`: no
    verdict, nothing written."""
    if not (diagnosis_budget >= 0 and diagnosis_budget != float("inf")):
        raise ValueError(f"diagnosis_budget must be a finite number >= 0, got {diagnosis_budget!r}")
    made = output_dir is not None and not Path(output_dir).exists()

    def unmake(err: BaseException) -> None:
        if made:  # the folder this call made for a report it never wrote
            with contextlib.suppress(OSError):
                Path(output_dir).rmdir()  # type: ignore[arg-type]

    with stop_on_signals(), on_hard_stop(unmake):
        try:
            return _validate(candidate, reference, ssp, output_dir, tolerance, suite, reference_runs, force,
                             align, parameters, diagnosis, limits, diagnosis_budget)
        except BaseException as err:
            unmake(err)
            raise


def _validate(candidate: str | Path, reference: str | Path | None, ssp: str | Path | None,
              output_dir: str | Path | None, tolerance: Tolerance | None, suite: list[Case] | None,
              reference_runs: dict[str, Run] | None, force: bool, align: bool,
              parameters: Mapping[str, Mapping[str, Any]] | None, diagnosis: bool,
              limits: Limits | None, budget: float) -> tuple[ValidationReport, dict[str, Run]]:
    called = time.perf_counter()
    given = check_inputs(reference, ssp, output_dir, force, parameters)
    tol = tolerance or Tolerance()
    suite = suite if suite is not None else cases()
    with tempfile.TemporaryDirectory(prefix="quadfmu_validate_") as tmp, removing(tmp):
        reference, ssp, label = our_plant(reference, ssp, suite, Path(tmp))
        report = ValidationReport(str(candidate), label, tol, settings=given)
        base = plant_parameters(reference)
        lacks = check_contract(candidate, base, report)
        if report.refused:
            if output_dir is not None:
                write_report(report, {}, Path(output_dir), force)
            return report, reference_runs or {}
        check_settings(given, candidate, reference)
        report.aligned = aligned(lacks, base, given["reference"]) if align else {}
        runner = Runner(reference, candidate, ssp, base, lacks, dict(reference_runs or {}), limits)
        started = time.perf_counter()
        plans = plan_suite(suite, lacks, align, given)
        runs = run_planned(suite, plans, runner)
        ran = time.perf_counter()
        run_seconds = ran - started
        report.cases, plots = compare_suite(suite, runs, plans, tol)
        diag_started = time.perf_counter()
        runner.compare_s = (diag_started - ran) / max(1, sum(r.status != NOT_RUN for r in report.cases))
        suite_seconds = _suite_seconds(diag_started - called, runs, run_seconds)
        if diagnosis:
            diagnose_all(failed(suite, report.cases, plans), runner, tol,
                         diag_started + budget * suite_seconds, budget)
        report.timing = {"suite_s": round(suite_seconds, 3),
                         "diagnosis_s": round(time.perf_counter() - diag_started, 3),
                         "budget": budget}
    check("before the report was written")
    if output_dir is not None:
        write_report(report, plots, Path(output_dir), force)
    return report, runner.reference_runs


def _suite_seconds(elapsed: float, runs: Mapping[str, tuple[Run, Run]], run_seconds: float) -> float:
    """The suite's time without the diagnosis: this call so far (``elapsed``), with the runs of
    the reference that an earlier call made (``runs`` took more than the ``run_seconds`` spent
    on them here) counted as if made here."""
    return elapsed + max(0.0, sum(cand.seconds + ref.seconds for cand, ref in runs.values()) - run_seconds)
