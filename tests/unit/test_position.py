"""Analytic checks of the outer position loop and the flight paths (quadfmu.models.position,
quadfmu.models.trajectory)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from quadfmu.models.errors import ParameterError
from quadfmu.models.position import (
    DEFAULT_WAYPOINTS,
    PositionController,
    PositionParams,
    filter_step,
    limit_thrust_vector,
    thrust_attitude,
)
from quadfmu.models.trajectory import (
    MIN_JERK_PEAK_ACCEL,
    MIN_JERK_PEAK_RATE,
    FigureEight,
    WaypointPath,
    min_jerk,
)

HOVER_IN = (0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0)


def outputs(params: PositionParams, t: float, inputs=HOVER_IN) -> dict[str, float]:
    from quadfmu.models.position import OUTPUT_NAMES

    return dict(zip(OUTPUT_NAMES, PositionController(params).initial(t, inputs)))


def test_hover_thrust_is_m_g_and_attitude_level():
    out = outputs(PositionParams(mission=0), 0.0)
    p = PositionParams()
    assert out["thrust_cmd"] == pytest.approx(p.m * p.g, rel=1e-15)
    for name in ("phi_cmd", "theta_cmd", "phi_cmd_dot", "theta_cmd_ddot", "tilt_cmd"):
        assert out[name] == 0.0


@pytest.mark.parametrize("psi", [0.0, 0.7, -2.0])
@pytest.mark.parametrize("a", [(1.0, 0.0), (0.0, 1.0), (0.6, -0.8)])
def test_tilt_and_thrust_for_a_lateral_acceleration(psi, a):
    """T R(phi, theta, psi) e3 = m u exactly: the inversion of eq. (15), any yaw."""
    g, m = 9.81, 4.493
    u = (-a[0], -a[1], g)
    norm, phi, theta = thrust_attitude(u, psi)
    assert norm == pytest.approx(math.sqrt(a[0] ** 2 + a[1] ** 2 + g * g), rel=1e-14)
    tilt = math.acos(math.cos(phi) * math.cos(theta))
    assert tilt == pytest.approx(math.atan(math.hypot(*a) / g), rel=1e-12)
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))
    col3 = (cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf)  # seed eq. 1, third column
    # m dv/dt = -T R e3 + m g e3 with T = m |u| gives the commanded acceleration back
    acc = tuple(-m * norm * c / m for c in col3)
    assert acc[0] == pytest.approx(a[0], abs=1e-12) and acc[1] == pytest.approx(a[1], abs=1e-12)
    assert acc[2] + g == pytest.approx(0.0, abs=1e-12)
    if psi == 0.0 and a == (1.0, 0.0):
        assert theta < 0.0 and phi == 0.0  # nose down to go north (theta positive nose up)
    if psi == 0.0 and a == (0.0, 1.0):
        assert phi > 0.0 and theta == 0.0  # roll right to go east


def test_tilt_and_thrust_limits():
    p = PositionParams()
    u, tilt_lim, z_lim = limit_thrust_vector((-20.0, 0.0, 9.81), p)
    assert tilt_lim and not z_lim
    assert math.atan2(math.hypot(u[0], u[1]), u[2]) == pytest.approx(p.tilt_max, rel=1e-12)
    u, tilt_lim, z_lim = limit_thrust_vector((0.0, 0.0, 100.0), p)
    assert z_lim and u[2] == pytest.approx(p.thrust_max / p.m)
    u, _, z_lim = limit_thrust_vector((0.0, 0.0, -5.0), p)  # never thrust downwards
    assert z_lim and u[2] == pytest.approx(p.thrust_min / p.m)


def test_filter_derivatives_are_consistent():
    """r' is the derivative of r and r'' that of r', by finite differences over a run."""
    w, h = 20.0, 1e-4
    r, dr = 0.0, 0.0
    rs, drs, ddrs = [], [], []
    for k in range(4000):
        c = 0.3 * math.sin(3.0 * k * h) + (0.1 if k > 1000 else 0.0)
        rs.append(r)
        drs.append(dr)
        ddrs.append(w * w * (c - r) - 2.0 * w * dr)
        r, dr = filter_step(r, dr, c, w, h)
    for k in range(10, 3990, 37):
        assert (rs[k + 1] - rs[k - 1]) / (2 * h) == pytest.approx(drs[k], abs=2e-4)
        if abs(k - 1001) > 2:
            assert (drs[k + 1] - drs[k - 1]) / (2 * h) == pytest.approx(ddrs[k], abs=0.05)


def test_filter_step_is_exact_for_any_step():
    """Two half steps equal one step (exact discretisation with the input held)."""
    a = filter_step(*filter_step(0.1, -0.5, 0.3, 20.0, 0.005), 0.3, 20.0, 0.005)
    b = filter_step(0.1, -0.5, 0.3, 20.0, 0.01)
    assert a == pytest.approx(b, rel=1e-13, abs=1e-15)


def test_min_jerk_boundary_conditions_and_peaks():
    assert min_jerk(0.0)[:3] == (0.0, 0.0, 0.0) and min_jerk(1.0)[:3] == (1.0, 0.0, 0.0)
    for tau in (1e-9, 1 - 1e-9):
        s, ds, dds, _ = min_jerk(tau)
        assert abs(ds) < 1e-12 and abs(dds) < 1e-6
    taus = [i / 10000 for i in range(10001)]
    assert max(min_jerk(t)[1] for t in taus) == pytest.approx(MIN_JERK_PEAK_RATE, rel=1e-8)
    assert max(abs(min_jerk(t)[2]) for t in taus) == pytest.approx(MIN_JERK_PEAK_ACCEL, rel=1e-6)
    h = 1e-6
    for tau in (0.1, 0.37, 0.8):
        s0, s1 = min_jerk(tau - h), min_jerk(tau + h)
        mid = min_jerk(tau)
        for i in range(3):
            assert (s1[i] - s0[i]) / (2 * h) == pytest.approx(mid[i + 1], rel=1e-6)


def _check_path(path, t0, t1, n=4000):
    """Velocity and acceleration are the derivatives of the path and continuous."""
    h = 1e-6
    prev = None
    for k in range(n + 1):
        t = t0 + (t1 - t0) * k / n
        p, v, a = path(t)
        pa, va, _ = path(t - h)
        pb, vb, _ = path(t + h)
        for i in range(3):
            assert (pb[i] - pa[i]) / (2 * h) == pytest.approx(v[i], abs=1e-6)
            assert (vb[i] - va[i]) / (2 * h) == pytest.approx(a[i], abs=1e-5)
        if prev is not None:  # no jump in v or a between neighbouring samples
            dt = (t1 - t0) / n
            assert max(abs(x - y) for x, y in zip(v, prev[0])) < 5.0 * dt
            assert max(abs(x - y) for x, y in zip(a, prev[1])) < 20.0 * dt
        prev = (v, a)


def test_waypoint_path_meets_its_bounds_and_is_smooth():
    points = ((0.0, 0.0, -1.0),) + DEFAULT_WAYPOINTS
    path = WaypointPath.timed(2.0, points, v_max=1.0, a_max=1.0)
    assert path.durations == pytest.approx((3.75,) * 4)  # 15/8 * 2 m / 1 m/s
    for i, wp in enumerate(points):
        t = 2.0 + sum(path.durations[:i])
        p, v, a = path(t)
        assert p == pytest.approx(wp, abs=1e-12) and v == (0.0, 0.0, 0.0) or max(map(abs, v)) < 1e-12
    speeds = [math.hypot(*path(2.0 + 0.01 * k)[1][:2]) for k in range(1501)]
    assert max(speeds) == pytest.approx(1.0, rel=1e-4)
    _check_path(path, 1.0, 18.0)


def test_figure_eight_is_smooth_and_closes():
    f8 = FigureEight(1.0, (0.0, 0.0, -1.0), 2.0, 12.0, 1.0, 3.0)
    # each ramp covers half the phase it would at full rate: the lap lasts period + ramp
    assert f8.t_end == pytest.approx(1.0 + 12.0 + 3.0)
    p, v, a = f8(f8.t_end + 1.0)
    assert p == pytest.approx((0.0, 0.0, -1.0), abs=1e-12) and v == (0.0, 0.0, 0.0)
    s, ds, _ = f8.phase(f8.t_end)
    assert s == pytest.approx(2 * math.pi, abs=1e-12) and ds == pytest.approx(0.0, abs=1e-12)
    _check_path(f8, 0.5, 17.0)
    with pytest.raises(ValueError, match="too short"):
        FigureEight(0.0, (0.0, 0.0, -1.0), 2.0, 2.0, 1.0, 3.0)


def test_integral_is_clamped_and_frozen_while_limited():
    p = PositionParams(mission=0)
    ctrl = PositionController(p)
    far = (0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0)  # 6 m too low: the thrust saturates
    ctrl.initial(0.0, far)
    for k in range(1000):
        out = ctrl.step(k * 1e-3, 1e-3, far)
    assert out[-1] == 1.0 and ctrl.get_state()[2] == 0.0  # limited: no integration
    near = (0.0, 0.3, -1.0, 0.0, 0.0, 0.0, 0.0)
    for k in range(100_000):
        out = ctrl.step(k * 1e-3, 1e-3, near)
    assert out[-2] == 1.0  # the growing integral tilts to the limit, and there it stops
    frozen = ctrl.get_state()[1]
    assert p.ki_xy * abs(frozen) < p.a_int_max
    wide = PositionController(dataclasses.replace(p, tilt_max=1.4))  # now the clamp acts first
    wide.initial(0.0, near)
    for k in range(100_000):
        out = wide.step(k * 1e-3, 1e-3, near)
    assert out[-2] == 0.0 and p.ki_xy * abs(wide.get_state()[1]) == pytest.approx(p.a_int_max)


def test_bad_parameters_are_named():
    with pytest.raises(ParameterError, match="tilt_max"):
        PositionParams(tilt_max=2.0)
    with pytest.raises(ParameterError, match="n_waypoints"):
        PositionParams(n_waypoints=9)
    with pytest.raises(ParameterError, match="mission"):
        PositionParams(mission=5)
    assert dataclasses.replace(PositionParams(), wp8_z=-3.0).wp8_z == -3.0


def test_idc_takes_references_and_thrust_from_inputs_only_when_told():
    from quadfmu.models.controller import OUTPUT_NAMES, RobustIDC
    from quadfmu.models.params import ControllerParams

    meas = (0.01, -0.02, 0.003, 0.1, -0.2, 0.05)
    cmd = (0.05, -0.1, 0.2, 0.3, -0.4, 0.0, 1.0, -2.0, 0.0, 50.0)
    stand = RobustIDC()
    assert stand.compute(2.0, *meas) == stand.compute(2.0, *meas, *cmd)  # ignored by default
    outer = RobustIDC(ControllerParams(external_references=True))
    flight = dict(zip(OUTPUT_NAMES, outer.compute(2.0, *meas, *cmd)))
    assert (flight["phi_ref"], flight["theta_ref"], flight["psi_ref"]) == cmd[:3]
    assert (flight["phi_ref_dot"], flight["theta_ref_dot"], flight["psi_ref_dot"]) == cmd[3:6]
    assert flight["thrust"] == 50.0 and flight["e_theta"] == cmd[1] - meas[1]
    with pytest.raises(Exception, match="thrust_cmd"):
        RobustIDC(ControllerParams(external_references=True)).compute(2.0, *meas, *cmd[:9], math.nan)
