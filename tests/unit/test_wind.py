"""Unit tests of :mod:`quadfmu.models.wind` (Dryden turbulence, gust, disturbance torques)."""

from __future__ import annotations

import ast
import dataclasses
import math
import pickle
import sys
from pathlib import Path

import numpy as np
import pytest

from quadfmu.models import wind
from quadfmu.models.wind import (
    OUTPUT_NAMES,
    WindGenerator,
    WindParameterError,
    WindParams,
    default_scenario_wind,
)

# A fast-decorrelating configuration: V = 500 m/s (through the floor) makes
# L_u/V = 0.135 s and L_w/V = 0.02 s, so a few hundred seconds of simulated time
# hold thousands of independent samples.  The mean is small next to the floor.
MEAN = (5.0, 0.0, 0.5)
FAST = WindParams(
    wind_mean_x=MEAN[0],
    wind_mean_y=MEAN[1],
    wind_mean_z=MEAN[2],
    airspeed_floor=500.0,
    altitude=10.0,
    turbulence_w20=1.5,
    tau_noise_std_x=0.01,
    tau_noise_std_y=0.02,
    tau_noise_std_z=0.03,
    tau_noise_bandwidth=5.0,
)


def _run(gen: WindGenerator, n: int, h: float) -> np.ndarray:
    """Return the (n, 6) array of outputs of n steps of size h from t = 0."""
    step = gen.step
    return np.array([step(k * h, h) for k in range(n)])


def _low_altitude_model(
    altitude_m: float, w20: float
) -> tuple[float, float, float, float]:
    """Return (L_u, L_w, sigma_u, sigma_w) in m and m/s, MIL-HDBK-1797 low altitude."""
    h_ft = min(max(altitude_m / 0.3048, 10.0), 1000.0)
    denom = 0.177 + 0.000823 * h_ft
    return (
        h_ft / denom**1.2 * 0.3048,
        h_ft * 0.3048,
        0.1 * w20 / denom**0.4,
        0.1 * w20,
    )


# ----------------------------------------------------------------- statistics
@pytest.mark.parametrize(
    ("h", "n_seeds", "n_steps"), [(1e-3, 40, 5000), (1e-2, 40, 1000)]
)
def test_stationary_std_and_mean(h: float, n_seeds: int, n_steps: int) -> None:
    """Std of u, v, w and torque noise is sigma for any h; mean is the mean wind."""
    l_u, l_w, sigma_u, sigma_w = _low_altitude_model(FAST.altitude, FAST.turbulence_w20)
    runs = [
        _run(WindGenerator(dataclasses.replace(FAST, seed=s)), n_steps, h)
        for s in range(n_seeds)
    ]
    data = np.concatenate(runs)
    # mean wind along +x: u = north, v = east, w = down
    total_time = n_seeds * n_steps * h
    expected_std = (sigma_u, sigma_u, sigma_w, 0.01, 0.02, 0.03)
    corr_time = (l_u / 500.0, l_u / 500.0, l_w / 500.0) + (
        1.0 / (2.0 * math.pi * 5.0),
    ) * 3
    expected_mean = (*MEAN, 0.0, 0.0, 0.0)
    for i in range(6):
        std = float(np.std(data[:, i]))
        assert abs(std / expected_std[i] - 1.0) < 0.10, (
            OUTPUT_NAMES[i],
            std,
            expected_std[i],
        )
        # standard error of the mean of a correlated process, ~ sigma sqrt(2 tau / T)
        sem = expected_std[i] * math.sqrt(2.0 * corr_time[i] / total_time)
        assert abs(float(np.mean(data[:, i])) - expected_mean[i]) < 4.0 * sem, (
            OUTPUT_NAMES[i]
        )


def test_std_is_independent_of_step_size_at_large_steps() -> None:
    """A step much longer than L_w/V still gives the stationary std (exact)."""
    _, _, sigma_u, sigma_w = _low_altitude_model(FAST.altitude, FAST.turbulence_w20)
    gen = WindGenerator(FAST)
    data = _run(gen, 20000, 0.05)  # h = 2.5 L_w/V
    assert abs(float(np.std(data[:, 2])) / sigma_w - 1.0) < 0.05
    assert abs(float(np.std(data[:, 1])) / sigma_u - 1.0) < 0.10
    assert abs(float(np.std(data[:, 0])) / sigma_u - 1.0) < 0.10


