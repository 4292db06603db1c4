"""Robust inverse dynamics attitude control (seed eqs. 20-40) and the rotor mixer.

The law, per sample at time t with measured Theta = [phi, theta, psi] and its rate:

* e = Theta_ref - Theta, e_dot = Theta_ref_dot - Theta_dot (eq. 24);
* v = Theta_ref_ddot + K_d e_dot + K_p e + u (eq. 22), K_p = diag(omega_i^2),
  K_d = diag(2 zeta_i omega_i) (eq. 23);
* u_T = M_hat v + N_hat (eq. 21). By default M_hat = I_B and N_hat = 0, the seed's imperfect
  compensation (eq. 40); ``exact_compensation`` uses M = I_B T_omega and
  N = I_B T_omega_dot Theta_dot + omega x (I_B omega), derived from eq. (10) (the seed's eq. 12
  prints a minus sign in front of C that does not follow from it);
* robust term from Lyapunov's second method: P solves A^T P + P A = -T (eq. 32) for the error
  system of eqs. (27)-(29), z = B^T P x (eq. 34), i.e. z_i = a_i e_i + b_i e_dot_i (eq. 37),
  and u = 0 (``robust_mode`` 0), u = rho z/||z|| (1, eq. 33) or the boundary layer of
  eq. (38) (2): rho z/||z|| outside ||z|| < epsilon, rho z/epsilon inside;
* mixer: the exact inverse of eqs. (13) and (16) from [thrust, tau_phi, tau_theta, tau_psi]
  to squared rotor speeds, each clipped to [Omega_min^2, Omega_max^2].

A and T are block diagonal (one 2x2 block per axis), so P is too and each block has the
closed form of :func:`lyapunov_2x2`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .clock import window
from .errors import InputError
from .params import ControllerParams
from .trajectory import CubicSegment

MEASUREMENT_NAMES = ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")
"""The measurements from the plant, the first inputs of :meth:`RobustIDC.compute`."""

COMMAND_NAMES = ("phi_cmd", "theta_cmd", "psi_cmd", "phi_cmd_dot", "theta_cmd_dot",
                 "psi_cmd_dot", "phi_cmd_ddot", "theta_cmd_ddot", "psi_cmd_ddot", "thrust_cmd")
"""The commands of an outer loop (references, rates, accelerations, total thrust), read
only with ``external_references``; :data:`quadfmu.models.position.COMMAND_NAMES` agrees."""

INPUT_NAMES = MEASUREMENT_NAMES + COMMAND_NAMES
"""The controller's inputs, in the order of :meth:`RobustIDC.compute`."""

OUTPUT_NAMES = (
    "Omega1", "Omega2", "Omega3", "Omega4",
    "phi_ref", "theta_ref", "psi_ref", "phi_ref_dot", "theta_ref_dot", "psi_ref_dot",
    "e_phi", "e_theta", "e_psi", "e_phi_dot", "e_theta_dot", "e_psi_dot",
    "tau_phi", "tau_theta", "tau_psi", "thrust",
    "u_phi", "u_theta", "u_psi", "z_phi", "z_theta", "z_psi", "z_norm", "n_saturated",
)
"""The controller's outputs, in the order :meth:`RobustIDC.compute` returns them."""

AXES = ("phi", "theta", "psi")

_sqrt, _isfinite = math.sqrt, math.isfinite


def lyapunov_2x2(kp: float, kd: float, t_e: float, t_edot: float) -> tuple[float, float, float]:
    """Closed-form P = [[p11, p12], [p12, p22]] of A^T P + P A = -diag(t_e, t_edot) for
    A = [[0, 1], [-kp, -kd]] (one axis of eq. 32); returns (p11, p12, p22).

    Writing out the three distinct entries of the matrix equation:
    (1,1): -2 kp p12 = -t_e; (2,2): 2 (p12 - kd p22) = -t_edot; (1,2): p11 - kd p12 - kp p22 = 0.
    """
    if kp <= 0.0 or kd <= 0.0:
        raise ValueError(f"A is Hurwitz only for kp > 0 and kd > 0, got kp={kp!r}, kd={kd!r}")
    p12 = t_e / (2.0 * kp)
    p22 = (p12 + 0.5 * t_edot) / kd
    p11 = kd * p12 + kp * p22
    return p11, p12, p22


