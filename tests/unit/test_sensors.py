"""The sensor chain (quadfmu/models/sensors.py): pass-through, noise, quantization, delay,
the Mahony filter, seeding and state."""

from __future__ import annotations

import json
import math
import statistics

import pytest

from quadfmu.models.errors import ParameterError
from quadfmu.models.sensors import (
    MPU6000_ACCEL_DENSITY,
    MPU6000_DLPF,
    MPU6000_GYRO_DENSITY,
    SensorParams,
    Sensors,
    datasheet_sensors,
    dlpf_design,
    ideal_sensors,
)

H = 1e-3
NOISELESS = dict(gyro_noise_density=0.0, gyro_bias_walk=0.0, gyro_lsb=0.0, accel_noise_density=0.0,
                 accel_lsb=0.0)


def _inputs(k: int) -> tuple[float, ...]:
    """A smooth attitude history with rates (not consistent physics, only distinct values)."""
    t = k * H
    return (0.1 * math.sin(t), 0.3 * math.sin(0.5 * t), 0.05 * t, 0.1 * math.cos(t),
            0.15 * math.cos(0.5 * t), 0.05, 0.1 * math.cos(t), 0.15, 0.02, 0.0, 0.0, 0.0)


def test_ideal_sensors_pass_the_plant_values_through_unchanged():
    s = Sensors(ideal_sensors())
    assert s.params.ideal
    for k in range(50):
        out = s.step(k * H, H, _inputs(k))
        assert out[:9] == _inputs(k)[:9] and out[9] == 0.0


def test_gyro_noise_has_the_datasheet_density_and_is_seeded():
    params = SensorParams(**{**NOISELESS, "gyro_noise_density": MPU6000_GYRO_DENSITY}, delay_steps=0)
    still = (0.0,) * 12
    s = Sensors(params)
    readings = [s.step(k * H, H, still)[6] for k in range(20000)]
    sigma = MPU6000_GYRO_DENSITY * math.sqrt(1000.0)  # 0.005 deg/s/sqrt(Hz) at 1 kHz: 2.76e-3 rad/s
    assert statistics.pstdev(readings) == pytest.approx(sigma, rel=0.03)
    again = Sensors(params)
    assert [again.step(k * H, H, still)[6] for k in range(100)] == readings[:100]
    other = Sensors(SensorParams(**{**NOISELESS, "gyro_noise_density": MPU6000_GYRO_DENSITY},
                                 delay_steps=0, seed=2))
    assert [other.step(k * H, H, still)[6] for k in range(100)] != readings[:100]


def test_gyro_readings_are_whole_multiples_of_the_lsb():
    lsb = 1.0642e-3
    s = Sensors(SensorParams(**{**NOISELESS, "gyro_lsb": lsb}, delay_steps=0))
    for k in range(100):
        g = s.step(k * H, H, _inputs(k))[6:9]
        for value in g:
            assert abs(value / lsb - round(value / lsb)) < 1e-9
        assert abs(g[0] - _inputs(k)[6]) <= lsb / 2 + 1e-15


def test_delay_gives_the_sample_of_delay_steps_earlier():
    d = 3  # a small bias on both: the two go through the estimator, not the pass-through
    plain = Sensors(SensorParams(**NOISELESS, delay_steps=0, gyro_bias_x=1e-4))
    late = Sensors(SensorParams(**NOISELESS, delay_steps=d, gyro_bias_x=1e-4))
    a = [plain.step(k * H, H, _inputs(k)) for k in range(40)]
    b = [late.step(k * H, H, _inputs(k)) for k in range(40)]
    assert b[:d + 1] == [a[0]] * (d + 1)  # the first sample is held until the line fills
    assert b[d:] == a[:40 - d]


def test_sample_rate_holds_between_samples():
    s = Sensors(SensorParams(**NOISELESS, delay_steps=0, sample_rate=250.0))
    outs = [s.step(k * H, H, _inputs(k)) for k in range(12)]
    assert outs[0] == outs[1] == outs[2] == outs[3] != outs[4]
    assert outs[4] == outs[7] != outs[8]


def test_mahony_filter_estimates_a_constant_gyro_bias_and_holds_the_tilt():
    bias = 0.01  # rad/s about y_B: without the filter the pitch would drift 0.6 rad in 60 s
    s = Sensors(SensorParams(**NOISELESS, delay_steps=0, gyro_bias_y=bias))
    still = (0.1, 0.3, 0.0) + (0.0,) * 9
    for k in range(60000):
        out = s.step(k * H, H, still)
    assert s._bhat[1] == pytest.approx(bias, rel=0.15)
    assert abs(out[0] - 0.1) < 2e-3 and abs(out[1] - 0.3) < 5e-3
    assert out[9] > 0.0  # the yaw has no aiding: it drifts with the unobservable bias part


def test_state_round_trips_through_json_with_the_random_generator():
    params = SensorParams(delay_steps=2)
    a = Sensors(params)
    for k in range(137):  # mid-block of normal deviates, the delay line full
        a.step(k * H, H, _inputs(k))
    b = Sensors(params)
    b.set_state(json.loads(json.dumps(a.get_state())))
    for k in range(137, 600):
        assert a.step(k * H, H, _inputs(k)) == b.step(k * H, H, _inputs(k))


def test_initial_outputs_do_not_advance_the_state():
    params = SensorParams()
    a, b = Sensors(params), Sensors(params)
    first = a.initial(0.0, _inputs(0))
    assert a.step(0.0, H, _inputs(0)) == b.step(0.0, H, _inputs(0))
    assert first == b._held or params.delay_steps > 0


