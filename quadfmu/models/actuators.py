"""Motors, rotor faults and the body-rate drag option of the plant: the branch of
:meth:`quadfmu.models.plant.Quadrotor.step` taken only when one of them is switched on.

With the defaults (``tau_m = 0``, every ``eff_i = 1``, no motor limits, ``drag_body_rates``
false) :func:`active` is false and the plant takes its own RK4 unchanged, bit for bit. When
one of them is on, this module integrates the rigid body of the plant *and* the four rotor
speeds in one RK4, with the same substeps:

* **motor lag**: ``dOmega_i/dt = (c_i - Omega_i) / tau_m``, where ``c_i`` is the commanded
  speed clipped to ``[motor_Omega_min, motor_Omega_max]``, the rate clipped to
  ``+-motor_slew_max``. With ``tau_m = 0`` the rotors follow the clipped command at once,
  or as fast as ``motor_slew_max`` lets them (a rate limit applied per substep);
* **effectiveness**: from ``fault_time`` (s after the start of the run, the plant's own clock)
  rotor i gives ``eff_i`` of its thrust ``b Omega_i^2`` and of its drag torque
  ``k Omega_i^2`` (a damaged or partly failed rotor; ``eff_i = 0`` is a lost rotor). Its
  angular momentum (the gyroscopic torque) follows the actual speed;
* **rotational drag on the body rates** (``drag_body_rates``): ``tau_D = -K_m omega``,
  which removes energy at every attitude (``omega^T tau_D = -sum K_m omega_i^2 <= 0``). The
  contract's form ``-K_m Theta_dot`` is the default; its power ``-omega^T K_m T_theta omega``
  changes sign once the attitude leaves the flight envelope (docs/design.md).

The state of this branch is the plant's 13 floats, the four rotor speeds and the clock; the
rotor speeds start at the hover speed of the plant's own mass and thrust coefficient (the
command the controller sends at t = 0 in hover).

Only the standard library: this module ships inside the plant FMU.
"""

from __future__ import annotations

import math

from .clock import window
from .errors import SimulationError

_sqrt = math.sqrt
_INF = math.inf

EXTRA_STATE_NAMES = ("Omega1_actual", "Omega2_actual", "Omega3_actual", "Omega4_actual", "clock")
"""What this branch adds to the plant's state, in :meth:`Quadrotor.get_state` order."""


def active(pr) -> bool:
    """True when a parameter of this module leaves its default (the plant then steps here)."""
    return (pr.tau_m != 0.0 or pr.eff1 != 1.0 or pr.eff2 != 1.0 or pr.eff3 != 1.0
            or pr.eff4 != 1.0 or pr.motor_Omega_max != 0.0 or pr.motor_Omega_min != 0.0
            or pr.motor_slew_max != 0.0 or pr.drag_body_rates)


def initial_extra(pr) -> list[float]:
    """Rotor speeds at hover for the plant's own m, g, b, and the clock at 0."""
    hover = _sqrt(pr.m * pr.g / (4.0 * pr.b))
    hover = _limit(pr, hover)
    return [hover, hover, hover, hover, 0.0]


def _limit(pr, w: float) -> float:
    if pr.motor_Omega_max != 0.0 and w > pr.motor_Omega_max:
        return pr.motor_Omega_max
    if w < pr.motor_Omega_min:
        return pr.motor_Omega_min
    return w


def constants(pr) -> tuple:
    """What :func:`step` takes from the parameters, computed once per parameter set (they are
    frozen): each value is the expression :func:`step` evaluated on every call before."""
    tau = pr.tau_m
    lag = tau > 0.0
    m = pr.m
    ix, iy, iz = pr.Ix, pr.Iy, pr.Iz
    kmx, kmy, kmz = pr.Kmx, pr.Kmy, pr.Kmz
    return (window(pr.fault_time)[0], pr.eff1, pr.eff2, pr.eff3, pr.eff4, pr.motor_Omega_min,
            pr.motor_Omega_max, pr.motor_slew_max, lag, 1.0 / tau if lag else 0.0, pr.b / m, pr.d * pr.b,
            pr.k, pr.Jp,
            ix, iy, iz, (iz - iy), (ix - iz), (iy - ix), kmx, kmy, kmz, pr.drag_body_rates,
            kmx != 0.0 or kmy != 0.0 or kmz != 0.0, not pr.on_stand, pr.Kdx / m, pr.Kdy / m,
            pr.Kdz / m, pr.g)


