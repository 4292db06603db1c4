"""6-DOF quadrotor rigid-body model (seed eqs. 1-19), integrated with fixed-step RK4.

State (13 floats): position ``x, y, z`` and velocity ``vx, vy, vz`` of the centre of mass in
NED (frame E), the unit quaternion ``qw, qx, qy, qz`` that rotates body vectors into NED
(Hamilton convention, ZYX Euler angles phi, theta, psi give q = q_z(psi) q_y(theta) q_x(phi),
the same rotation as the seed's eq. 1), and the body rates ``p, q, r``.

The attitude is integrated as a quaternion, not as Euler angles, so the integration does not
break down at theta = +-90 deg; Euler angles and their rates are outputs only.

Equations, with the sign slips of the seed mended (see the signal contract):

* translation, eq. (15): m dv/dt = R F_T + [0, 0, m g] + K_D (W - v),
  F_T = [0, 0, -b sum Omega_i^2];
* rotation, eq. (4): I domega/dt + omega x (I omega) = tau_P + tau_Gy + tau_D + tau_W, with
  the rotor torques of eq. (16), the gyroscopic torque of eq. (17)
  tau_Gy = J_p Omega_r [q, -p, 0], Omega_r = Omega_1 - Omega_2 + Omega_3 - Omega_4, the
  rotational drag tau_D = -K_m Theta_dot (the seed prints it without the minus sign), and the
  wind torque input;
* kinematics: dq/dt = q (x) [0, omega] / 2, dx/dt = v.

Inputs are held constant over a communication step, which is split into equal RK4 substeps
no longer than ``max_step``. On the stand (``on_stand``) the centre of mass stays where it is.

Euler rates need 1/cos(theta): at exactly theta = +-90 deg (gimbal lock) they are undefined,
and cos(theta) is floored at :data:`COS_THETA_FLOOR` in magnitude, so the outputs (and the
drag torque, which the contract defines on the Euler rates) stay finite there.
"""

from __future__ import annotations

import math

from .actuators import EXTRA_STATE_NAMES, active, initial_extra
from .actuators import constants as motor_constants
from .actuators import step as motors_step
from .errors import InputError, SimulationError
from .params import PlantParams

INPUT_NAMES = ("Omega1", "Omega2", "Omega3", "Omega4", "wind_x", "wind_y", "wind_z",
               "tau_wind_x", "tau_wind_y", "tau_wind_z")
"""The plant's inputs, in the order :meth:`Quadrotor.step` takes them."""

OUTPUT_NAMES = ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot", "p", "q", "r",
                "x", "y", "z", "vx", "vy", "vz")
"""The plant's outputs, in the order :meth:`Quadrotor.outputs` returns them."""

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "p", "q", "r")
"""The integrator state, in the order :meth:`Quadrotor.get_state` returns it."""

COS_THETA_FLOOR = 1e-9
"""Smallest |cos(theta)| used to form Euler rates (see the module docstring)."""

_sqrt, _isfinite = math.sqrt, math.isfinite
_atan2, _asin, _sin, _cos = math.atan2, math.asin, math.sin, math.cos
_INF = math.inf


def euler_to_quaternion(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of the ZYX Euler angles (rad): q_z(psi) q_y(theta) q_x(phi)."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


def quaternion_to_matrix(qw: float, qx: float, qy: float, qz: float) -> tuple[tuple[float, ...], ...]:
    """Rotation matrix body -> NED of a unit quaternion, rows of the seed's eq. (1)."""
    return ((1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)),
            (2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)),
            (2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)))


def quaternion_to_euler(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float]:
    """ZYX Euler angles (phi, theta, psi) in rad of a unit quaternion."""
    r31 = 2 * (qx * qz - qw * qy)
    r32 = 2 * (qy * qz + qw * qx)
    r33 = 1 - 2 * (qx * qx + qy * qy)
    r21 = 2 * (qx * qy + qw * qz)
    r11 = 1 - 2 * (qy * qy + qz * qz)
    return (math.atan2(r32, r33), -math.asin(max(-1.0, min(1.0, r31))), math.atan2(r21, r11))


