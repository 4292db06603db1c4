"""Running the cases on one plant through the FMPy master: :func:`run_case`, the suite as
planned (:func:`run_planned`), and :class:`Runner`, which caches the runs of either plant for
the diagnosis; :func:`our_plant` builds the reference and the system when not given."""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from quadfmu.fmi.shared.contract import off_text
from quadfmu.interrupt import check
from quadfmu.studies.validate.model import SIGNALS, STEP, Case, Limits, Run
from quadfmu.studies.validate.plan import Plan


def run_case(case: Case, fmu: str | Path, ssp: str | Path | None,
             base_parameters: Mapping[str, Any], lacks: frozenset[str] = frozenset(),
             extra: Mapping[str, Any] | None = None, step: float = STEP,
             limits: Limits | None = None, stop_at: float | None = None) -> Run:
    """Run one case on one plant FMU: our parameters ``base_parameters``, the case's settings
    and ``extra`` (plant parameters), each left out where the FMU ``lacks`` it. A run past
    its time ``limits`` ends the validation (:class:`~quadfmu.fmi.running.master.RunTimeoutError`),
    and so does an interrupt: neither is a verdict on the plant. ``stop_at`` (a
    ``time.monotonic()``): the run stops there with a ``RunTimeoutError`` of limit ``stop_at``
    (the diagnosis's budget), which never ends the process."""
    from quadfmu.fmi.running.instance import MessageLog
    from quadfmu.fmi.running.master import RunTimeoutError, simulate_open_loop, simulate_system
    from quadfmu.models.errors import QuadFmuError

    limits = limits or Limits()
    extra = {k: v for k, v in (extra or {}).items() if k not in lacks}
    messages = MessageLog()  # collected (bounded), not printed: a SimulationError quotes the FMU's own
    started = time.perf_counter()
    try:
        if case.inputs is None:
            if ssp is None:
                return Run(error="no system description (--ssp) for the closed loop")
            from quadfmu.studies.report.runs import ssp_for

            overrides = {**case.overrides, **{f"plant.{k}": v for k, v in extra.items()}}
            result = simulate_system(ssp_for(Path(ssp), case.system), stop_time=case.stop_time,
                                     step=step, plant_fmu=fmu, parameters=overrides,
                                     record=[f"plant.{s}" for s in SIGNALS],
                                     logger=messages.append, quiet_skips=True,
                                     step_timeout=limits.step_timeout, run_timeout=limits.run_timeout,
                                     stop_at=stop_at)
        else:
            params = {k: v for k, v in {**base_parameters, **case.parameters, **extra}.items()
                      if k not in lacks}
            result = simulate_open_loop(fmu, case.inputs, case.stop_time, step, parameters=params,
                                        record=list(SIGNALS), skip_missing_parameters=True,
                                        logger=messages.append, step_timeout=limits.step_timeout,
                                        run_timeout=limits.run_timeout, stop_at=stop_at)
    except RunTimeoutError:
        raise
    except QuadFmuError as err:
        return Run(result=getattr(err, "result", None), error=str(err),
                   seconds=time.perf_counter() - started)
    return Run(result=result, seconds=time.perf_counter() - started)


def _key(case: Case, extra: Mapping[str, Any], step: float = STEP) -> str:
    """The reference runs' cache key: the case's name, and what differs from its plain run."""
    parts = [f"{k}={off_text(v) if isinstance(v, (bool, float, int)) else v}"
             for k, v in sorted(extra.items())]
    if step != STEP:
        parts.append(f"step={step:g}")
    return case.name if not parts else f"{case.name}|{','.join(parts)}"


def run_suite(fmu: str | Path, ssp: str | Path | None, suite: list[Case],
              base_parameters: Mapping[str, Any],
              lacks: frozenset[str] = frozenset()) -> dict[str, Run]:
    """Run every case of ``suite`` on one FMU, as it is (no plan): ``{case name: Run}``."""
    return {c.name: run_case(c, fmu, ssp, base_parameters, lacks) for c in suite}


class OutOfTimeError(Exception):
    """A run of the :class:`Runner` would end, or was stopped, past its :attr:`Runner.deadline`."""


