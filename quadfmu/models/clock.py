"""The models' rule for the host's clock: a time within ``TIME_TOLERANCE * max(1, |mark|)`` of
a mark (a reference segment's end, a gust's start or end, a disturbance step, a fault time)
counts as that mark.

Hosts keep time their own way: the project's master computes ``t0 + k * h``; Ecos sums its
steps (t₁₀₀₀ = 1.0000000000000007, t₄₀₀₀ = 3.9999999999996705), and lands on the other side
of a mark that a product lands on exactly. Where a model switches at a mark (the cubic
references' acceleration jumps at both ends, a torque steps), that is a different output for a
step. Each model takes the window of its marks once, when its parameters are set
(:func:`window`), and compares the time with its bounds in the hot path: no call per step.
The adapter (:mod:`quadfmu.models.adapter`) also runs each step on its own clock; docs/interop.md,
"The host's clock".
"""

from __future__ import annotations

import math

TIME_TOLERANCE = 1e-9
"""Relative tolerance on times: |t - mark| <= 1e-9 max(1, |mark|) counts as the mark (and, in
the adapter, |t - t_expected| on a communication point)."""


def window(mark: float) -> tuple[float, float]:
    """(earliest, latest): the times that count as ``mark``, mark -+ TIME_TOLERANCE max(1, |mark|).

    So "from the mark on" is ``t >= earliest`` and "up to the mark" is ``t <= latest``; an
    infinite mark (never) stays infinite."""
    if not math.isfinite(mark):
        return mark, mark
    d = TIME_TOLERANCE * max(1.0, abs(mark))
    return mark - d, mark + d