def euler_rates(phi: float, theta: float, p: float, q: float, r: float) -> tuple[float, float, float]:
    """Theta_dot = T_theta omega (seed eqs. 7-8), with |cos(theta)| floored."""
    sf, cf = math.sin(phi), math.cos(phi)
    ct = math.cos(theta)
    if abs(ct) < COS_THETA_FLOOR:
        ct = math.copysign(COS_THETA_FLOOR, ct)
    st = math.sin(theta)
    w = sf * q + cf * r
    return p + w * st / ct, cf * q - sf * r, w / ct


class Quadrotor:
    """The plant: parameters fixed at construction, state advanced by :meth:`step`."""

    def __init__(self, params: PlantParams | None = None) -> None:
        self.params = params if params is not None else PlantParams()
        self.reset()

    def reset(self) -> None:
        """Back to the initial conditions of the parameters."""
        p = self.params
        qw, qx, qy, qz = euler_to_quaternion(p.phi0, p.theta0, p.psi0)
        self._state = [p.x0, p.y0, p.z0, p.vx0, p.vy0, p.vz0, qw, qx, qy, qz, p.p0, p.q0, p.r0]
        if p.on_stand:
            self._state[3:6] = [0.0, 0.0, 0.0]
        self._substeps_for: dict[float, tuple[int, float]] = {}
        self._constants = _rk4_constants(p)
        # motors, faults, body-rate drag: None (the default) keeps the plain RK4 below
        self._extra = initial_extra(p) if active(p) else None
        self._motor_constants = motor_constants(p) if self._extra is not None else None

    def get_state(self) -> tuple[float, ...]:
        """The complete integrator state (see :data:`STATE_NAMES`; with motors or faults on,
        followed by :data:`quadfmu.models.actuators.EXTRA_STATE_NAMES`)."""
        if self._extra is not None:
            return tuple(self._state) + tuple(self._extra)
        return tuple(self._state)

    def set_state(self, state: tuple[float, ...] | list[float]) -> None:
        """Restore a state returned by :meth:`get_state` (a state without the motors' part
        leaves the motors where they are)."""
        n = len(STATE_NAMES)
        if len(state) not in (n, n + len(EXTRA_STATE_NAMES)):
            raise InputError(f"plant state needs {len(STATE_NAMES)} values, got {len(state)}")
        self._state = [float(v) for v in state[:n]]
        if len(state) > n and self._extra is not None:
            self._extra = [float(v) for v in state[n:]]

    def outputs(self) -> tuple[float, ...]:
        """The outputs of :data:`OUTPUT_NAMES` at the current state."""
        x, y, z, vx, vy, vz, qw, qx, qy, qz, p, q, r = self._state
        # quaternion_to_euler and euler_rates written out (the same operations, in order; the
        # float constants give the same values as the ints there, on the interpreter's float
        # path, and the clamp is max(-1.0, min(1.0, r31)) without the two calls)
        r31 = 2.0 * (qx * qz - qw * qy)
        r32 = 2.0 * (qy * qz + qw * qx)
        r33 = 1.0 - 2.0 * (qx * qx + qy * qy)
        r21 = 2.0 * (qx * qy + qw * qz)
        r11 = 1.0 - 2.0 * (qy * qy + qz * qz)
        phi = _atan2(r32, r33)
        clamped = r31 if r31 < 1.0 else 1.0
        theta = -_asin(clamped if clamped > -1.0 else -1.0)
        psi = _atan2(r21, r11)
        sf, cf = _sin(phi), _cos(phi)
        ct = _cos(theta)
        if -COS_THETA_FLOOR < ct < COS_THETA_FLOOR:  # abs(ct) < COS_THETA_FLOOR
            ct = math.copysign(COS_THETA_FLOOR, ct)
        st = _sin(theta)
        w = sf * q + cf * r
        return (phi, theta, psi, p + w * st / ct, cf * q - sf * r, w / ct, p, q, r, x, y, z,
                vx, vy, vz)

    def derivatives(self, state: tuple[float, ...] | list[float],
                    inputs: tuple[float, ...] | list[float]) -> tuple[float, ...]:
        """d(state)/dt for a state and the inputs of :data:`INPUT_NAMES` (no checks).

        This is the readable form of the right-hand side that :meth:`step` inlines."""
        pr = self.params
        o1, o2, o3, o4, wx, wy, wz, twx, twy, twz = inputs
        x, y, z, vx, vy, vz, qw, qx, qy, qz, p, q, r = state
        s1, s2, s3, s4 = o1 * o1, o2 * o2, o3 * o3, o4 * o4
        thrust = pr.b * (s1 + s2 + s3 + s4)
        omega_r = o1 - o2 + o3 - o4
        rot = quaternion_to_matrix(qw, qx, qy, qz)
        phi, theta, _ = quaternion_to_euler(qw, qx, qy, qz)
        phi_dot, theta_dot, psi_dot = euler_rates(phi, theta, p, q, r)
        tau_x = pr.d * pr.b * (s2 - s4) + pr.Jp * omega_r * q - pr.Kmx * phi_dot + twx
        tau_y = pr.d * pr.b * (s1 - s3) - pr.Jp * omega_r * p - pr.Kmy * theta_dot + twy
        tau_z = pr.k * (s1 + s3 - s2 - s4) - pr.Kmz * psi_dot + twz
        dp = (tau_x - (pr.Iz - pr.Iy) * q * r) / pr.Ix
        dq = (tau_y - (pr.Ix - pr.Iz) * p * r) / pr.Iy
        dr = (tau_z - (pr.Iy - pr.Ix) * p * q) / pr.Iz
        dqw = 0.5 * (-qx * p - qy * q - qz * r)
        dqx = 0.5 * (qw * p + qy * r - qz * q)
        dqy = 0.5 * (qw * q - qx * r + qz * p)
        dqz = 0.5 * (qw * r + qx * q - qy * p)
        if pr.on_stand:
            return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, dqw, dqx, dqy, dqz, dp, dq, dr)
        ax = (-thrust * rot[0][2] + pr.Kdx * (wx - vx)) / pr.m
        ay = (-thrust * rot[1][2] + pr.Kdy * (wy - vy)) / pr.m
        az = (-thrust * rot[2][2] + pr.Kdz * (wz - vz)) / pr.m + pr.g
        return (vx, vy, vz, ax, ay, az, dqw, dqx, dqy, dqz, dp, dq, dr)

    def step(self, h: float, inputs: tuple[float, ...] | list[float]) -> None:
        """Advance the state by ``h`` seconds with the inputs held constant.

        ``inputs`` follow :data:`INPUT_NAMES`. A non-finite input, or a negative rotor speed,
        raises :class:`InputError` naming it, before the state changes."""
        if (not _isfinite(sum(inputs)) or inputs[0] < 0.0 or inputs[1] < 0.0 or inputs[2] < 0.0
                or inputs[3] < 0.0):
            for i, value in enumerate(inputs):  # slow path: name the input at fault
                if not math.isfinite(value) or (i < 4 and value < 0.0):
                    kind = "finite" if not math.isfinite(value) else ">= 0"
                    raise InputError(f"plant input {INPUT_NAMES[i]} must be {kind}, got {value!r}")
        plan = self._substeps_for.get(h)
        if plan is None:
            if not (h > 0.0 and math.isfinite(h)):
                raise InputError(f"plant step size must be finite and > 0, got {h!r}")
            n = max(1, math.ceil(h / self.params.max_step - 1e-9))
            plan = self._substeps_for[h] = (n, h / n)
        n, dt = plan
        if self._extra is not None:
            self._state, self._extra = motors_step(self.params, self._state, self._extra,
                                                   inputs, n, dt, h, self._motor_constants)
            return
        self._state = _rk4(self.params, self._state, inputs, n, dt, self._constants)