@pytest.mark.parametrize("change, text", [
    ({"gyro_noise_density": -1.0}, "gyro_noise_density must be >= 0"),
    ({"delay_steps": 1.5}, "delay_steps must be an int"),
    ({"seed": "x"}, "seed must be an int"),
    ({"sample_rate": math.inf}, "must be finite"),
    ({"dlpf_cfg": 7}, "dlpf_cfg must be -1"),
    ({"dlpf_cfg": 0, "sample_rate": 0.0}, "sample_rate must be > 0 with a dlpf_cfg"),
    ({"accel_bias_walk": -1e-3}, "accel_bias_walk must be >= 0"),
])
def test_bad_sensor_parameters_are_refused_by_name(change, text):
    with pytest.raises(ParameterError, match=text):
        SensorParams(**change)


@pytest.mark.parametrize("cfg", [0, 2, 4])
def test_datasheet_gyro_noise_is_the_one_sided_density_over_the_dlpf_bandwidth(cfg):
    # DLPF_CFG = 2 (98 Hz): the datasheet's total RMS noise line, 0.05 deg/s-rms at 100 Hz,
    # is N sqrt(B); cfg 0 (256 Hz) gives about 1.4e-3 rad/s, half the two-sided 2.76e-3
    params = datasheet_sensors(**{**NOISELESS, "gyro_noise_density": MPU6000_GYRO_DENSITY},
                               delay_steps=0, dlpf_cfg=cfg)
    s = Sensors(params)
    still = (0.0,) * 12
    readings = [s.step(k * H, H, still)[6] for k in range(40000)]
    bandwidth = MPU6000_DLPF[cfg][1][0]
    assert statistics.pstdev(readings[100:]) == pytest.approx(
        MPU6000_GYRO_DENSITY * math.sqrt(bandwidth), rel=0.04)


def test_dlpf_design_matches_the_documented_bandwidth_and_delay():
    for (acc_b, acc_d), (gyr_b, gyr_d) in MPU6000_DLPF.values():
        for bandwidth, delay in ((acc_b, acc_d), (gyr_b, gyr_d)):
            a, n, ratio = dlpf_design(bandwidth, delay, 1000.0)
            assert 500.0 * ratio**2 == pytest.approx(bandwidth)  # noise-equivalent bandwidth
            own = a / (1.0 - a)  # group delay in samples
            assert n == max(0, round(delay - own))
    a, n, _ = dlpf_design(256.0, 0.98, 1000.0)
    assert (round(a, 3), n) == (0.323, 1)


def test_dlpf_delays_a_step_of_rate_by_its_group_delay_and_the_whole_samples():
    params = SensorParams(**NOISELESS, delay_steps=0, dlpf_cfg=3, mahony_kp=0.0, mahony_ki=0.0)
    a, n, _ = dlpf_design(42.0, 4.8, 1000.0)
    s = Sensors(params)
    outs = [s.step(k * H, H, (0.0,) * 7 + ((0.1 if k >= 10 else 0.0),) + (0.0,) * 4)[7]
            for k in range(200)]
    expected = [0.0] * 10 + [0.1 * (1.0 - a ** (j + 1)) for j in range(190)]
    expected = [0.0] * n + expected[:200 - n]
    assert outs == pytest.approx(expected, abs=1e-15)


def test_accelerometer_bias_tilts_the_estimate_by_bias_over_g():
    bias = 0.0147  # 1.5 mg along x_B, f_x = g sin(theta): the filter sees a pitch of 1.5 mrad
    s = Sensors(SensorParams(**NOISELESS, delay_steps=0, accel_bias_x=bias, mahony_ki=0.0))
    still = (0.0,) * 12
    for k in range(20000):  # 10 time constants 1/k_P
        out = s.step(k * H, H, still)
    assert out[1] == pytest.approx(math.atan(bias / 9.80665), rel=1e-3)
    assert not SensorParams(**NOISELESS, accel_bias_x=bias).ideal


def test_negative_biases_are_accepted_and_act_with_their_sign():
    s = Sensors(SensorParams(**NOISELESS, delay_steps=0, gyro_bias_z=-0.01, mahony_ki=0.0))
    out = s.step(0.0, H, (0.0,) * 12)
    assert out[8] == -0.01


def test_accelerometer_bias_walk_is_seeded_and_in_the_state():
    params = SensorParams(delay_steps=1, accel_bias_walk=1e-3, dlpf_cfg=1)
    a = Sensors(params)
    for k in range(333):
        a.step(k * H, H, _inputs(k))
    assert a._abias != [0.0, 0.0, 0.0]
    b = Sensors(params)
    b.set_state(json.loads(json.dumps(a.get_state())))
    for k in range(333, 700):
        assert a.step(k * H, H, _inputs(k)) == b.step(k * H, H, _inputs(k))


def test_accelerometer_density_is_one_sided_under_the_dlpf():
    params = datasheet_sensors(**{**NOISELESS, "accel_noise_density": MPU6000_ACCEL_DENSITY},
                               delay_steps=0, mahony_kp=0.0, mahony_ki=0.0)
    assert params.dlpf_cfg == 0
    s = Sensors(params)
    for k in range(2):
        s.step(k * H, H, (0.0,) * 12)
    # the specific force is not an output: read the filter's accelerometer channel
    xs = []
    for k in range(2, 30000):
        s.step(k * H, H, (0.0,) * 12)
        xs.append(s._filt[1][0])
    assert statistics.pstdev(xs) == pytest.approx(MPU6000_ACCEL_DENSITY * math.sqrt(260.0), rel=0.04)
