"""References: the attitude cubics of the stand (a third-order polynomial per axis with zero
rate at both ends) and the flight paths of the position controller (minimum-jerk waypoint
segments and a figure-eight), each giving its derivatives analytically."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Tuple  # noqa: UP035  (3.8: see Vec3)

from .clock import window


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
        if t <= window(self.t0)[1]:  # a time that counts as t0 (quadfmu.models.clock) is t0
            return self.start, 0.0, 0.0
        if t >= window(self.t1)[0]:
            return self.end, 0.0, 0.0
        span = self.t1 - self.t0
        s = (t - self.t0) / span
        delta = self.end - self.start
        return (self.start + delta * s * s * (3.0 - 2.0 * s),
                6.0 * delta * s * (1.0 - s) / span,
                6.0 * delta * (1.0 - 2.0 * s) / (span * span))


def min_jerk(tau: float) -> tuple[float, float, float, float]:
    """The rest-to-rest minimum-jerk blend on tau in [0, 1] and its first three derivatives
    with respect to tau: s = 10 tau^3 - 15 tau^4 + 6 tau^5 (Flash & Hogan, 1985).

    s(0) = 0, s(1) = 1, and s', s'' vanish at both ends, so segments joined at rest keep the
    velocity and the acceleration continuous. Peaks: max s' = 15/8 at tau = 1/2, max |s''| =
    10/sqrt(3) at tau = 1/2 -+ sqrt(3)/6."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0, 0.0
    t2 = tau * tau
    return (t2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau)),
            30.0 * t2 * (1.0 - tau) * (1.0 - tau),
            60.0 * tau * (1.0 + tau * (-3.0 + 2.0 * tau)),
            60.0 + tau * (-360.0 + 360.0 * tau))


MIN_JERK_PEAK_RATE = 15.0 / 8.0
"""Peak of ds/dtau of :func:`min_jerk`: a segment of length D and duration T peaks at 15 D / (8 T)."""
MIN_JERK_PEAK_ACCEL = 10.0 / 3.0 ** 0.5
"""Peak of |d2s/dtau2| of :func:`min_jerk`: the segment's peak acceleration is 10 D / (sqrt(3) T^2)."""

# typing.Tuple, not tuple[...]: these aliases are evaluated at import, and the FMUs run on
# Python 3.8 too (tests/fmu/test_portable_build.py imports them there)
Vec3 = Tuple[float, float, float]  # noqa: UP006
PathSample = Tuple[Vec3, Vec3, Vec3]  # noqa: UP006
"""(position m, velocity m/s, acceleration m/s^2), each (north, east, down)."""


@dataclass(frozen=True)
class WaypointPath:
    """Rest-to-rest minimum-jerk segments through waypoints (NED, m).

    Holds ``points[0]`` until ``t_start``; segment i runs from ``points[i]`` to
    ``points[i + 1]`` in ``durations[i]`` seconds along the straight line, with the blend of
    :func:`min_jerk`; holds the last point after. Velocity and acceleration are zero at every
    waypoint, hence continuous everywhere (the jerk is not)."""

    t_start: float
    points: tuple[Vec3, ...]
    durations: tuple[float, ...]

    @staticmethod
    def timed(t_start: float, points: tuple[Vec3, ...], v_max: float, a_max: float,
              t_min: float = 0.5) -> WaypointPath:
        """Durations from a speed and an acceleration bound: the shortest T with peak speed
        15 D / (8 T) <= v_max and peak acceleration 10 D / (sqrt(3) T^2) <= a_max, at least
        ``t_min`` (a zero-length segment is a pause of ``t_min``)."""
        durations = []
        for a, b in zip(points, points[1:]):
            dist = math.sqrt(sum((q - p) ** 2 for p, q in zip(a, b)))
            durations.append(max(t_min, MIN_JERK_PEAK_RATE * dist / v_max,
                                 math.sqrt(MIN_JERK_PEAK_ACCEL * dist / a_max)))
        return WaypointPath(t_start, tuple(points), tuple(durations))

    @property
    def t_end(self) -> float:
        return self.t_start + sum(self.durations)

    def __call__(self, t: float) -> PathSample:
        zero = (0.0, 0.0, 0.0)
        t_i = self.t_start
        if t <= t_i or len(self.points) == 1:
            return self.points[0], zero, zero
        for i, span in enumerate(self.durations):
            if t < t_i + span:
                a, b = self.points[i], self.points[i + 1]
                s, ds, dds, _ = min_jerk((t - t_i) / span)
                d = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
                k1, k2 = ds / span, dds / (span * span)
                return ((a[0] + s * d[0], a[1] + s * d[1], a[2] + s * d[2]),
                        (k1 * d[0], k1 * d[1], k1 * d[2]), (k2 * d[0], k2 * d[1], k2 * d[2]))
            t_i += span
        return self.points[-1], zero, zero