def step(pr, state: list[float], extra: list[float], inputs, n: int, dt: float,
         h: float, consts: tuple | None = None) -> tuple[list[float], list[float]]:
    """``n`` RK4 substeps of ``dt`` (one communication step ``h``) of the rigid body with
    motors, faults and the drag option; returns the new ``(state, extra)``. ``consts``:
    :func:`constants` of ``pr`` (computed here when not given).

    The right-hand side is written out in each of the four stages, as in the plant's own RK4
    (a call per stage cost more than its arithmetic): rotor i gives ``eff_i Omega_i^2`` of
    thrust and drag torque, the gyroscopic torque follows the actual speeds, the drag is on the
    Euler rates (the contract's form) or on the body rates, and the rotor speeds follow
    ``dOmega_i/dt = (c_i - Omega_i) / tau_m``, rate-limited (:func:`_rate`). The stage values
    ``a``-``c`` are the accelerations, ``d``, ``e``, ``f``, ``g`` the quaternion rates,
    ``k?p``, ``k?q``, ``k?r`` the body accelerations and ``m<rotor><stage>`` the rotor
    accelerations."""
    (fault_time, eff1, eff2, eff3, eff4, omin, omax, slew, lag, inv_tau, bm, db, kk, jp,
     ix, iy, iz, kyz, kxz, kyx, kmx, kmy, kmz, body, drag, free, kdx, kdy, kdz,
     g) = consts if consts is not None else constants(pr)
    o1, o2, o3, o4, wx, wy, wz, twx, twy, twz = inputs
    # the commands clipped to [motor_Omega_min, motor_Omega_max] (_limit, written out)
    c1 = omax if omax != 0.0 and o1 > omax else omin if o1 < omin else o1
    c2 = omax if omax != 0.0 and o2 > omax else omin if o2 < omin else o2
    c3 = omax if omax != 0.0 and o3 > omax else omin if o3 < omin else o3
    c4 = omax if omax != 0.0 and o4 > omax else omin if o4 < omin else o4
    w1, w2, w3, w4, clock = extra
    if not clock >= fault_time:  # the earliest time that counts as the fault's (constants)
        eff1 = eff2 = eff3 = eff4 = 1.0
    floor2 = 1e-18  # COS_THETA_FLOOR squared, as in the plant's own RK4
    rated = lag and slew != 0.0

    x, y, z, vx, vy, vz, qw, qx, qy, qz, p, q, r = state
    h2 = 0.5 * dt
    h6 = dt / 6.0
    m11 = m21 = m31 = m41 = m12 = m22 = m32 = m42 = m13 = m23 = m33 = m43 = 0.0
    m14 = m24 = m34 = m44 = 0.0
    for _ in range(n):
        if not lag:  # the rotors follow the command, rate-limited per substep
            if slew != 0.0:
                lim = slew * dt
                w1 += max(-lim, min(lim, c1 - w1))
                w2 += max(-lim, min(lim, c2 - w2))
                w3 += max(-lim, min(lim, c3 - w3))
                w4 += max(-lim, min(lim, c4 - w4))
            else:
                w1, w2, w3, w4 = c1, c2, c3, c4
        # stage 1
        s1, s2, s3, s4 = eff1 * w1 * w1, eff2 * w2 * w2, eff3 * w3 * w3, eff4 * w4 * w4
        jw = jp * (w1 - w2 + w3 - w4)
        tx = db * (s2 - s4) + twx + jw * q
        ty = db * (s1 - s3) + twy - jw * p
        tz = kk * (s1 + s3 - s2 - s4) + twz
        if drag:
            if body:
                tx -= kmx * p
                ty -= kmy * q
                tz -= kmz * r
            else:
                r31 = 2.0 * (qx * qz - qw * qy)
                r32 = 2.0 * (qy * qz + qw * qx)
                r33 = 1.0 - 2.0 * (qx * qx + qy * qy)
                cc = r32 * r32 + r33 * r33
                if cc < floor2:
                    cc = floor2
                w = r32 * q + r33 * r
                tx -= kmx * (p - w * r31 / cc)
                ty -= kmy * (r33 * q - r32 * r) / _sqrt(cc)
                tz -= kmz * w / cc
        k1p = (tx - kyz * q * r) / ix
        k1q = (ty - kxz * p * r) / iy
        k1r = (tz - kyx * p * q) / iz
        d1 = 0.5 * (-qx * p - qy * q - qz * r)
        e1 = 0.5 * (qw * p + qy * r - qz * q)
        f1 = 0.5 * (qw * q - qx * r + qz * p)
        g1 = 0.5 * (qw * r + qx * q - qy * p)
        if rated:
            m11, m21, m31, m41 = _rate(c1, w1, inv_tau, slew), _rate(c2, w2, inv_tau, slew), \
                _rate(c3, w3, inv_tau, slew), _rate(c4, w4, inv_tau, slew)
        elif lag:
            m11, m21, m31, m41 = (c1 - w1) * inv_tau, (c2 - w2) * inv_tau, (c3 - w3) * inv_tau, \
                (c4 - w4) * inv_tau
        if free:
            tm = bm * (s1 + s2 + s3 + s4)
            a1 = -tm * 2.0 * (qx * qz + qw * qy) + kdx * (wx - vx)
            b1 = -tm * 2.0 * (qy * qz - qw * qx) + kdy * (wy - vy)
            c_1 = -tm * (1.0 - 2.0 * (qx * qx + qy * qy)) + kdz * (wz - vz) + g
            vx2, vy2, vz2 = vx + h2 * a1, vy + h2 * b1, vz + h2 * c_1
        # stage 2
        qw2, qx2, qy2, qz2 = qw + h2 * d1, qx + h2 * e1, qy + h2 * f1, qz + h2 * g1
        p2, q2, r2 = p + h2 * k1p, q + h2 * k1q, r + h2 * k1r
        u1, u2, u3, u4 = w1 + h2 * m11, w2 + h2 * m21, w3 + h2 * m31, w4 + h2 * m41
        s1, s2, s3, s4 = eff1 * u1 * u1, eff2 * u2 * u2, eff3 * u3 * u3, eff4 * u4 * u4
        jw = jp * (u1 - u2 + u3 - u4)
        tx = db * (s2 - s4) + twx + jw * q2
        ty = db * (s1 - s3) + twy - jw * p2
        tz = kk * (s1 + s3 - s2 - s4) + twz
        if drag:
            if body:
                tx -= kmx * p2
                ty -= kmy * q2
                tz -= kmz * r2
            else:
                r31 = 2.0 * (qx2 * qz2 - qw2 * qy2)
                r32 = 2.0 * (qy2 * qz2 + qw2 * qx2)
                r33 = 1.0 - 2.0 * (qx2 * qx2 + qy2 * qy2)
                cc = r32 * r32 + r33 * r33
                if cc < floor2:
                    cc = floor2
                w = r32 * q2 + r33 * r2
                tx -= kmx * (p2 - w * r31 / cc)
                ty -= kmy * (r33 * q2 - r32 * r2) / _sqrt(cc)
                tz -= kmz * w / cc
        k2p = (tx - kyz * q2 * r2) / ix
        k2q = (ty - kxz * p2 * r2) / iy
        k2r = (tz - kyx * p2 * q2) / iz
        d2 = 0.5 * (-qx2 * p2 - qy2 * q2 - qz2 * r2)
        e2 = 0.5 * (qw2 * p2 + qy2 * r2 - qz2 * q2)
        f2 = 0.5 * (qw2 * q2 - qx2 * r2 + qz2 * p2)
        g2 = 0.5 * (qw2 * r2 + qx2 * q2 - qy2 * p2)
        if rated:
            m12, m22, m32, m42 = _rate(c1, u1, inv_tau, slew), _rate(c2, u2, inv_tau, slew), \
                _rate(c3, u3, inv_tau, slew), _rate(c4, u4, inv_tau, slew)
        elif lag:
            m12, m22, m32, m42 = (c1 - u1) * inv_tau, (c2 - u2) * inv_tau, (c3 - u3) * inv_tau, \
                (c4 - u4) * inv_tau
        if free:
            tm = bm * (s1 + s2 + s3 + s4)
            a2 = -tm * 2.0 * (qx2 * qz2 + qw2 * qy2) + kdx * (wx - vx2)
            b2 = -tm * 2.0 * (qy2 * qz2 - qw2 * qx2) + kdy * (wy - vy2)
            c_2 = -tm * (1.0 - 2.0 * (qx2 * qx2 + qy2 * qy2)) + kdz * (wz - vz2) + g
            vx3, vy3, vz3 = vx + h2 * a2, vy + h2 * b2, vz + h2 * c_2
        # stage 3
        qw3, qx3, qy3, qz3 = qw + h2 * d2, qx + h2 * e2, qy + h2 * f2, qz + h2 * g2
        p3, q3, r3 = p + h2 * k2p, q + h2 * k2q, r + h2 * k2r
        u1, u2, u3, u4 = w1 + h2 * m12, w2 + h2 * m22, w3 + h2 * m32, w4 + h2 * m42
        s1, s2, s3, s4 = eff1 * u1 * u1, eff2 * u2 * u2, eff3 * u3 * u3, eff4 * u4 * u4
        jw = jp * (u1 - u2 + u3 - u4)
        tx = db * (s2 - s4) + twx + jw * q3
        ty = db * (s1 - s3) + twy - jw * p3
        tz = kk * (s1 + s3 - s2 - s4) + twz
        if drag:
            if body:
                tx -= kmx * p3
                ty -= kmy * q3
                tz -= kmz * r3
            else:
                r31 = 2.0 * (qx3 * qz3 - qw3 * qy3)
                r32 = 2.0 * (qy3 * qz3 + qw3 * qx3)
                r33 = 1.0 - 2.0 * (qx3 * qx3 + qy3 * qy3)
                cc = r32 * r32 + r33 * r33
                if cc < floor2:
                    cc = floor2
                w = r32 * q3 + r33 * r3
                tx -= kmx * (p3 - w * r31 / cc)
                ty -= kmy * (r33 * q3 - r32 * r3) / _sqrt(cc)
                tz -= kmz * w / cc
        k3p = (tx - kyz * q3 * r3) / ix
        k3q = (ty - kxz * p3 * r3) / iy
        k3r = (tz - kyx * p3 * q3) / iz
        d3 = 0.5 * (-qx3 * p3 - qy3 * q3 - qz3 * r3)
        e3 = 0.5 * (qw3 * p3 + qy3 * r3 - qz3 * q3)
        f3 = 0.5 * (qw3 * q3 - qx3 * r3 + qz3 * p3)
        g3 = 0.5 * (qw3 * r3 + qx3 * q3 - qy3 * p3)
        if rated:
            m13, m23, m33, m43 = _rate(c1, u1, inv_tau, slew), _rate(c2, u2, inv_tau, slew), \
                _rate(c3, u3, inv_tau, slew), _rate(c4, u4, inv_tau, slew)
        elif lag:
            m13, m23, m33, m43 = (c1 - u1) * inv_tau, (c2 - u2) * inv_tau, (c3 - u3) * inv_tau, \
                (c4 - u4) * inv_tau
        if free:
            tm = bm * (s1 + s2 + s3 + s4)
            a3 = -tm * 2.0 * (qx3 * qz3 + qw3 * qy3) + kdx * (wx - vx3)
            b3 = -tm * 2.0 * (qy3 * qz3 - qw3 * qx3) + kdy * (wy - vy3)
            c_3 = -tm * (1.0 - 2.0 * (qx3 * qx3 + qy3 * qy3)) + kdz * (wz - vz3) + g
            vx4, vy4, vz4 = vx + dt * a3, vy + dt * b3, vz + dt * c_3
        # stage 4
        qw4, qx4, qy4, qz4 = qw + dt * d3, qx + dt * e3, qy + dt * f3, qz + dt * g3
        p4, q4, r4 = p + dt * k3p, q + dt * k3q, r + dt * k3r
        u1, u2, u3, u4 = w1 + dt * m13, w2 + dt * m23, w3 + dt * m33, w4 + dt * m43
        s1, s2, s3, s4 = eff1 * u1 * u1, eff2 * u2 * u2, eff3 * u3 * u3, eff4 * u4 * u4
        jw = jp * (u1 - u2 + u3 - u4)
        tx = db * (s2 - s4) + twx + jw * q4
        ty = db * (s1 - s3) + twy - jw * p4
        tz = kk * (s1 + s3 - s2 - s4) + twz
        if drag:
            if body:
                tx -= kmx * p4
                ty -= kmy * q4
                tz -= kmz * r4
            else:
                r31 = 2.0 * (qx4 * qz4 - qw4 * qy4)
                r32 = 2.0 * (qy4 * qz4 + qw4 * qx4)
                r33 = 1.0 - 2.0 * (qx4 * qx4 + qy4 * qy4)
                cc = r32 * r32 + r33 * r33
                if cc < floor2:
                    cc = floor2
                w = r32 * q4 + r33 * r4
                tx -= kmx * (p4 - w * r31 / cc)
                ty -= kmy * (r33 * q4 - r32 * r4) / _sqrt(cc)
                tz -= kmz * w / cc
        k4p = (tx - kyz * q4 * r4) / ix
        k4q = (ty - kxz * p4 * r4) / iy
        k4r = (tz - kyx * p4 * q4) / iz
        d4 = 0.5 * (-qx4 * p4 - qy4 * q4 - qz4 * r4)
        e4 = 0.5 * (qw4 * p4 + qy4 * r4 - qz4 * q4)
        f4 = 0.5 * (qw4 * q4 - qx4 * r4 + qz4 * p4)
        g4 = 0.5 * (qw4 * r4 + qx4 * q4 - qy4 * p4)
        if rated:
            m14, m24, m34, m44 = _rate(c1, u1, inv_tau, slew), _rate(c2, u2, inv_tau, slew), \
                _rate(c3, u3, inv_tau, slew), _rate(c4, u4, inv_tau, slew)
        elif lag:
            m14, m24, m34, m44 = (c1 - u1) * inv_tau, (c2 - u2) * inv_tau, (c3 - u3) * inv_tau, \
                (c4 - u4) * inv_tau
        if free:
            tm = bm * (s1 + s2 + s3 + s4)
            a4 = -tm * 2.0 * (qx4 * qz4 + qw4 * qy4) + kdx * (wx - vx4)
            b4 = -tm * 2.0 * (qy4 * qz4 - qw4 * qx4) + kdy * (wy - vy4)
            c_4 = -tm * (1.0 - 2.0 * (qx4 * qx4 + qy4 * qy4)) + kdz * (wz - vz4) + g
            # the velocity's stages are the position's derivatives
            x += h6 * (vx + 2.0 * vx2 + 2.0 * vx3 + vx4)
            y += h6 * (vy + 2.0 * vy2 + 2.0 * vy3 + vy4)
            z += h6 * (vz + 2.0 * vz2 + 2.0 * vz3 + vz4)
            vx += h6 * (a1 + 2.0 * (a2 + a3) + a4)
            vy += h6 * (b1 + 2.0 * (b2 + b3) + b4)
            vz += h6 * (c_1 + 2.0 * (c_2 + c_3) + c_4)
        qw += h6 * (d1 + 2.0 * (d2 + d3) + d4)
        qx += h6 * (e1 + 2.0 * (e2 + e3) + e4)
        qy += h6 * (f1 + 2.0 * (f2 + f3) + f4)
        qz += h6 * (g1 + 2.0 * (g2 + g3) + g4)
        p += h6 * (k1p + 2.0 * (k2p + k3p) + k4p)
        q += h6 * (k1q + 2.0 * (k2q + k3q) + k4q)
        r += h6 * (k1r + 2.0 * (k2r + k3r) + k4r)
        if lag:
            w1 += h6 * (m11 + 2.0 * (m12 + m13) + m14)
            w2 += h6 * (m21 + 2.0 * (m22 + m23) + m24)
            w3 += h6 * (m31 + 2.0 * (m32 + m33) + m34)
            w4 += h6 * (m41 + 2.0 * (m42 + m43) + m44)
        n2 = qw * qw + qx * qx + qy * qy + qz * qz
        if not 0.0 < n2 < _INF:
            raise SimulationError(
                f"plant state diverged: the attitude quaternion is {(qw, qx, qy, qz)!r} (body rates "
                f"p, q, r = {p!r}, {q!r}, {r!r}, rotor speeds {w1!r}, {w2!r}, {w3!r}, {w4!r})")
        norm = 1.0 / _sqrt(n2)
        qw *= norm
        qx *= norm
        qy *= norm
        qz *= norm
    return ([x, y, z, vx, vy, vz, qw, qx, qy, qz, p, q, r], [w1, w2, w3, w4, clock + h])


def _rate(c: float, w: float, inv_tau: float, slew: float) -> float:
    """The rotor's acceleration (c - w) / tau_m, clipped to +-motor_slew_max."""
    r = (c - w) * inv_tau
    if r > slew:
        return slew
    if r < -slew:
        return -slew
    return r


def rotational_energy(pr, p: float, q: float, r: float) -> float:
    """Kinetic energy of rotation, (Ix p^2 + Iy q^2 + Iz r^2) / 2 (J)."""
    return 0.5 * (pr.Ix * p * p + pr.Iy * q * q + pr.Iz * r * r)
