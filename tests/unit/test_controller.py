"""The robust IDC law (seed eqs. 20-40): Lyapunov design, sliding surface, mixer, reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

from quadfmu.models.controller import (
    OUTPUT_NAMES,
    RobustIDC,
    allocation,
    axis_gains,
    boundary_layer_geometry,
    lyapunov_2x2,
    mix,
)
from quadfmu.models.errors import InputError, ParameterError
from quadfmu.models.params import ControllerParams, PlantParams
from quadfmu.models.plant import Quadrotor, euler_rates, euler_to_quaternion
from quadfmu.models.trajectory import CubicSegment

OUT = {name: i for i, name in enumerate(OUTPUT_NAMES)}


def error_system(kp: np.ndarray, kd: np.ndarray) -> np.ndarray:
    """A = H - B K of eqs. (28)-(29) for n axes."""
    n = len(kp)
    return np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(kp), -np.diag(kd)]])


@pytest.mark.parametrize(("kp", "kd", "t_e", "t_edot"),
                         [(49.0, 8.4, 1.0, 1.0), (4.0, 0.5, 3.0, 0.2), (900.0, 60.0, 0.1, 7.0)])
def test_closed_form_lyapunov_matches_scipy_and_has_tiny_residual(kp, kd, t_e, t_edot):
    p11, p12, p22 = lyapunov_2x2(kp, kd, t_e, t_edot)
    p = np.array([[p11, p12], [p12, p22]])
    a = error_system(np.array([kp]), np.array([kd]))
    t = np.diag([t_e, t_edot])
    residual = a.T @ p + p @ a + t
    assert np.max(np.abs(residual)) < 1e-12 * max(1.0, np.max(np.abs(t)), kp * np.max(np.abs(p)))
    # scipy's general solver is itself only accurate to ~1e-12 of ||P|| (it returns a slightly
    # asymmetric P here); the closed form is symmetric by construction
    np.testing.assert_allclose(p, solve_continuous_lyapunov(a.T, -t), rtol=1e-10,
                               atol=1e-12 * np.max(np.abs(p)))
    assert np.all(np.linalg.eigvalsh(p) > 0)  # V = x^T P x is a Lyapunov function


def test_full_six_state_design_matches_the_per_axis_blocks():
    params = ControllerParams(omega_phi=5.0, omega_theta=7.0, omega_psi=3.0, zeta_psi=0.9)
    gains = axis_gains(params)
    a = error_system(np.array([g.kp for g in gains]), np.array([g.kd for g in gains]))
    p = solve_continuous_lyapunov(a.T, -np.eye(6))
    assert np.max(np.abs(a.T @ p + p @ a + np.eye(6))) < 1e-12
    b = np.vstack([np.zeros((3, 3)), np.eye(3)])
    btp = b.T @ p  # z = B^T P x, eq. (34): rows [a_i e_i + b_i e_dot_i]
    np.testing.assert_allclose(np.diag(btp[:, :3]), [g.a for g in gains], rtol=1e-12)
    np.testing.assert_allclose(np.diag(btp[:, 3:]), [g.b for g in gains], rtol=1e-12)
    off = btp - np.hstack([np.diag(np.diag(btp[:, :3])), np.diag(np.diag(btp[:, 3:]))])
    assert np.max(np.abs(off)) < 1e-14


def test_defaults_reproduce_the_seeds_sliding_surface():
    # omega = 7 rad/s, zeta = 0.6 (K_p = 49, K_d = 8.4) and T = I give, in closed form,
    # a = 1/(2 K_p) = 1/98 and b = (a + 1/2)/K_d: the seed's 0.0102 and 0.0607 (eq. 37).
    params = ControllerParams()
    assert (params.omega_theta, params.zeta_theta, params.T_e, params.T_edot) == (7.0, 0.6, 1.0, 1.0)
    for g in axis_gains(params):
        assert g.kp == pytest.approx(49.0) and g.kd == pytest.approx(8.4)
        assert round(g.a, 4) == 0.0102 and round(g.b, 4) == 0.0607
        assert g.a == pytest.approx(1 / 98) and g.b == pytest.approx((1 / 98 + 0.5) / 8.4)
    assert params.epsilon == 0.002
    p11, p12, p22 = lyapunov_2x2(49.0, 8.4, 1.0, 1.0)
    pm = np.array([[p11, p12], [p12, p22]])
    a = error_system(np.array([49.0]), np.array([8.4]))
    assert np.max(np.abs(a.T @ pm + pm @ a + np.eye(2))) < 1e-12
    coeffs = RobustIDC(params).sliding_coefficients()
    assert set(coeffs) == {"a_phi", "a_theta", "a_psi", "b_phi", "b_theta", "b_psi"}


def test_boundary_layer_geometry_eq_39():
    eps_t, slope, width = boundary_layer_geometry(0.0102, 0.0607, 0.002)
    assert eps_t == pytest.approx(0.002 / 0.0607)
    assert slope == pytest.approx(-0.0102 / 0.0607)
    assert width == pytest.approx(eps_t / slope)


def test_mixer_is_the_exact_inverse_of_the_allocation():
    rng = np.random.default_rng(7)
    d, b, k = 0.38, 8.8e-5, 3.24e-6
    for _ in range(200):
        omegas = tuple(rng.uniform(100.0, 550.0, 4))
        wrench = allocation(omegas, d, b, k)
        back = mix(*wrench, d, b, k, 0.0, 600.0)
        np.testing.assert_allclose(back[:4], omegas, rtol=1e-12)
        assert back[4] == 0


def test_mixer_saturates_at_documented_limits_and_counts_it():
    d, b, k = 0.38, 8.8e-5, 3.24e-6
    out = mix(44.0, 0.0, 20.0, 0.0, d, b, k, 50.0, 600.0)  # a huge pitch torque
    assert out[0] == 600.0 and out[2] == 50.0 and out[4] == 2


def test_cubic_reference_has_zero_end_rates_and_consistent_derivatives():
    seg = CubicSegment(1.0, 4.0, 0.0, 0.5)
    assert seg(0.0) == (0.0, 0.0, 0.0) and seg(5.0) == (0.5, 0.0, 0.0)
    assert seg(2.5)[0] == pytest.approx(0.25)
    assert seg(1.0 + 1e-9)[1] == pytest.approx(0.0, abs=1e-9)
    assert seg(4.0 - 1e-9)[1] == pytest.approx(0.0, abs=1e-9)
    for t in np.linspace(1.1, 3.9, 15):
        hstep = 1e-6
        num_rate = (seg(t + hstep)[0] - seg(t - hstep)[0]) / (2 * hstep)
        num_acc = (seg(t + hstep)[1] - seg(t - hstep)[1]) / (2 * hstep)
        assert seg(t)[1] == pytest.approx(num_rate, rel=1e-6, abs=1e-9)
        assert seg(t)[2] == pytest.approx(num_acc, rel=1e-6, abs=1e-7)


def outputs(params: ControllerParams, t: float, meas: tuple[float, ...]) -> dict[str, float]:
    return dict(zip(OUTPUT_NAMES, RobustIDC(params).compute(t, *meas)))


def test_law_without_robust_term_is_inertia_times_pd_plus_feedforward():
    params = ControllerParams(robust_mode=0)
    meas = (0.01, 0.2, -0.02, 0.05, 0.1, -0.03)
    t = 2.0
    y = outputs(params, t, meas)
    ref = CubicSegment(1.0, 4.0, 0.0, 0.5)(t)
    e, de = ref[0] - 0.2, ref[1] - 0.1
    assert y["e_theta"] == pytest.approx(e) and y["e_theta_dot"] == pytest.approx(de)
    assert y["tau_theta"] == pytest.approx(0.177 * (ref[2] + 8.4 * de + 49.0 * e), rel=1e-12)
    assert y["tau_phi"] == pytest.approx(0.177 * (8.4 * -0.05 + 49.0 * -0.01), rel=1e-12)
    assert y["u_theta"] == 0.0
    # the commanded wrench is what the rotors deliver (no saturation here)
    wrench = allocation((y["Omega1"], y["Omega2"], y["Omega3"], y["Omega4"]), 0.38, 8.8e-5, 3.24e-6)
    assert wrench == pytest.approx((y["thrust"], y["tau_phi"], y["tau_theta"], y["tau_psi"]), rel=1e-9)
    assert y["thrust"] == pytest.approx(4.493 * 9.81)


def test_switching_law_has_magnitude_rho_and_boundary_layer_is_linear_inside():
    far = (0.0, 0.3, 0.0, 0.0, 0.0, 0.0)  # ||z|| well outside epsilon at t = 0
    near = (0.0, 1e-3, 0.0, 0.0, 0.0, 0.0)
    for mode in (1, 2):
        y = outputs(ControllerParams(robust_mode=mode, rho=5.0), 0.0, far)
        assert math.hypot(y["u_phi"], y["u_theta"], y["u_psi"]) == pytest.approx(5.0)
    y1 = outputs(ControllerParams(robust_mode=1, rho=5.0), 0.0, near)
    y2 = outputs(ControllerParams(robust_mode=2, rho=5.0), 0.0, near)
    assert abs(y1["u_theta"]) == pytest.approx(5.0)
    assert y2["z_norm"] < 0.002
    assert y2["u_theta"] == pytest.approx(5.0 / 0.002 * y2["z_theta"])
    assert y2["z_theta"] == pytest.approx(-(1 / 98) * 1e-3)


def test_exact_compensation_linearises_the_plant_exactly():
    # With exact compensation, the controller's model equal to the plant's, and no drag,
    # gyroscopic or wind torque, the Euler accelerations of the plant equal v (eq. 25, w = 0).
    plant = Quadrotor(PlantParams(Jp=0.0, Kmx=0.0, Kmy=0.0, Kmz=0.0))
    ctrl = RobustIDC(ControllerParams(exact_compensation=True, robust_mode=0))
    t = 2.0
    refs = [(0.0, 0.0, 0.0), CubicSegment(1.0, 4.0, 0.0, 0.5)(t), (0.0, 0.0, 0.0)]
    angles = (0.02, refs[1][0] - 0.01, -0.015)   # large attitude, small errors: no saturation
    rates = (0.3, refs[1][1] + 0.05, -0.4)
    y = dict(zip(OUTPUT_NAMES, ctrl.compute(t, *angles, *rates)))
    assert y["n_saturated"] == 0.0
    v = np.array([r[2] + 8.4 * (r[1] - dr) + 49.0 * (r[0] - a)
                  for r, a, dr in zip(refs, angles, rates)])
    sf, cf = math.sin(angles[0]), math.cos(angles[0])
    st, ct = math.sin(angles[1]), math.cos(angles[1])
    pqr = (rates[0] - st * rates[2], cf * rates[1] + sf * ct * rates[2],
           -sf * rates[1] + cf * ct * rates[2])  # omega = T_omega Theta_dot
    assert euler_rates(angles[0], angles[1], *pqr) == pytest.approx(rates, abs=1e-14)
    state = np.array((0.0,) * 6 + euler_to_quaternion(*angles) + pqr)
    inputs = (y["Omega1"], y["Omega2"], y["Omega3"], y["Omega4"]) + (0.0,) * 6
    flow = np.array(plant.derivatives(tuple(state), inputs))

    def euler_rate_at(s: np.ndarray) -> np.ndarray:
        plant.set_state(tuple(s))
        return np.array(plant.outputs()[3:6])

    dt = 1e-6  # Theta_ddot by a central difference of Theta_dot along the plant's flow
    theta_ddot = (euler_rate_at(state + dt * flow) - euler_rate_at(state - dt * flow)) / (2 * dt)
    np.testing.assert_allclose(theta_ddot, v, rtol=1e-6, atol=1e-6)
    # and the seed's simplified compensation (eq. 40) does not
    simple = dict(zip(OUTPUT_NAMES, RobustIDC(ControllerParams(robust_mode=0)).compute(
        t, *angles, *rates)))
    assert abs(simple["tau_psi"] - y["tau_psi"]) > 1e-3


def test_non_finite_measurement_is_refused_by_name():
    with pytest.raises(InputError, match="theta_dot"):
        RobustIDC().compute(0.0, 0.0, 0.0, 0.0, 0.0, math.nan, 0.0)


@pytest.mark.parametrize(("name", "value"), [("robust_mode", 4), ("epsilon", 0.0), ("rho", -1.0),
                                             ("Omega_max", -5.0), ("theta_t1", 0.5)])
def test_bad_controller_parameters_are_refused_by_name(name, value):
    with pytest.raises(ParameterError, match=name):
        ControllerParams(**{name: value})


def _measurements(rng: np.random.Generator) -> tuple[float, ...]:
    return tuple(float(v) for v in rng.normal(0.0, [0.01, 0.02, 0.01, 0.05, 0.05, 0.05]))


@pytest.mark.parametrize("eps", [0.002, 0.01])
def test_per_axis_layers_with_equal_values_are_the_single_epsilon_bit_for_bit(eps):
    single = RobustIDC(ControllerParams(epsilon=eps))
    per_axis = RobustIDC(ControllerParams(epsilon=0.5, epsilon_phi=eps, epsilon_theta=eps,
                                          epsilon_psi=eps))
    assert per_axis._per_axis and not single._per_axis  # the two code paths
    rng = np.random.default_rng(3)
    inside = outside = 0
    for k in range(2000):
        y = tuple((0.001, 1.0, 10.0)[k % 3] * v for v in _measurements(rng))
        t = 5.0 + k * 1e-3  # the references are constant: z is the measurements' alone
        y = (y[0], y[1] + 0.5, *y[2:])
        a, b = single.compute(t, *y), per_axis.compute(t, *y)
        assert a == b
        inside += a[OUT["z_norm"]] < eps
        outside += a[OUT["z_norm"]] >= eps
    assert inside > 100 and outside > 100


def test_per_axis_layers_scale_each_axis_by_its_own_epsilon():
    p = ControllerParams(epsilon_phi=0.002, epsilon_theta=0.002, epsilon_psi=0.05)
    y = dict(zip(OUTPUT_NAMES, RobustIDC(p).compute(0.0, 1e-5, 1e-5, 1e-5, 0.0, 0.0, 0.0)))
    assert y["z_norm"] < 0.002
    assert y["u_theta"] == pytest.approx(20.0 / 0.002 * y["z_theta"])
    assert y["u_psi"] == pytest.approx(20.0 / 0.05 * y["z_psi"])


def test_observer_gains_put_both_poles_at_exp_minus_bandwidth_h():
    from quadfmu.models.controller import observer_gains
    for bandwidth, h in ((15.0, 1e-3), (200.0, 2e-3), (3.0, 0.01)):
        l1, l2 = observer_gains(bandwidth, h)
        a = np.array([[1.0, h], [0.0, 1.0]])
        lc = np.array([[l1, 0.0], [l2, 0.0]])
        z = np.linalg.eigvals((np.eye(2) - lc) @ a)
        np.testing.assert_allclose(z, [math.exp(-bandwidth * h)] * 2, rtol=0, atol=1e-6)


def test_observer_converges_to_a_constant_disturbance_through_the_lag_and_delay():
    from quadfmu.models.controller import RateObserver
    h, tau, delay, d = 1e-3, 0.05, 2, 0.565  # the stand's 0.1 N.m pitch step on I_y = 0.177
    obs = RateObserver(15.0, tau, delay)
    rate, applied, history = 0.0, 0.0, [0.0] * (delay + 1)
    decay = math.exp(-h / tau)
    for k in range(3000):
        c = 0.3 * math.sin(2.0 * k * h)  # a commanded acceleration the observer is told of
        w_now, _, _, d1, _, _ = obs.update(k * h, (history[0], 0.0, 0.0))
        obs.command((c, 0.0, 0.0))
        # the plant: rate' = lag(c) + d, exact over the step (the lag's mean over the step)
        mean_applied = c + (applied - c) * tau / h * (1.0 - decay)
        rate += h * (mean_applied + d)
        applied = c + (applied - c) * decay
        history = history[1:] + [rate]
    assert d1 == pytest.approx(d, rel=1e-6)
    # the rate predicted over the delay is the plant's rate now, not the measured one
    assert w_now == pytest.approx(history[-2], rel=1e-6)
    assert abs(history[0] - history[-2]) > 1e-4


def test_observer_law_repeats_a_sample_at_the_same_time_and_round_trips_its_state():
    import json
    p = ControllerParams(robust_mode=3, epsilon_phi=0.02, epsilon_theta=0.02, epsilon_psi=0.5)
    a, b, c = RobustIDC(p), RobustIDC(p), RobustIDC(p)
    rng = np.random.default_rng(5)
    ys = [_measurements(rng) for _ in range(400)]
    a.compute(0.0, *(0.0,) * 6)  # initialization with other inputs, then the first step
    first = a.compute(0.0, *ys[0])
    assert first == b.compute(0.0, *ys[0])
    for k in range(1, 200):
        assert a.compute(k * 1e-3, *ys[k]) == b.compute(k * 1e-3, *ys[k])
    c.set_state(json.loads(json.dumps(a.get_state())))
    for k in range(200, 400):
        y = a.compute(k * 1e-3, *ys[k])
        assert y == c.compute(k * 1e-3, *ys[k])
    assert y != RobustIDC(ControllerParams()).compute(399e-3, *ys[399])


def test_observer_law_removes_the_steady_error_of_a_constant_disturbance():
    # pitch only, I_y theta'' = tau + I_y d, held at its final reference 0.5 rad (t > 4 s)
    h, d = 1e-3, 2.0
    errors = {}
    for mode in (2, 3):
        ctrl = RobustIDC(ControllerParams(robust_mode=mode, observer_delay_steps=0, observer_tau_m=0.0,
                                          epsilon_theta=0.02 if mode == 3 else 0.0))
        theta, rate = 0.5, 0.0
        for k in range(40000):  # mode 2's slow pole is P/D = 151/615 1/s
            y = dict(zip(OUTPUT_NAMES, ctrl.compute(5.0 + k * h, 0.0, theta, 0.0, 0.0, rate, 0.0)))
            acc = y["tau_theta"] / 0.177 + d
            theta, rate = theta + h * rate + 0.5 * h * h * acc, rate + h * acc
        errors[mode] = 0.5 - theta
    assert errors[2] == pytest.approx(-d / (49.0 + 20.0 / 0.002 / 98.0), rel=0.02)  # K_p + rho a / eps
    assert abs(errors[3]) < 1e-6