@dataclass(frozen=True)
class FigureEight:
    """A horizontal figure-eight (lemniscate of Gerono) about ``centre`` (NED, m):

    x = x_c + A sin(s), y = y_c + (A/2) sin(2 s), z = z_c,

    with the phase s(t) starting at rest at ``t_start``: its rate rises along the
    minimum-jerk blend to omega = 2 pi / period over ``ramp`` seconds, cruises, and falls
    back to rest symmetrically so that s ends at 2 pi laps. Rate, acceleration and jerk of
    the phase are continuous, so the path's velocity and acceleration are too."""

    t_start: float
    centre: Vec3
    amplitude: float
    period: float
    laps: float
    ramp: float

    def __post_init__(self) -> None:
        if self.cruise < 0.0:
            raise ValueError(f"figure-eight: {self.laps!r} laps of {self.period!r} s are too short "
                             f"for two ramps of {self.ramp!r} s")

    @property
    def omega(self) -> float:
        return 2.0 * math.pi / self.period

    @property
    def cruise(self) -> float:
        """Time at full rate: s_end / omega - ramp (the two ramps cover omega ramp together)."""
        return self.laps * self.period - self.ramp

    @property
    def t_end(self) -> float:
        return self.t_start + 2.0 * self.ramp + self.cruise

    def phase(self, t: float) -> tuple[float, float, float]:
        """(s, ds/dt, d2s/dt2) at time t."""
        w, r = self.omega, self.ramp
        u = t - self.t_start
        if u <= 0.0:
            return 0.0, 0.0, 0.0
        if u < r:
            tau = u / r
            blend, dblend, _, _ = min_jerk(tau)
            # integral of the blend: 5/2 tau^4 - 3 tau^5 + tau^6
            return w * r * tau ** 4 * (2.5 + tau * (-3.0 + tau)), w * blend, w * dblend / r
        s_end = 2.0 * math.pi * self.laps
        if u < r + self.cruise:
            return 0.5 * w * r + w * (u - r), w, 0.0
        back = self.t_end - t
        if back <= 0.0:
            return s_end, 0.0, 0.0
        tau = back / r
        blend, dblend, _, _ = min_jerk(tau)
        return s_end - w * r * tau ** 4 * (2.5 + tau * (-3.0 + tau)), w * blend, -w * dblend / r

    def __call__(self, t: float) -> PathSample:
        s, ds, dds = self.phase(t)
        a = self.amplitude
        sn, cs = math.sin(s), math.cos(s)
        s2, c2 = math.sin(2.0 * s), math.cos(2.0 * s)
        xc, yc, zc = self.centre
        return ((xc + a * sn, yc + 0.5 * a * s2, zc),
                (a * cs * ds, a * c2 * ds, 0.0),
                (a * (cs * dds - sn * ds * ds), a * (c2 * dds - 2.0 * s2 * ds * ds), 0.0))
