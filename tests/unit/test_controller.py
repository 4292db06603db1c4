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


@pytest.mark.parametrize(("name", "value"), [("robust_mode", 3), ("epsilon", 0.0), ("rho", -1.0),
                                             ("Omega_max", -5.0), ("theta_t1", 0.5)])
def test_bad_controller_parameters_are_refused_by_name(name, value):
    with pytest.raises(ParameterError, match=name):
        ControllerParams(**{name: value})
