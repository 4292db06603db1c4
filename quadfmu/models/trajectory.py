"""Attitude references: a third-order polynomial per axis with zero rate at both ends."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CubicSegment:
    """Holds ``start`` until ``t0``, moves along a cubic to ``end`` at ``t1``, holds after.

    On [t0, t1], with s = (t - t0)/(t1 - t0) and D = end - start:
    ref = start + D (3 s^2 - 2 s^3), rate = 6 D s (1 - s)/T, accel = 6 D (1 - 2 s)/T^2.
    The rate is continuous (zero at both ends); the acceleration jumps at t0 and t1, as it
    does for any cubic with those end conditions.
    """

    t0: float
    t1: float
    start: float
    end: float

    def __call__(self, t: float) -> tuple[float, float, float]:
        """(reference, rate, acceleration) at time t, in rad, rad/s, rad/s^2."""
        if t <= self.t0:
            return self.start, 0.0, 0.0
        if t >= self.t1:
            return self.end, 0.0, 0.0
        span = self.t1 - self.t0
        s = (t - self.t0) / span
        delta = self.end - self.start
        return (self.start + delta * s * s * (3.0 - 2.0 * s),
                6.0 * delta * s * (1.0 - s) / span,
                6.0 * delta * (1.0 - 2.0 * s) / (span * span))
