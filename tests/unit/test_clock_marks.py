"""The models' marks in time under a host's clock (quadfmu/models/clock.py): a time within
1e-9 max(1, |mark|) of a reference segment's end, a gust's start or end, a disturbance step or
a fault time counts as that mark. The times below are what a host that sums its 1 ms steps
reaches instead of the marks (Ecos 0.7.2: t₁₀₀₀ = 1.0000000000000007, t₄₀₀₀ =
3.9999999999996705); before the rule, the references' acceleration there was the segment's
(the rotor command 1.25 rad/s off for a step), and the torque step came a step late."""

from __future__ import annotations

import pytest

from quadfmu.models import actuators
from quadfmu.models.clock import TIME_TOLERANCE, window
from quadfmu.models.controller import RobustIDC
from quadfmu.models.params import ControllerParams, PlantParams
from quadfmu.models.trajectory import CubicSegment
from quadfmu.models.wind import WindGenerator, WindParams


def summed(steps: int, h: float = 1e-3) -> float:
    t = 0.0
    for _ in range(steps):
        t += h
    return t


def test_a_summed_clock_misses_the_marks_by_rounding_only():
    assert summed(1000) == 1.0000000000000007 and summed(4000) == 3.9999999999996705
    assert summed(5000) != 5.0
    for k in (1000, 4000, 5000):
        lo, hi = window(k * 1e-3)
        assert lo <= summed(k) <= hi


def test_the_window_is_the_tolerance_and_never_stays_never():
    assert window(0.0) == (-TIME_TOLERANCE, TIME_TOLERANCE)
    assert window(4.0) == (4.0 - 4e-9, 4.0 + 4e-9)
    assert window(float("inf")) == (float("inf"), float("inf"))


def test_a_reference_segment_s_ends_count_for_times_that_round_near_them():
    seg = CubicSegment(1.0, 4.0, 0.0, 0.5)
    assert seg(summed(1000)) == seg(1.0) == (0.0, 0.0, 0.0)
    assert seg(summed(4000)) == seg(4.0) == (0.5, 0.0, 0.0)
    assert seg(1.0 + 1e-6)[2] > 0.0 and seg(4.0 - 1e-6)[2] < 0.0  # outside the window: the segment


def test_the_controller_gives_the_marks_outputs_at_the_summed_times():
    law = RobustIDC(ControllerParams())
    state = (0.01, 0.02, 0.0, 0.0, 0.0, 0.0)
    for k in (1000, 4000):
        assert law.compute(summed(k), *state) == law.compute(k * 1e-3, *state), k


def test_a_torque_step_and_a_gust_count_from_the_summed_times():
    params = WindParams(tau_step_y=0.1, tau_step_time_y=4.0, gust_start=1.0, gust_length=3.0,
                        gust_amp_x=2.0, turbulence_w20=0.0, wind_mean_x=0.0)
    wind = WindGenerator(params)
    assert wind.output(summed(4000))[4] == wind.output(4.0)[4] == 0.1
    assert wind.output(summed(4000))[0] == wind.output(4.0)[0] == 2.0  # the gust is full
    assert wind.output(4.0 - 1e-6)[4] == 0.0  # before the window: no step yet


def test_a_rotor_fault_counts_from_a_clock_that_rounds_below_its_time():
    pr = PlantParams(fault_time=4.0, eff1=0.0)
    consts = actuators.constants(pr)
    hover = (400.0,) * 4 + (0.0,) * 6
    state = [0.0] * 6 + [1.0, 0.0, 0.0, 0.0] + [0.0] * 3
    outs = {}
    for clock in (summed(4000), 4.0):
        extra = actuators.initial_extra(pr)
        extra[-1] = clock
        outs[clock] = actuators.step(pr, list(state), extra, hover, 1, 1e-3, 1e-3, consts)[0]
    assert outs[summed(4000)] == outs[4.0]
    assert consts[0] == pytest.approx(4.0, abs=1e-8)