def test_autocorrelation_matches_dryden() -> None:
    """rho_u = exp(-V tau/L_u); rho_v, rho_w = (1 - V tau/(2L)) exp(-V tau/L)."""
    l_u, l_w, _, _ = _low_altitude_model(FAST.altitude, FAST.turbulence_w20)
    v_air, h, lag_uv, lag_w = 500.0, 0.01, 10, 1
    first, after_w, after_uv = [], [], []
    for seed in range(2000):
        gen = WindGenerator(dataclasses.replace(FAST, seed=seed))
        first.append(gen.step(0.0, h))
        after_w.append(gen.step(h, h))
        for k in range(2, lag_uv):
            gen.step(k * h, h)
        after_uv.append(gen.output(lag_uv * h))
    a, bw, buv = (
        np.array(x) - np.array((*MEAN, 0.0, 0.0, 0.0))
        for x in (first, after_w, after_uv)
    )
    xi_u = v_air * lag_uv * h / l_u
    xi_w = v_air * lag_w * h / l_w
    rho_u = float(np.corrcoef(a[:, 0], buv[:, 0])[0, 1])
    rho_v = float(np.corrcoef(a[:, 1], buv[:, 1])[0, 1])
    rho_w = float(np.corrcoef(a[:, 2], bw[:, 2])[0, 1])
    assert abs(rho_u - math.exp(-xi_u)) < 0.06
    assert abs(rho_v - (1.0 - xi_u / 2.0) * math.exp(-xi_u)) < 0.06
    assert abs(rho_w - (1.0 - xi_w / 2.0) * math.exp(-xi_w)) < 0.06
    # first-order Gauss-Markov torque noise, corner 5 Hz: exp(-2 pi f_c tau)
    rho_n = float(np.corrcoef(a[:, 3], bw[:, 3])[0, 1])
    assert abs(rho_n - math.exp(-2.0 * math.pi * 5.0 * lag_w * h)) < 0.06


@pytest.mark.parametrize("h", [1e-7, 1e-3, 0.3, 1.0, 4.0, 30.0])
def test_second_order_noise_covariance_matches_quadrature(h: float) -> None:
    """Qd = int_0^h e^(As) G G^T e^(A^T s) ds of the double pole, vs quadrature."""
    p = 0.9
    s = np.linspace(0.0, h, 400001)
    e = np.exp(-2.0 * p * s)
    numeric = [np.trapezoid(e, s), np.trapezoid(s * e, s), np.trapezoid(s * s * e, s)]
    closed = wind._second_order_covariance(p, h)
    np.testing.assert_allclose(closed, numeric, rtol=1e-8)
    stationary = wind._second_order_covariance(p, math.inf)
    b = 2.0 * p
    np.testing.assert_allclose(stationary, (1 / b, 1 / b**2, 2 / b**3), rtol=1e-15)


def test_scale_lengths_intensities_and_altitude_clamp() -> None:
    """MIL-HDBK-1797 low-altitude L and sigma; altitude clamped to [10, 1000] ft."""
    gen = WindGenerator(WindParams(altitude=10.0, turbulence_w20=1.5))
    l_u, l_w, sigma_u, sigma_w = _low_altitude_model(10.0, 1.5)
    assert gen.scale_lengths == pytest.approx((l_u, l_u, l_w), rel=1e-14)
    assert gen.sigmas == pytest.approx((sigma_u, sigma_u, sigma_w), rel=1e-14)
    assert gen.scale_lengths[2] == pytest.approx(10.0, rel=1e-14)
    low = [WindGenerator(WindParams(altitude=a)).scale_lengths for a in (0.5, 3.0)]
    high = [
        WindGenerator(WindParams(altitude=a)).scale_lengths for a in (400.0, 2000.0)
    ]
    assert low[0] == low[1] and low[0][2] == pytest.approx(3.048)
    assert high[0] == high[1] and high[0][2] == pytest.approx(304.8)
    # hover: |mean| = 0 uses the airspeed floor
    assert (
        WindGenerator(WindParams(wind_mean_x=0.0, airspeed_floor=2.0)).airspeed == 2.0
    )
    assert WindGenerator(WindParams(wind_mean_x=3.0, wind_mean_y=4.0)).airspeed == 5.0


def test_turbulence_axes_follow_the_mean_wind() -> None:
    """The u axis lies along the horizontal mean wind, v 90 deg to its right, w down."""
    gen = WindGenerator(WindParams(wind_mean_x=0.0, wind_mean_y=4.0, wind_mean_z=0.0))
    for k in range(50):
        u, v, w = gen.turbulence_uvw()
        out = gen.step(k * 0.01, 0.01)
        assert out[0] == pytest.approx(-v, abs=1e-12)  # right of east is south
        assert out[1] - 4.0 == pytest.approx(u, abs=1e-12)
        assert out[2] == pytest.approx(w, abs=1e-12)


# ------------------------------------------------------------- determinism
def _sequence(
    gen: WindGenerator, n: int = 500, h: float = 1e-3, t0: float = 0.0
) -> list:
    return [gen.step(t0 + k * h, h) for k in range(n)]


