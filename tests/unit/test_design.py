"""The sampled-data analysis of the design formulas (quadfmu.studies.design.sampled_loop)
against closed forms, and its figures for the seed's law and the observer-based one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadfmu.models.scenario import DATASHEET_SENSORS, OBSERVER_LAW, Scenario, scenario_for
from quadfmu.studies.design import motor_lag_limit, sampled_loop


def test_a_fast_sampled_pd_loop_has_the_continuous_damping_and_frequency():
    # u = 0, no lag, no delay, no drag: theta'' = -K_p theta - K_d theta', zeta 0.6, omega 7
    sc = Scenario().with_overrides({"controller.robust_mode": 0, "plant.Kmy": 0.0})
    modes = sampled_loop(sc, step=1e-5, tau_m=0.0, sensor_delay=0, dlpf_pole=0.0)
    assert modes.damping == pytest.approx(0.6, rel=1e-3)
    assert modes.frequency == pytest.approx(7.0 * math.sqrt(1 - 0.36) / (2 * math.pi), rel=1e-3)


def test_a_sampled_double_integrator_with_pd_matches_its_discrete_closed_form():
    # ZOH double integrator with state feedback: the 2x2 closed-loop matrix written by hand
    h, kp, kd = 2e-3, 49.0, 8.4
    sc = Scenario().with_overrides({"controller.robust_mode": 0, "plant.Kmy": 0.0})
    phi = np.array([[1.0, h], [0.0, 1.0]])
    gam = np.array([h * h / 2, h])
    z = np.sort_complex(np.linalg.eigvals(phi - np.outer(gam, [kp, kd])))
    modes = sampled_loop(sc, step=h, tau_m=0.0, sensor_delay=0, dlpf_pole=0.0)
    nonzero = np.sort_complex(np.array([v for v in modes.eigenvalues if abs(v) > 1e-12]))
    np.testing.assert_allclose(nonzero, z, atol=1e-12)


@pytest.mark.parametrize("robust", [False, True])
def test_a_fast_sampled_loop_loses_stability_at_the_routh_bound_of_the_lagged_loop(robust):
    # (tau s + 1)(s^2 + k s) + D' s + P = 0, k = K_m/I, D' = K_d + g b, P = K_p + g a:
    # Routh gives tau < (k + D') / (P - k (k + D')); motor_lag_limit drops the tau k s^2 term
    mode = 2 if robust else 0
    sc = Scenario().with_overrides({"controller.robust_mode": mode})
    cp, pp = sc.controller, sc.plant
    g = cp.rho / cp.epsilon if robust else 0.0
    a, b, kp, kd = 1 / 98, (1 / 98 + 0.5) / 8.4, 49.0, 8.4
    k = pp.Kmy / pp.Iy
    d, p = kd + g * b, kp + g * a
    approx = motor_lag_limit(sc, robust=robust)
    assert approx == pytest.approx((k + d) / p)
    if p - k * (k + d) <= 0.0:  # the layer's damping: no lag destabilises the continuous loop
        assert robust
        assert sampled_loop(sc, step=1e-5, tau_m=2.0 * approx, sensor_delay=0, dlpf_pole=0.0).radius < 1.0
        return
    limit = (k + d) / (p - k * (k + d))
    below = sampled_loop(sc, step=1e-5, tau_m=0.9 * limit, sensor_delay=0, dlpf_pole=0.0)
    above = sampled_loop(sc, step=1e-5, tau_m=1.1 * limit, sensor_delay=0, dlpf_pole=0.0)
    assert below.radius < 1.0 < above.radius


def test_the_seed_law_layer_mode_as_the_review_measured_it():
    # the 17.6 Hz layer mode: damping 0.07 without the delay, 0.015 with one step, unstable
    # with two (Jacobi) for tau_m <= 0.2 s, stable again at 1 s
    sc = scenario_for("stand_sensed")
    no_delay = sampled_loop(sc, sensor_delay=0, dlpf_pole=0.0)
    one = sampled_loop(sc, dlpf_pole=0.0)
    assert no_delay.frequency == pytest.approx(17.6, abs=0.1)
    assert no_delay.damping == pytest.approx(0.070, abs=0.002)
    assert one.damping == pytest.approx(0.015, abs=0.001)
    assert all(sampled_loop(sc, tau_m=tau, dlpf_pole=0.0, algorithm="jacobi").damping < 0.0
               for tau in (0.02, 0.05, 0.2))
    assert sampled_loop(sc, tau_m=1.0, dlpf_pole=0.0, algorithm="jacobi").damping > 0.0


def test_the_observer_law_keeps_its_damping_over_the_motor_range_and_both_algorithms():
    sc = scenario_for("stand_sensed").with_overrides({**OBSERVER_LAW, **DATASHEET_SENSORS})
    for axis in ("phi", "theta", "psi"):
        for tau in (0.02, 0.05, 0.1, 0.2):
            for algorithm in ("gauss-seidel", "jacobi"):
                assert sampled_loop(sc, axis=axis, tau_m=tau, algorithm=algorithm).damping > 0.0


def test_bad_arguments_are_refused_by_name():
    with pytest.raises(ValueError, match="algorithm"):
        sampled_loop(algorithm="sideways")
    with pytest.raises(ValueError, match="axis"):
        sampled_loop(axis="x")
