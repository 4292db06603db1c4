"""Analytic checks of the plant model (seed eqs. 1-19) and its RK4 integration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadfmu.models.errors import InputError, ParameterError
from quadfmu.models.params import PlantParams
from quadfmu.models.plant import (
    INPUT_NAMES,
    Quadrotor,
    euler_rates,
    euler_to_quaternion,
    quaternion_to_euler,
    quaternion_to_matrix,
)

ZERO_WIND = (0.0,) * 6


def run(plant: Quadrotor, inputs: tuple[float, ...], t_end: float, h: float = 1e-3):
    n = round(t_end / h)
    out = [plant.outputs()]
    for _ in range(n):
        plant.step(h, inputs)
        out.append(plant.outputs())
    return np.array(out)


def hover_speed(p: PlantParams) -> float:
    return math.sqrt(p.m * p.g / (4.0 * p.b))


def test_hover_equilibrium_holds_in_free_flight():
    p = PlantParams(on_stand=False, Kdx=0.3, Kdy=0.3, Kdz=0.3)
    w = hover_speed(p)
    out = run(Quadrotor(p), (w, w, w, w) + ZERO_WIND, 10.0)
    z = out[:, 11]
    assert np.max(np.abs(z - z[0])) < 1e-9
    assert np.max(np.abs(out[:, :9])) < 1e-12  # no rotation at all


def test_free_fall_matches_g_t_squared_over_two():
    p = PlantParams(on_stand=False)
    out = run(Quadrotor(p), (0.0,) * 10, 3.0)
    t = np.arange(len(out)) * 1e-3
    np.testing.assert_allclose(out[:, 11], 0.5 * p.g * t**2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out[:, 14], p.g * t, rtol=0, atol=1e-9)


def angular_momentum_and_energy(plant: Quadrotor) -> tuple[np.ndarray, float]:
    s = plant.get_state()
    rot = np.array(quaternion_to_matrix(*s[6:10]))
    inertia = np.diag([plant.params.Ix, plant.params.Iy, plant.params.Iz])
    omega = np.array(s[10:13])
    return rot @ inertia @ omega, 0.5 * omega @ inertia @ omega


@pytest.mark.parametrize("iy", [0.177, 0.25])  # Table 1 (symmetric top) and a fully asymmetric body
def test_torque_free_spin_conserves_momentum_and_energy(iy):
    p = PlantParams(Jp=0.0, Kmx=0.0, Kmy=0.0, Kmz=0.0, Iy=iy, p0=0.8, q0=-0.6, r0=1.5,
                    phi0=0.1, theta0=0.2, psi0=0.3)
    plant = Quadrotor(p)
    l0, e0 = angular_momentum_and_energy(plant)
    angles = []
    for _ in range(10_000):
        plant.step(1e-3, (0.0,) * 10)
        angles.append(plant.outputs()[:3])
    l1, e1 = angular_momentum_and_energy(plant)
    assert np.linalg.norm(l1 - l0) / np.linalg.norm(l0) < 1e-9
    assert abs(e1 - e0) / e0 < 1e-9
    spread = np.ptp(np.unwrap(np.array(angles), axis=0), axis=0)
    assert np.all(spread > 0.5), f"every Euler angle must move, ranges {spread}"


def test_attitude_integration_passes_through_theta_90_degrees():
    # A pure pitch rotation at 1 rad/s passes theta = 90 deg at t = pi/2: the quaternion
    # does not care, the Euler output folds back as it must, and nothing becomes NaN.
    p = PlantParams(Jp=0.0, Kmx=0.0, Kmy=0.0, Kmz=0.0, q0=1.0)
    out = run(Quadrotor(p), (0.0,) * 10, 3.0)
    assert np.all(np.isfinite(out))
    theta = out[:, 1]
    assert theta.max() == pytest.approx(math.pi / 2, abs=1e-3)
    t_peak = np.argmax(theta) * 1e-3
    assert t_peak == pytest.approx(math.pi / 2, abs=2e-3)
    # after the pass, pitch decreases again and roll/yaw have flipped by pi
    assert theta[-1] == pytest.approx(math.pi - 3.0, abs=1e-9)
    assert abs(abs(out[-1, 0]) - math.pi) < 1e-9 and abs(abs(out[-1, 2]) - math.pi) < 1e-9
    # with rotational drag on, the run near gimbal lock still stays finite
    p_drag = PlantParams(q0=1.0, Kmx=0.35, Kmy=0.35, Kmz=0.35)
    assert np.all(np.isfinite(run(Quadrotor(p_drag), (0.0,) * 10, 3.0)))


def final_state(h: float, t_end: float = 1.0) -> np.ndarray:
    p = PlantParams(on_stand=False, max_step=h, p0=2.0, q0=-1.0, r0=3.0, Kdx=0.5, Kdy=0.5,
                    Kdz=0.5, vx0=2.0)
    plant = Quadrotor(p)
    inputs = (400.0, 300.0, 380.0, 320.0, 1.0, -2.0, 0.5, 0.05, -0.02, 0.01)
    for _ in range(round(t_end / 0.04)):
        plant.step(0.04, inputs)  # internal substeps of at most h each
    return np.array(plant.get_state())


def test_rk4_error_falls_about_sixteen_fold_when_the_step_halves():
    reference = final_state(0.04 / 64)
    err_h = np.linalg.norm(final_state(0.04) - reference)
    err_h2 = np.linalg.norm(final_state(0.02) - reference)
    ratio = err_h / err_h2
    assert 13.0 < ratio < 19.0, ratio


def test_internal_step_divides_the_communication_step():
    # 5 ms communication steps with max_step 1 ms equal five 1 ms steps
    a, b = Quadrotor(PlantParams(p0=0.3)), Quadrotor(PlantParams(p0=0.3))
    u = (360.0, 350.0, 340.0, 355.0) + ZERO_WIND
    a.step(5e-3, u)
    for _ in range(5):
        b.step(1e-3, u)
    np.testing.assert_allclose(a.get_state(), b.get_state(), rtol=0, atol=1e-15)


def rates_after(inputs: tuple[float, ...], **kw) -> np.ndarray:
    plant = Quadrotor(PlantParams(**kw))
    plant.step(1e-2, inputs)
    return np.array(plant.outputs())


@pytest.mark.parametrize(
    ("rotor", "index", "sign", "yaw_sign", "what"),
    [(0, 1, +1, +1, "Omega1 (front) up pitches the nose up"),
     (2, 1, -1, +1, "Omega3 (rear) up pitches the nose down"),
     (1, 0, +1, -1, "Omega2 (left) up rolls right wing down"),
     (3, 0, -1, -1, "Omega4 (right) up rolls left wing down")])
def test_rotor_torque_signs_match_the_contract(rotor, index, sign, yaw_sign, what):
    base = [354.0] * 4
    base[rotor] = 400.0
    out = rates_after(tuple(base) + ZERO_WIND, Jp=0.0)
    assert sign * out[index] > 1e-6, what
    other = 1 - index  # the other tilt axis: untouched but for a tiny kinematic coupling
    assert abs(out[other]) < 1e-3 * abs(out[index]), what
    assert yaw_sign * out[2] > 0.0, "rotors 1, 3 counter-clockwise, 2, 4 clockwise"


def test_yaw_torque_sign_counter_clockwise_rotors_yaw_right():
    # rotors 1 and 3 spin counter-clockwise seen from above: their reaction yaws the body
    # clockwise seen from above, which is positive psi in NED (z down).
    out = rates_after((400.0, 354.0, 400.0, 354.0) + ZERO_WIND, Jp=0.0)
    assert out[2] > 1e-7 and abs(out[0]) < 1e-12 and abs(out[1]) < 1e-12


def test_gyroscopic_torque_is_jp_omega_r_times_q_minus_p_zero():
    p = PlantParams(Kmx=0.0, Kmy=0.0, Kmz=0.0)
    plant = Quadrotor(p)
    omegas = (500.0, 300.0, 500.0, 300.0)  # Omega_r = 400 rad/s
    state = plant.get_state()
    pqr = (0.2, 0.3, 0.0)
    d = plant.derivatives(state[:10] + pqr, omegas + ZERO_WIND)
    omega_r = 400.0
    yaw = p.k * (2 * 500.0**2 - 2 * 300.0**2)
    assert d[10] == pytest.approx((p.Jp * omega_r * 0.3 - (p.Iz - p.Iy) * 0.3 * 0.0) / p.Ix, rel=1e-12)
    assert d[11] == pytest.approx((-p.Jp * omega_r * 0.2) / p.Iy, rel=1e-12)
    assert d[12] == pytest.approx((yaw - (p.Iy - p.Ix) * 0.2 * 0.3) / p.Iz, rel=1e-12)


def test_wind_torque_and_wind_velocity_enter_with_the_contract_signs():
    out = rates_after((354.0,) * 4 + (0.0, 0.0, 0.0, 0.01, 0.0, 0.0), Jp=0.0)
    assert out[0] > 0  # +tau_wind_x rolls right
    p = PlantParams(on_stand=False, Kdx=0.5, Kdy=0.5, Kdz=0.5)
    w = hover_speed(p)
    plant = Quadrotor(p)
    plant.step(0.1, (w, w, w, w, 2.0, -1.0, 0.0, 0.0, 0.0, 0.0))
    vx, vy = plant.outputs()[12:14]
    assert vx > 0 and vy < 0  # the wind drags the vehicle along with it


def test_translational_and_rotational_drag_only_remove_energy():
    p = PlantParams(on_stand=False, Kdx=0.4, Kdy=0.6, Kdz=0.8, Jp=0.0, vx0=3.0, vy0=-2.0,
                    vz0=1.0, p0=1.0, q0=-0.5, r0=0.7, g=1e-12)
    plant = Quadrotor(p)
    inertia = np.diag([p.Ix, p.Iy, p.Iz])
    energies = []
    for _ in range(2000):
        plant.step(1e-3, (0.0,) * 10)
        s = np.array(plant.get_state())
        energies.append(0.5 * p.m * s[3:6] @ s[3:6] + 0.5 * s[10:13] @ inertia @ s[10:13])
    assert np.all(np.diff(energies) < 0.0)
    # with no thrust the translation is decoupled: v(t) = v0 exp(-K_D t / m) per axis
    v = np.array(plant.get_state()[3:6])
    expected = np.array([3.0, -2.0, 1.0]) * np.exp(-np.array([0.4, 0.6, 0.8]) * 2.0 / p.m)
    np.testing.assert_allclose(v, expected, rtol=1e-10)


def test_outputs_follow_the_contract():
    p = PlantParams(phi0=0.1, theta0=-0.2, psi0=0.3, p0=0.4, q0=0.5, r0=-0.6)
    out = Quadrotor(p).outputs()
    assert out[:3] == pytest.approx((0.1, -0.2, 0.3), abs=1e-12)
    assert out[3:6] == pytest.approx(euler_rates(0.1, -0.2, 0.4, 0.5, -0.6), abs=1e-12)
    assert out[6:9] == pytest.approx((0.4, 0.5, -0.6), abs=1e-15)


def test_quaternion_and_matrix_match_seed_eq_1():
    phi, theta, psi = 0.3, -0.4, 1.2
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))
    eq1 = np.array([[cp * ct, cp * st * sf - cf * sp, cp * cf * st + sp * sf],
                    [ct * sp, cp * cf + sp * st * sf, cf * sp * st - cp * sf],
                    [-st, ct * sf, ct * cf]])
    q = euler_to_quaternion(phi, theta, psi)
    np.testing.assert_allclose(quaternion_to_matrix(*q), eq1, atol=1e-15)
    assert quaternion_to_euler(*q) == pytest.approx((phi, theta, psi), abs=1e-14)


def test_inlined_step_equals_rk4_over_the_readable_derivatives():
    p = PlantParams(on_stand=False, Kdx=0.2, Kdy=0.3, Kdz=0.4, p0=0.5, q0=-0.4, r0=0.3,
                    phi0=0.2, theta0=0.3, vx0=1.0)
    plant = Quadrotor(p)
    u = (380.0, 340.0, 360.0, 350.0, 1.0, 2.0, -0.5, 0.01, -0.02, 0.03)
    y = np.array(plant.get_state())
    h = 1e-3
    f = plant.derivatives
    k1 = np.array(f(y, u))
    k2 = np.array(f(y + h / 2 * k1, u))
    k3 = np.array(f(y + h / 2 * k2, u))
    k4 = np.array(f(y + h * k3, u))
    expected = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    expected[6:10] /= np.linalg.norm(expected[6:10])
    plant.step(h, u)
    np.testing.assert_allclose(plant.get_state(), expected, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("index", range(10))
def test_non_finite_input_is_refused_by_name(index):
    plant = Quadrotor()
    before = plant.get_state()
    u = [354.0] * 4 + [0.0] * 6
    u[index] = math.nan
    with pytest.raises(InputError, match=INPUT_NAMES[index]):
        plant.step(1e-3, tuple(u))
    assert plant.get_state() == before


def test_negative_rotor_speed_is_refused():
    with pytest.raises(InputError, match="Omega3"):
        Quadrotor().step(1e-3, (1.0, 1.0, -1.0, 1.0) + ZERO_WIND)


@pytest.mark.parametrize(("name", "value"), [("m", -1.0), ("Iy", 0.0), ("Kmx", -0.1),
                                             ("b", math.inf), ("max_step", 0.0)])
def test_bad_parameters_are_refused_by_name(name, value):
    with pytest.raises(ParameterError, match=name):
        PlantParams(**{name: value})


def test_state_round_trip_and_reset():
    plant = Quadrotor(PlantParams(p0=0.3))
    u = (360.0, 350.0, 340.0, 355.0) + ZERO_WIND
    plant.step(0.01, u)
    saved = plant.get_state()
    plant.step(0.01, u)
    later = plant.get_state()
    plant.set_state(saved)
    plant.step(0.01, u)
    assert plant.get_state() == later
    plant.reset()
    assert plant.get_state() == Quadrotor(PlantParams(p0=0.3)).get_state()