def test_same_seed_is_bit_identical_and_seeds_differ() -> None:
    """Equal seeds give equal floats; another seed another sequence."""
    params = dataclasses.replace(FAST, seed=7)
    a = _sequence(WindGenerator(params))
    b = _sequence(WindGenerator(params))
    c = _sequence(WindGenerator(dataclasses.replace(params, seed=8)))
    assert a == b
    assert all(x != y for x, y in zip(a[1:], c[1:], strict=True))


def test_state_round_trip_and_reset() -> None:
    """get_state/set_state (pickled, into a fresh generator) and reset rerun exactly."""
    gen = WindGenerator(FAST)
    start = _sequence(gen, 300)
    state = gen.get_state()
    cont = _sequence(gen, 300, t0=0.3)
    gen.set_state(state)
    assert _sequence(gen, 300, t0=0.3) == cont
    other = WindGenerator(FAST)
    other.set_state(pickle.loads(pickle.dumps(state)))
    assert _sequence(other, 300, t0=0.3) == cont
    gen.reset()
    assert _sequence(gen, 300) == start
    with pytest.raises(wind.WindStateError):
        gen.set_state((99, (), None))


def test_output_is_pure_and_step_is_sample_and_hold() -> None:
    """output() leaves the state alone; step() returns output(t), then advances."""
    gen = WindGenerator(FAST)
    y0 = gen.output(0.0)
    assert gen.output(0.0) == y0
    assert gen.step(0.0, 1e-3) == y0
    assert gen.output(0.0) != y0
    # a changed step size is honoured (and re-cached)
    gen.step(1e-3, 5e-3)
    gen.step(6e-3, 1e-3)
    with pytest.raises(WindParameterError, match="h"):
        gen.step(0.0, 0.0)


# ----------------------------------------------------- deterministic signals
def test_default_scenario_torques_exact() -> None:
    """Pulse on x over [2, 3] s, 0.1 N.m step on y at 5 s, 0.02 sin(pi t) on z."""
    params = default_scenario_wind()
    assert params.seed == 1
    assert (params.wind_mean_x, params.wind_mean_y, params.wind_mean_z) == (
        3.0,
        0.0,
        0.0,
    )
    assert params.turbulence_w20 == pytest.approx(15 * 0.514444)  # 15 kt: MIL-F-8785C light
    gen = WindGenerator(params)
    assert gen.output(1.0)[3:] == (0.0, 0.0, 0.02 * math.sin(math.pi))
    assert gen.output(2.5)[3] == 0.05
    assert gen.output(2.0)[3] == 0.0 and gen.output(3.0)[3] == 0.0
    assert gen.output(3.001)[3] == 0.0
    assert gen.output(4.999)[4] == 0.0
    assert gen.output(5.0)[4] == 0.1
    assert gen.output(7.0)[4] == 0.1
    assert gen.output(0.5)[5] == 0.02 * math.sin(math.pi * 0.5)
    # the torques do not depend on the turbulence state
    out = [gen.step(k * 0.01, 0.01) for k in range(1000)]
    assert out[500][4] == 0.1 and out[499][4] == 0.0
    assert out[250][3] == pytest.approx(0.05, abs=1e-15)


def test_torque_components() -> None:
    """Constant + step + sinusoid + 1-cos pulse, summed, on every axis."""
    kw = {}
    for i, a in enumerate("xyz"):
        kw |= {
            f"tau_const_{a}": 0.1 * (i + 1),
            f"tau_step_{a}": 0.2,
            f"tau_step_time_{a}": 1.0 + i,
            f"tau_sin_amp_{a}": 0.3,
            f"tau_sin_freq_{a}": 2.0,
            f"tau_sin_phase_{a}": 0.25 * i,
            f"tau_pulse_amp_{a}": 0.4,
            f"tau_pulse_start_{a}": 0.5,
            f"tau_pulse_length_{a}": 2.0,
        }
    gen = WindGenerator(WindParams(turbulence_w20=0.0, **kw))
    for t in np.linspace(-1.0, 5.0, 61):
        out = gen.output(float(t))
        for i in range(3):
            expected = 0.1 * (i + 1) + (0.2 if t >= 1.0 + i else 0.0)
            expected += 0.3 * math.sin(2 * math.pi * 2.0 * t + 0.25 * i)
            if 0.5 <= t <= 2.5:
                expected += 0.2 * (1 - math.cos(2 * math.pi * (t - 0.5) / 2.0))
            assert out[3 + i] == pytest.approx(expected, abs=1e-12)