def _rk4_constants(pr: PlantParams) -> tuple:
    """What :func:`_rk4` takes from the parameters, computed once per parameter set (they are
    frozen): each value is the expression ``_rk4`` evaluated on every call before, so the
    arithmetic is unchanged (``pr.d * pr.b * x`` is ``(pr.d * pr.b) * x``)."""
    m = pr.m
    ix, iy, iz = pr.Ix, pr.Iy, pr.Iz
    kmx, kmy, kmz = pr.Kmx, pr.Kmy, pr.Kmz
    return (m, pr.b, pr.Jp, pr.d * pr.b, pr.k, ix, iy, iz, (iz - iy), (ix - iz), (iy - ix), kmx, kmy, kmz,
            kmx != 0.0 or kmy != 0.0 or kmz != 0.0, not pr.on_stand, pr.Kdx / m, pr.Kdy / m, pr.Kdz / m,
            pr.g, COS_THETA_FLOOR * COS_THETA_FLOOR)


def _rk4(pr: PlantParams, state: list[float], inputs: tuple[float, ...] | list[float],
         n: int, dt: float, constants: tuple | None = None) -> list[float]:
    """``n`` RK4 steps of ``dt``: the right-hand side of :meth:`Quadrotor.derivatives`
    written out with locals, since this is the hot loop of every simulation. ``constants``:
    :func:`_rk4_constants` of ``pr`` (computed here when not given)."""
    o1, o2, o3, o4, wx, wy, wz, twx, twy, twz = inputs
    s1, s2, s3, s4 = o1 * o1, o2 * o2, o3 * o3, o4 * o4
    (m, b, jp, db, kk, ix, iy, iz, kyz, kxz, kyx, kmx, kmy, kmz, drag, free, kdx, kdy, kdz, g,
     floor2) = constants if constants is not None else _rk4_constants(pr)
    thrust_m = b * (s1 + s2 + s3 + s4) / m if free else 0.0  # on the stand, not used
    jw = jp * (o1 - o2 + o3 - o4)
    # constant parts of the body torques (rotors, eq. 16, and wind, eq. 18)
    c_x = db * (s2 - s4) + twx
    c_y = db * (s1 - s3) + twy
    c_z = kk * (s1 + s3 - s2 - s4) + twz

    x, y, z, vx, vy, vz, qw, qx, qy, qz, p, q, r = state
    h2 = 0.5 * dt
    h6 = dt / 6.0
    # The four stages are written out (no inner function: a call per stage costs more than
    # the arithmetic); each is the right-hand side of :meth:`Quadrotor.derivatives` with the
    # same operations in the same order. On the stand the velocities stay zero and are
    # skipped; ``a``, ``b``, ``c`` are the accelerations, ``d``-``g`` the quaternion rates and
    # ``k?p``, ``k?q``, ``k?r`` the body accelerations of each stage.
    for _ in range(n):
        # stage 1
        tx = c_x + jw * q
        ty = c_y - jw * p
        tz = c_z
        if drag:
            r31 = 2.0 * (qx * qz - qw * qy)
            r32 = 2.0 * (qy * qz + qw * qx)
            r33 = 1.0 - 2.0 * (qx * qx + qy * qy)
            c2 = r32 * r32 + r33 * r33
            if c2 < floor2:
                c2 = floor2
            w = r32 * q + r33 * r
            tx -= kmx * (p - w * r31 / c2)
            ty -= kmy * (r33 * q - r32 * r) / _sqrt(c2)
            tz -= kmz * w / c2
        k1p = (tx - kyz * q * r) / ix
        k1q = (ty - kxz * p * r) / iy
        k1r = (tz - kyx * p * q) / iz
        d1 = 0.5 * (-qx * p - qy * q - qz * r)
        e1 = 0.5 * (qw * p + qy * r - qz * q)
        f1 = 0.5 * (qw * q - qx * r + qz * p)
        g1 = 0.5 * (qw * r + qx * q - qy * p)
        if free:
            a1 = -thrust_m * 2.0 * (qx * qz + qw * qy) + kdx * (wx - vx)
            b1 = -thrust_m * 2.0 * (qy * qz - qw * qx) + kdy * (wy - vy)
            c1 = -thrust_m * (1.0 - 2.0 * (qx * qx + qy * qy)) + kdz * (wz - vz) + g
        # stage 2
        if free:
            vx2 = vx + h2 * a1
            vy2 = vy + h2 * b1
            vz2 = vz + h2 * c1
        qw2 = qw + h2 * d1
        qx2 = qx + h2 * e1
        qy2 = qy + h2 * f1
        qz2 = qz + h2 * g1
        p2 = p + h2 * k1p
        q2 = q + h2 * k1q
        r2 = r + h2 * k1r
        tx = c_x + jw * q2
        ty = c_y - jw * p2
        tz = c_z
        if drag:
            r31 = 2.0 * (qx2 * qz2 - qw2 * qy2)
            r32 = 2.0 * (qy2 * qz2 + qw2 * qx2)
            r33 = 1.0 - 2.0 * (qx2 * qx2 + qy2 * qy2)
            c2 = r32 * r32 + r33 * r33
            if c2 < floor2:
                c2 = floor2
            w = r32 * q2 + r33 * r2
            tx -= kmx * (p2 - w * r31 / c2)
            ty -= kmy * (r33 * q2 - r32 * r2) / _sqrt(c2)
            tz -= kmz * w / c2
        k2p = (tx - kyz * q2 * r2) / ix
        k2q = (ty - kxz * p2 * r2) / iy
        k2r = (tz - kyx * p2 * q2) / iz
        d2 = 0.5 * (-qx2 * p2 - qy2 * q2 - qz2 * r2)
        e2 = 0.5 * (qw2 * p2 + qy2 * r2 - qz2 * q2)
        f2 = 0.5 * (qw2 * q2 - qx2 * r2 + qz2 * p2)
        g2 = 0.5 * (qw2 * r2 + qx2 * q2 - qy2 * p2)
        if free:
            a2 = -thrust_m * 2.0 * (qx2 * qz2 + qw2 * qy2) + kdx * (wx - vx2)
            b2 = -thrust_m * 2.0 * (qy2 * qz2 - qw2 * qx2) + kdy * (wy - vy2)
            c_2 = -thrust_m * (1.0 - 2.0 * (qx2 * qx2 + qy2 * qy2)) + kdz * (wz - vz2) + g
        # stage 3
        if free:
            vx3 = vx + h2 * a2
            vy3 = vy + h2 * b2
            vz3 = vz + h2 * c_2
        qw3 = qw + h2 * d2
        qx3 = qx + h2 * e2
        qy3 = qy + h2 * f2
        qz3 = qz + h2 * g2
        p3 = p + h2 * k2p
        q3 = q + h2 * k2q
        r3 = r + h2 * k2r
        tx = c_x + jw * q3
        ty = c_y - jw * p3
        tz = c_z
        if drag:
            r31 = 2.0 * (qx3 * qz3 - qw3 * qy3)
            r32 = 2.0 * (qy3 * qz3 + qw3 * qx3)
            r33 = 1.0 - 2.0 * (qx3 * qx3 + qy3 * qy3)
            c2 = r32 * r32 + r33 * r33
            if c2 < floor2:
                c2 = floor2
            w = r32 * q3 + r33 * r3
            tx -= kmx * (p3 - w * r31 / c2)
            ty -= kmy * (r33 * q3 - r32 * r3) / _sqrt(c2)
            tz -= kmz * w / c2
        k3p = (tx - kyz * q3 * r3) / ix
        k3q = (ty - kxz * p3 * r3) / iy
        k3r = (tz - kyx * p3 * q3) / iz
        d3 = 0.5 * (-qx3 * p3 - qy3 * q3 - qz3 * r3)
        e3 = 0.5 * (qw3 * p3 + qy3 * r3 - qz3 * q3)
        f3 = 0.5 * (qw3 * q3 - qx3 * r3 + qz3 * p3)
        g3 = 0.5 * (qw3 * r3 + qx3 * q3 - qy3 * p3)
        if free:
            a3 = -thrust_m * 2.0 * (qx3 * qz3 + qw3 * qy3) + kdx * (wx - vx3)
            b3 = -thrust_m * 2.0 * (qy3 * qz3 - qw3 * qx3) + kdy * (wy - vy3)
            c3 = -thrust_m * (1.0 - 2.0 * (qx3 * qx3 + qy3 * qy3)) + kdz * (wz - vz3) + g
        # stage 4
        if free:
            vx4 = vx + dt * a3
            vy4 = vy + dt * b3
            vz4 = vz + dt * c3
        qw4 = qw + dt * d3
        qx4 = qx + dt * e3
        qy4 = qy + dt * f3
        qz4 = qz + dt * g3
        p4 = p + dt * k3p
        q4 = q + dt * k3q
        r4 = r + dt * k3r
        tx = c_x + jw * q4
        ty = c_y - jw * p4
        tz = c_z
        if drag:
            r31 = 2.0 * (qx4 * qz4 - qw4 * qy4)
            r32 = 2.0 * (qy4 * qz4 + qw4 * qx4)
            r33 = 1.0 - 2.0 * (qx4 * qx4 + qy4 * qy4)
            c2 = r32 * r32 + r33 * r33
            if c2 < floor2:
                c2 = floor2
            w = r32 * q4 + r33 * r4
            tx -= kmx * (p4 - w * r31 / c2)
            ty -= kmy * (r33 * q4 - r32 * r4) / _sqrt(c2)
            tz -= kmz * w / c2
        k4p = (tx - kyz * q4 * r4) / ix
        k4q = (ty - kxz * p4 * r4) / iy
        k4r = (tz - kyx * p4 * q4) / iz
        d4 = 0.5 * (-qx4 * p4 - qy4 * q4 - qz4 * r4)
        e4 = 0.5 * (qw4 * p4 + qy4 * r4 - qz4 * q4)
        f4 = 0.5 * (qw4 * q4 - qx4 * r4 + qz4 * p4)
        g4 = 0.5 * (qw4 * r4 + qx4 * q4 - qy4 * p4)
        if free:
            a4 = -thrust_m * 2.0 * (qx4 * qz4 + qw4 * qy4) + kdx * (wx - vx4)
            b4 = -thrust_m * 2.0 * (qy4 * qz4 - qw4 * qx4) + kdy * (wy - vy4)
            c4 = -thrust_m * (1.0 - 2.0 * (qx4 * qx4 + qy4 * qy4)) + kdz * (wz - vz4) + g
        if free:
            # position: the velocity's RK4 stages are the position's derivatives
            x += h6 * (vx + 2.0 * vx2 + 2.0 * vx3 + vx4)
            y += h6 * (vy + 2.0 * vy2 + 2.0 * vy3 + vy4)
            z += h6 * (vz + 2.0 * vz2 + 2.0 * vz3 + vz4)
            vx += h6 * (a1 + 2.0 * (a2 + a3) + a4)
            vy += h6 * (b1 + 2.0 * (b2 + b3) + b4)
            vz += h6 * (c1 + 2.0 * (c_2 + c3) + c4)
        qw += h6 * (d1 + 2.0 * (d2 + d3) + d4)
        qx += h6 * (e1 + 2.0 * (e2 + e3) + e4)
        qy += h6 * (f1 + 2.0 * (f2 + f3) + f4)
        qz += h6 * (g1 + 2.0 * (g2 + g3) + g4)
        p += h6 * (k1p + 2.0 * (k2p + k3p) + k4p)
        q += h6 * (k1q + 2.0 * (k2q + k3q) + k4q)
        r += h6 * (k1r + 2.0 * (k2r + k3r) + k4r)
        n2 = qw * qw + qx * qx + qy * qy + qz * qz
        if not 0.0 < n2 < _INF:
            raise SimulationError(
                f"plant state diverged: the attitude quaternion is {(qw, qx, qy, qz)!r} (body rates "
                f"p, q, r = {p!r}, {q!r}, {r!r}); the inertias Ix, Iy, Iz = {pr.Ix!r}, {pr.Iy!r}, "
                f"{pr.Iz!r} kg.m2 may be too small for the internal step max_step = {pr.max_step!r} s")
        norm = 1.0 / _sqrt(n2)
        qw *= norm
        qx *= norm
        qy *= norm
        qz *= norm
    return [x, y, z, vx, vy, vz, qw, qx, qy, qz, p, q, r]