@dataclass(frozen=True)
class AxisGains:
    """The gains of one axis: K_p, K_d (eq. 23) and the sliding coefficients a, b (eq. 37)."""

    kp: float
    kd: float
    a: float
    b: float


def axis_gains(params: ControllerParams) -> tuple[AxisGains, AxisGains, AxisGains]:
    """K_p, K_d, a, b of the roll, pitch and yaw axes."""
    gains = []
    for axis in AXES:
        omega = getattr(params, f"omega_{axis}")
        zeta = getattr(params, f"zeta_{axis}")
        kp, kd = omega * omega, 2.0 * zeta * omega
        _, p12, p22 = lyapunov_2x2(kp, kd, params.T_e, params.T_edot)
        gains.append(AxisGains(kp, kd, p12, p22))
    return gains[0], gains[1], gains[2]


def boundary_layer_geometry(a: float, b: float, epsilon: float) -> tuple[float, float, float]:
    """Eq. (39): layer thickness eps_t = epsilon/b, sliding-line slope lambda_s = -a/b and
    layer width eps_w = eps_t/lambda_s, in the (e, e_dot) plane of one axis."""
    eps_t = epsilon / b
    lambda_s = -a / b
    return eps_t, lambda_s, eps_t / lambda_s


def allocation(omegas: tuple[float, float, float, float], d: float, b: float,
               k: float) -> tuple[float, float, float, float]:
    """Eqs. (13) and (16): rotor speeds (rad/s) -> (thrust N, tau_phi, tau_theta, tau_psi N.m)."""
    s1, s2, s3, s4 = (w * w for w in omegas)
    return (b * (s1 + s2 + s3 + s4), d * b * (s2 - s4), d * b * (s1 - s3),
            k * (s1 + s3 - s2 - s4))


def mix(thrust: float, tau_phi: float, tau_theta: float, tau_psi: float, d: float, b: float,
        k: float, omega_min: float, omega_max: float) -> tuple[float, float, float, float, int]:
    """The exact inverse of :func:`allocation`, then each Omega_i^2 clipped to
    [omega_min^2, omega_max^2]. Returns (Omega1, Omega2, Omega3, Omega4, n_saturated), with
    n_saturated the number of rotors at a limit."""
    total = thrust / b
    yaw = tau_psi / k
    roll = tau_phi / (d * b)
    pitch = tau_theta / (d * b)
    s13 = 0.5 * (total + yaw)  # Omega1^2 + Omega3^2
    s24 = 0.5 * (total - yaw)  # Omega2^2 + Omega4^2
    squares = (0.5 * (s13 + pitch), 0.5 * (s24 + roll), 0.5 * (s13 - pitch), 0.5 * (s24 - roll))
    lo, hi = omega_min * omega_min, omega_max * omega_max
    out = []
    n_sat = 0
    for s in squares:
        if s <= lo:
            s = lo
            n_sat += 1
        elif s >= hi:
            s = hi
            n_sat += 1
        out.append(math.sqrt(s))
    return out[0], out[1], out[2], out[3], n_sat