def test_gust_shape() -> None:
    """MIL-F-8785C discrete gust: 0, then A/2 (1 - cos(pi (t - t0)/d)), then A."""
    amp = (1.0, -2.0, 0.5)
    params = WindParams(
        turbulence_w20=0.0,
        wind_mean_x=3.0,
        gust_start=1.0,
        gust_length=2.0,
        gust_amp_x=amp[0],
        gust_amp_y=amp[1],
        gust_amp_z=amp[2],
    )
    gen = WindGenerator(params)
    mean = (3.0, 0.0, 0.0)
    for t in np.linspace(0.0, 6.0, 121):
        if t < 1.0:
            shape = 0.0
        elif t <= 3.0:
            shape = 0.5 * (1.0 - math.cos(math.pi * (t - 1.0) / 2.0))
        else:
            shape = 1.0
        out = gen.output(float(t))
        for i in range(3):
            assert out[i] == pytest.approx(mean[i] + amp[i] * shape, abs=1e-12)
    assert gen.output(0.999)[:3] == mean
    assert gen.output(2.0)[0] == pytest.approx(3.5, abs=1e-15)
    assert gen.output(3.0)[:3] == pytest.approx((4.0, -2.0, 0.5), abs=1e-15)
    assert gen.output(100.0)[:3] == (4.0, -2.0, 0.5)
    step_gust = WindGenerator(dataclasses.replace(params, gust_length=0.0))
    assert step_gust.output(0.999)[0] == 3.0 and step_gust.output(1.0)[0] == 4.0


def test_zero_turbulence_gives_exactly_the_mean_wind() -> None:
    """turbulence_w20 = 0: the wind outputs are the mean wind, bit for bit."""
    gen = WindGenerator(
        WindParams(
            turbulence_w20=0.0, wind_mean_x=3.0, wind_mean_y=-1.25, wind_mean_z=0.5
        )
    )
    for k in range(200):
        assert gen.step(k * 1e-3, 1e-3)[:3] == (3.0, -1.25, 0.5)


# ---------------------------------------------------------------- parameters
@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("gust_length", -1.0),
        ("tau_pulse_length_y", -0.1),
        ("turbulence_w20", -0.5),
        ("tau_noise_std_z", -1e-3),
        ("airspeed_floor", 0.0),
        ("altitude", 0.0),
        ("altitude", -5.0),
        ("tau_noise_bandwidth", 0.0),
        ("wind_mean_y", math.nan),
        ("tau_sin_freq_x", math.inf),
        ("gust_amp_z", -math.inf),
        ("seed", 1.5),
    ],
)
def test_bad_parameter_is_named(name: str, value: float) -> None:
    """An invalid value raises WindParameterError naming the field (also replace)."""
    with pytest.raises(WindParameterError, match=name) as info:
        WindParams(**{name: value})
    assert isinstance(info.value, ValueError)
    with pytest.raises(WindParameterError, match=name):
        dataclasses.replace(WindParams(), **{name: value})


def test_params_are_frozen_and_flat() -> None:
    """Frozen dataclass of scalar fields; every axis has its tau_* fields."""
    params = WindParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.seed = 2  # type: ignore[misc]
    names = {f.name for f in dataclasses.fields(WindParams)}
    for a in "xyz":
        for stem in (
            "const",
            "step",
            "step_time",
            "sin_amp",
            "sin_freq",
            "sin_phase",
            "pulse_amp",
            "pulse_start",
            "pulse_length",
            "noise_std",
        ):
            assert f"tau_{stem}_{a}" in names
    assert all(isinstance(getattr(params, n), (int, float)) for n in names)
    assert OUTPUT_NAMES == (
        "wind_x",
        "wind_y",
        "wind_z",
        "tau_wind_x",
        "tau_wind_y",
        "tau_wind_z",
    )


# -------------------------------------------------------------- dependencies
def test_wind_imports_only_the_standard_library() -> None:
    """AST scan: every import of wind.py is stdlib (or first-party quadfmu)."""
    tree = ast.parse(Path(wind.__file__).read_text(encoding="utf-8"))
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.add(node.module.split(".")[0])
    assert roots, "the scan found no import at all"
    foreign = {r for r in roots if r not in sys.stdlib_module_names and r != "quadfmu"}
    assert not foreign, f"non-stdlib imports in wind.py: {sorted(foreign)}"


def test_gauss_draws_are_the_gauss_calls_bit_for_bit() -> None:
    """The wind's step draws its deviates in one call (_gauss_draws): the same values and the
    same generator state (its cached second deviate included) as that many gauss calls."""
    import random

    from quadfmu.models.wind import _gauss_draws

    for seed in range(12):
        a, b = random.Random(seed), random.Random(seed)
        if seed % 2:  # start with a cached deviate
            a.gauss(0.0, 1.0)
            b.gauss(0.0, 1.0)
        for k in (5, 3, 1, 8, 2, 0, 6):
            expected = [a.gauss(0.0, 1.0) for _ in range(k)]
            got = _gauss_draws(b, k)
            assert [x.hex() for x in got] == [x.hex() for x in expected], (seed, k)
            assert a.getstate() == b.getstate(), (seed, k)
