"""The diagnosis of a failed case: which optional effect, switched off, makes it agree (a
model difference); when none does, whether the difference grows with the step (numerical) or
not; all within :data:`~quadfmu.studies.validate.model.DIAGNOSIS_BUDGET`."""

from __future__ import annotations

import time
from typing import Any

from quadfmu.fmi.shared.contract import effects, off_text
from quadfmu.studies.validate.compare import compare_case
from quadfmu.studies.validate.model import (
    DIAGNOSIS_BUDGET,
    NUMERICAL_RATIO,
    STEP,
    Case,
    CaseReport,
    Tolerance,
)
from quadfmu.studies.validate.plan import Plan, same
from quadfmu.studies.validate.runs import OutOfTimeError, Runner


def _effect_text(name: str, rows: tuple[Any, ...]) -> str:
    return " = ".join(r.name for r in rows) + f" = {off_text(rows[0].off)}"


class Diagnosis:
    """Which optional effect explains the failure of one case (docs/design.md, "Validating a
    third-party plant", 5).

    :meth:`search` finds a set of effects that, switched off, makes the case agree (the
    effects the plant lacks first, then each other one); :meth:`narrow` drops from it every
    effect not needed; :meth:`result` says what was found. Each rerun is skipped when its
    expected time (the case's own runs) would go past ``deadline``, and stopped when it goes
    past it all the same (the runner's :attr:`~Runner.deadline`). ``budget`` is the multiple
    of the suite's time the deadline gives, for the texts."""

    def __init__(self, case: Case, failed: CaseReport, plan: Plan, runner: Runner, tol: Tolerance,
                 budget: float = DIAGNOSIS_BUDGET) -> None:
        self.case, self.failed, self.plan, self.runner, self.tol = case, failed, plan, runner, tol
        self.budget = budget
        self.groups = effects()
        ref_now = {**runner.base, **case.parameters, **plan.reference}
        cand_now = {**runner.base, **case.parameters, **plan.candidate}

        def active(effect: str) -> bool:  # switching it off changes something
            return any(not same(ref_now.get(r.name, r.off), r.off)
                       or (r.name not in runner.lacks and not same(cand_now.get(r.name, r.off), r.off))
                       for r in self.groups[effect])

        self.lacking = [e for e, rows in self.groups.items()
                        if any(r.name in runner.lacks for r in rows) and active(e)]
        self.others = [e for e in self.groups if e not in self.lacking and active(e)]
        self.tried: list[tuple[tuple[str, ...], CaseReport]] = []
        self.found: tuple[str, ...] | None = None
        self.final: CaseReport | None = None
        self.out_of_time = False
        self.narrowed = False

    def _cost(self, effect_set: tuple[str, ...]) -> float:
        cost = self.runner.ref(self.case, self.plan.reference).seconds
        if any(r.name not in self.runner.lacks for e in effect_set for r in self.groups[e]):
            cost += self.runner.cand(self.case, self.plan.candidate).seconds
        return cost

    def _attempt(self, effect_set: tuple[str, ...], deadline: float) -> CaseReport | None:
        started, predicted = time.perf_counter(), self._cost(effect_set)
        if started + self.runner.estimate(predicted) > deadline:
            self.out_of_time = True
            return None
        off = {r.name: r.off for e in effect_set for r in self.groups[e]}
        cand_off = {k: v for k, v in off.items() if k not in self.runner.lacks}
        try:
            ref = self.runner.ref(self.case, {**self.plan.reference, **off})
            cand = self.runner.cand(self.case, {**self.plan.candidate, **cand_off})
        except OutOfTimeError:
            self.out_of_time = True
            return None
        report, _ = compare_case(self.case, cand, ref, self.tol)
        self.tried.append((effect_set, report))
        self.runner.observe(time.perf_counter() - started, predicted)
        return report

    def search(self, deadline: float) -> None:
        """Every active effect off: if the case does not agree then, no effect explains it;
        if it does, the effects the plant lacks alone may already."""
        everything = tuple(self.lacking) + tuple(self.others)
        if not everything:
            return
        r = self._attempt(everything, deadline)
        if r is None or r.status != "pass":
            return
        self.found, self.final = everything, r
        if self.lacking and self.others:
            r = self._attempt(tuple(self.lacking), deadline)
            if r is not None and r.status == "pass":
                self.found, self.final = tuple(self.lacking), r

    def narrow(self, deadline: float) -> None:
        """The smallest set that still explains it: each effect alone first (one effect is the
        usual answer), then, for three or more, dropping one at a time."""
        if self.found is None or len(self.found) == 1:
            self.narrowed = True
            return
        for e in self.found:
            r = self._attempt((e,), deadline)
            if r is None:
                return
            if r.status == "pass":
                self.found, self.final, self.narrowed = (e,), r, True
                return
        for e in list(self.found) if len(self.found) > 2 else []:
            smaller = tuple(x for x in self.found if x != e)
            r = self._attempt(smaller, deadline)
            if r is None:
                return
            if r.status == "pass":
                self.found, self.final = smaller, r
        self.narrowed = True

    def result(self) -> dict[str, Any]:
        groups, runner, plan = self.groups, self.runner, self.plan
        if self.found is not None and self.final is not None:
            found = self.found
            both = [e for e in found if not any(r.name in runner.lacks for r in groups[e])]
            where = "on both plants" if both else "on our plant"
            worst = max((s.max_error for s in self.final.signals), default=0.0)
            settings = "; ".join(_effect_text(e, groups[e]) for e in found)
            text = (f"explained by {' and '.join(found)}: with {settings} {where} the case agrees to "
                    f"{worst:.1e}")
            if len(found) > 1 and not self.narrowed:
                text += " (not narrowed down further: the diagnosis's time budget was spent)"
            if both:
                text += (f" ({', '.join(both)}: the plant has the parameter{'s' if len(both) > 1 else ''} "
                         "but models the effect otherwise than ours)")
            elif not plan.reference.keys() & {r.name for e in found for r in groups[e]}:
                text += "; the plant lacks it: --align compares like with like"
            return {"verdict": "explained", "effects": list(found), "agrees_to": worst,
                    "lacking": [e for e in found if e not in both],
                    "tried": [list(s) for s, _ in self.tried], "text": text}
        if self.out_of_time:
            return {"verdict": "not diagnosed", "tried": [list(s) for s, _ in self.tried],
                    "text": f"not diagnosed: the diagnosis's time budget ({self.budget:g}x the "
                            "suite's own time) was spent"}
        last = self.tried[-1][1] if self.tried else self.failed
        first = last.first_difference() or self.failed.first_difference()
        t_first, signal = first if first else (0.0, "")
        off = sorted({e for s, _ in self.tried for e in s})
        text = ("unexplained: no optional effect switched off makes it agree; the difference first "
                f"appears at t = {t_first:.3f} s in {signal}")
        if off:
            text += f" (with {', '.join(off)} off too)"
        return {"verdict": "unexplained", "first_time": t_first, "first_signal": signal,
                "tried": [list(s) for s, _ in self.tried], "text": text}

    def step_check(self, result: dict[str, Any], deadline: float) -> dict[str, Any]:
        """An unexplained difference inside the band everywhere: does it grow with the step?
        Both plants run again at twice the step (half the cost of the case): a solver's error
        of order p grows 2**p times, a model difference stays about the same."""
        failing = [s for s in self.failed.signals if not s.passed]
        if result["verdict"] != "unexplained" or not failing or any(s.band_outliers for s in failing):
            return result
        cost = 0.5 * (self.runner.ref(self.case, self.plan.reference).seconds  # half the steps
                      + self.runner.cand(self.case, self.plan.candidate).seconds)
        started = time.perf_counter()
        if started + self.runner.estimate(cost) > deadline:
            return result
        try:
            coarse_cand = self.runner.cand(self.case, self.plan.candidate, 2 * STEP)
            coarse_ref = self.runner.ref(self.case, self.plan.reference, 2 * STEP)
        except OutOfTimeError:
            return result
        coarse = compare_case(self.case, coarse_cand, coarse_ref, self.tol)[0]
        self.runner.observe(time.perf_counter() - started, cost)
        if not coarse.signals:
            return result
        by = {s.signal: s.max_error for s in coarse.signals}
        worst = max(failing, key=lambda s: s.max_error / max(s.allowed, 1e-300))
        ratio = by[worst.signal] / worst.max_error if worst.max_error > 0 else 1.0
        result = {**result, "double_step_ratio": ratio}
        if ratio > NUMERICAL_RATIO:
            result["verdict"] = "numerical"
            result["text"] = (f"numerical: inside the band, and at twice the step the difference in "
                              f"{worst.signal} grows {ratio:.2f} times (a solver's error, not a model's); "
                              "a looser --tolerance may be used for this plant")
        else:
            result["text"] += (f"; inside the band, but at twice the step it changes only {ratio:.2f} "
                               "times: a model difference, not a solver's (no --tolerance should hide it)")
        return result


def diagnose_all(pairs: list[tuple[Case, CaseReport, Plan]], runner: Runner, tol: Tolerance,
                 deadline: float, budget: float = DIAGNOSIS_BUDGET) -> None:
    """The diagnosis of every failed case: first a set that explains each, then, cheapest
    case first, the smallest such set; within ``deadline`` (``time.perf_counter()``): no rerun
    goes on past it. ``budget``: the multiple of the suite's time it gives, for the texts."""
    found = [Diagnosis(case, report, plan, runner, tol, budget) for case, report, plan in pairs]
    runner.deadline = deadline
    try:
        for d in found:
            d.search(deadline)
        results = {id(d): d.step_check(d.result(), deadline) for d in found}
        for d in sorted(found, key=lambda d: d._cost(d.found or ())):
            if d.found is not None:
                d.narrow(deadline)
                results[id(d)] = d.result()
    finally:
        runner.deadline = None
    for d in found:
        d.failed.diagnosis = results[id(d)]