class RobustIDC:
    """The controller: no internal state beyond its parameters (it is memoryless in time)."""

    def __init__(self, params: ControllerParams | None = None) -> None:
        self.params = params if params is not None else ControllerParams()
        p = self.params
        self.gains = axis_gains(p)
        self.references = tuple(
            CubicSegment(getattr(p, f"{ax}_t0"), getattr(p, f"{ax}_t1"),
                         getattr(p, f"{ax}_start"), getattr(p, f"{ax}_end")) for ax in AXES)
        self.hover_thrust = p.m * p.g
        # constants of compute(), taken once (the parameters are frozen)
        gx, gy, gz = self.gains
        self._gains = (gx.a, gx.b, gx.kd, gx.kp, gy.a, gy.b, gy.kd, gy.kp, gz.a, gz.b, gz.kd, gz.kp)
        # (t0, t1, ...) with t0 as its window's latest and t1 as its window's earliest time: a
        # time that counts as an end (quadfmu.models.clock) is the end, as in CubicSegment
        self._cubics = tuple((c.t0, c.t1, c.start, c.end, c.t1 - c.t0, c.end - c.start,
                              (c.t1 - c.t0) * (c.t1 - c.t0), window(c.t0)[1], window(c.t1)[0])
                             for c in self.references)
        self._mixer = (p.b, p.k, p.d * p.b, p.Omega_min * p.Omega_min, p.Omega_max * p.Omega_max)
        self._switches = (p.external_references, p.tilt_compensation, p.robust_mode, p.rho, p.epsilon,
                          p.exact_compensation, p.Ix, p.Iy, p.Iz)

    def sliding_coefficients(self) -> dict[str, float]:
        """a_phi, a_theta, a_psi, b_phi, b_theta, b_psi of eq. (37)."""
        out = {f"a_{ax}": g.a for ax, g in zip(AXES, self.gains)}
        out.update({f"b_{ax}": g.b for ax, g in zip(AXES, self.gains)})
        return out

    def compute(self, t: float, phi: float, theta: float, psi: float, phi_dot: float,
                theta_dot: float, psi_dot: float, *commands: float) -> tuple[float, ...]:
        """One sample of the law at time t; returns the values of :data:`OUTPUT_NAMES`.

        ``commands`` are the inputs of :data:`COMMAND_NAMES`. They are used, and must all be
        given, only with ``external_references``: then they replace the internal cubics and
        the thrust m g. A non-finite input that is used raises :class:`InputError` naming it."""
        external, tilt, mode, rho, epsilon, exact, ix, iy, iz = self._switches
        if not _isfinite(phi + theta + psi + phi_dot + theta_dot + psi_dot
                         + (sum(commands) if external else 0.0)):
            for name, value in zip(INPUT_NAMES, (phi, theta, psi, phi_dot, theta_dot, psi_dot)
                                   + commands):  # slow path: name the input at fault
                if not math.isfinite(value):
                    raise InputError(f"controller input {name} must be finite, got {value!r}")
        if external:
            if len(commands) != len(COMMAND_NAMES):
                raise InputError(f"external references need the {len(COMMAND_NAMES)} inputs "
                                 f"{', '.join(COMMAND_NAMES)}; got {len(commands)} values")
            rx, ry, rz, drx, dry, drz, ddrx, ddry, ddrz, thrust = commands
        else:
            # the three CubicSegment references, written out (the same operations)
            (t0, t1, start, end, span, delta, span2, up_to, from_), cy, cz = self._cubics
            if t <= up_to:
                rx, drx, ddrx = start, 0.0, 0.0
            elif t >= from_:
                rx, drx, ddrx = end, 0.0, 0.0
            else:
                s = (t - t0) / span
                rx = start + delta * s * s * (3.0 - 2.0 * s)
                drx = 6.0 * delta * s * (1.0 - s) / span
                ddrx = 6.0 * delta * (1.0 - 2.0 * s) / span2
            t0, t1, start, end, span, delta, span2, up_to, from_ = cy
            if t <= up_to:
                ry, dry, ddry = start, 0.0, 0.0
            elif t >= from_:
                ry, dry, ddry = end, 0.0, 0.0
            else:
                s = (t - t0) / span
                ry = start + delta * s * s * (3.0 - 2.0 * s)
                dry = 6.0 * delta * s * (1.0 - s) / span
                ddry = 6.0 * delta * (1.0 - 2.0 * s) / span2
            t0, t1, start, end, span, delta, span2, up_to, from_ = cz
            if t <= up_to:
                rz, drz, ddrz = start, 0.0, 0.0
            elif t >= from_:
                rz, drz, ddrz = end, 0.0, 0.0
            else:
                s = (t - t0) / span
                rz = start + delta * s * s * (3.0 - 2.0 * s)
                drz = 6.0 * delta * s * (1.0 - s) / span
                ddrz = 6.0 * delta * (1.0 - 2.0 * s) / span2
            thrust = self.hover_thrust
            if tilt:
                thrust /= max(math.cos(phi) * math.cos(theta), 0.5)
        ax, bx, kdx, kpx, ay, by, kdy, kpy, az, bz, kdz, kpz = self._gains
        ex, ey, ez = rx - phi, ry - theta, rz - psi
        dex, dey, dez = drx - phi_dot, dry - theta_dot, drz - psi_dot
        zx = ax * ex + bx * dex
        zy = ay * ey + by * dey
        zz = az * ez + bz * dez
        znorm = _sqrt(zx * zx + zy * zy + zz * zz)
        if mode == 0 or znorm == 0.0:
            ux = uy = uz = 0.0
        else:
            scale = rho / (epsilon if (mode == 2 and znorm < epsilon) else znorm)
            ux, uy, uz = scale * zx, scale * zy, scale * zz
        vx = ddrx + kdx * dex + kpx * ex + ux
        vy = ddry + kdy * dey + kpy * ey + uy
        vz = ddrz + kdz * dez + kpz * ez + uz
        if exact:
            tau_x, tau_y, tau_z = self._exact(phi, theta, phi_dot, theta_dot, psi_dot, vx, vy, vz)
        else:
            tau_x, tau_y, tau_z = ix * vx, iy * vy, iz * vz
        # mix(), written out (the same operations)
        b, k, db, lo, hi = self._mixer
        total = thrust / b
        yaw = tau_z / k
        roll = tau_x / db
        pitch = tau_y / db
        s13 = 0.5 * (total + yaw)
        s24 = 0.5 * (total - yaw)
        s1, s2, s3, s4 = 0.5 * (s13 + pitch), 0.5 * (s24 + roll), 0.5 * (s13 - pitch), 0.5 * (s24 - roll)
        n_sat = 0
        if s1 <= lo:
            s1 = lo
            n_sat += 1
        elif s1 >= hi:
            s1 = hi
            n_sat += 1
        if s2 <= lo:
            s2 = lo
            n_sat += 1
        elif s2 >= hi:
            s2 = hi
            n_sat += 1
        if s3 <= lo:
            s3 = lo
            n_sat += 1
        elif s3 >= hi:
            s3 = hi
            n_sat += 1
        if s4 <= lo:
            s4 = lo
            n_sat += 1
        elif s4 >= hi:
            s4 = hi
            n_sat += 1
        return (_sqrt(s1), _sqrt(s2), _sqrt(s3), _sqrt(s4), rx, ry, rz, drx, dry, drz, ex, ey, ez,
                dex, dey, dez, tau_x, tau_y, tau_z, thrust, ux, uy, uz, zx, zy, zz, znorm,
                float(n_sat))

    def _exact(self, phi: float, theta: float, dphi: float, dtheta: float, dpsi: float,
               vx: float, vy: float, vz: float) -> tuple[float, float, float]:
        """M(Theta) v + N(Theta, Theta_dot) with the controller's inertia estimates."""
        p = self.params
        sf, cf = math.sin(phi), math.cos(phi)
        st, ct = math.sin(theta), math.cos(theta)
        # T_omega v and omega = T_omega Theta_dot (inverse of eq. 8)
        mx, my, mz = vx - st * vz, cf * vy + sf * ct * vz, -sf * vy + cf * ct * vz
        wp = dphi - st * dpsi
        wq = cf * dtheta + sf * ct * dpsi
        wr = -sf * dtheta + cf * ct * dpsi
        # T_omega_dot Theta_dot
        ap = -ct * dtheta * dpsi
        aq = -sf * dphi * dtheta + cf * ct * dphi * dpsi - sf * st * dtheta * dpsi
        ar = -cf * dphi * dtheta - sf * ct * dphi * dpsi - cf * st * dtheta * dpsi
        ix, iy, iz = p.Ix, p.Iy, p.Iz
        return (ix * (mx + ap) + (iz - iy) * wq * wr,
                iy * (my + aq) + (ix - iz) * wp * wr,
                iz * (mz + ar) + (iy - ix) * wp * wq)