class Runner:
    """Runs of one case on either plant, cached: the reference's in ``reference_runs``.

    With a :attr:`deadline` (the diagnosis's budget), no run starts after it and none goes on
    past it: a run still going then is stopped at its next communication point and raises
    :class:`OutOfTimeError`, nothing cached (it never ends the process, as the validation's
    own limits do in the command: a slow plant is not a hung one); the validation's
    ``limits`` still hold, and end it as any other run's."""

    def __init__(self, reference: Path | str, candidate: Path | str, ssp: Any, base: Mapping[str, Any],
                 lacks: frozenset[str], reference_runs: dict[str, Run], limits: Limits | None = None) -> None:
        self.reference, self.candidate, self.ssp, self.base = reference, candidate, ssp, base
        self.limits = limits or Limits()
        self.lacks = lacks
        self.reference_runs = reference_runs
        self.candidate_runs: dict[str, Run] = {}
        self.seconds = 0.0
        self.runs = 0
        self.slowdown = 1.0
        """How much longer a rerun took than the suite's run of its case (a busier machine):
        the budget scales its predictions by the largest seen."""
        self.compare_s = 0.0
        """What one comparison of a case takes (the suite's mean), added to each prediction."""
        self.deadline: float | None = None
        """``time.perf_counter()`` past which no run goes on (None: only the ``limits``)."""

    def estimate(self, predicted: float) -> float:
        return predicted * self.slowdown + self.compare_s

    def observe(self, took: float, predicted: float) -> None:
        if predicted > 0:
            self.slowdown = max(self.slowdown, (took - self.compare_s) / predicted)

    def ref(self, case: Case, extra: Mapping[str, Any], step: float = STEP) -> Run:
        """The reference's run of ``case`` with ``extra`` settings (cached)."""
        return self._cached(self.reference_runs, case, self.reference, frozenset(), extra, step)

    def cand(self, case: Case, extra: Mapping[str, Any], step: float = STEP) -> Run:
        """The candidate's run of ``case`` with ``extra`` settings, those it lacks left out (cached)."""
        return self._cached(self.candidate_runs, case, self.candidate, self.lacks, extra, step)

    def _cached(self, runs: dict[str, Run], case: Case, fmu: Path | str, lacks: frozenset[str],
                extra: Mapping[str, Any], step: float) -> Run:
        key = _key(case, {k: v for k, v in extra.items() if k not in lacks}, step)
        if key not in runs:
            run = self._run(case, fmu, lacks, extra, step)
            runs[key] = run
            self.seconds += run.seconds
            self.runs += 1
        return runs[key]

    def _run(self, case: Case, fmu: Path | str, lacks: frozenset[str], extra: Mapping[str, Any],
             step: float) -> Run:
        if self.deadline is None:
            return run_case(case, fmu, self.ssp, self.base, lacks, extra, step, self.limits)
        from quadfmu.fmi.running.master import RunTimeoutError

        left = self.deadline - time.perf_counter()
        if left <= 0:
            raise OutOfTimeError(case.name)
        try:
            return run_case(case, fmu, self.ssp, self.base, lacks, extra, step, self.limits,
                            stop_at=time.monotonic() + left)
        except RunTimeoutError as err:
            if err.limit == "stop_at":
                raise OutOfTimeError(case.name) from err
            raise


def run_planned(suite: list[Case], plans: Mapping[str, Plan], runner: Runner) -> dict[str, tuple[Run, Run]]:
    """Every case of ``suite`` on both plants as ``plans`` say: ``{case name: (candidate's run,
    reference's run)}``; a case its plan does not run gets a skipped run with the reason."""
    runs = {}
    for case in suite:
        check(f"before case {case.name}")
        plan = plans[case.name]
        if plan.not_run:
            runs[case.name] = (Run(skipped=[plan.not_run]), Run())
        else:
            runs[case.name] = (runner.cand(case, plan.candidate), runner.ref(case, plan.reference))
    return runs


def our_plant(reference: str | Path | None, ssp: str | Path | None, suite: list[Case],
              tmp: Path) -> tuple[str | Path, str | Path | None, str]:
    """The reference FMU, the system and the reference's label: ours built from the sources
    into ``tmp`` where not given (the system only when a case of ``suite`` is closed-loop)."""
    label = str(reference)
    if reference is None or (ssp is None and any(c.closed_loop for c in suite)):
        from quadfmu.fmi.making.build import build_all

        built = build_all(tmp / "fmus", tmp / "ssp", container=False,
                          log=lambda *_: check("while building our plant"))
        if reference is None:
            reference, label = built.fmus["plant"], "QuadrotorPlant.fmu (ours, built from the sources)"
        ssp = ssp if ssp is not None else built.ssp
    return reference, ssp, label
