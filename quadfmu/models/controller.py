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
  eq. (38) (2): rho z/||z|| outside ||z|| < epsilon, rho z/epsilon inside. With per-axis
  layers (``epsilon_phi/theta/psi``), u_i = rho z_i / max(||z||, epsilon_i);
* ``robust_mode`` 3, the observer-based law: per axis an extended-state observer of the rate
  and the lumped disturbance (:class:`RateObserver`), driven by the measured rate and the
  acceleration the mixer commanded passed through the models of the motor lag and the
  measurement delay; the law uses its rate (predicted over the delay) in place of the
  measured one, subtracts its disturbance estimate and keeps the boundary layer (per axis,
  wide) for what it misses;
* mixer: the exact inverse of eqs. (13) and (16) from [thrust, tau_phi, tau_theta, tau_psi]
  to squared rotor speeds, each clipped to [Omega_min^2, Omega_max^2].

A and T are block diagonal (one 2x2 block per axis), so P is too and each block has the
closed form of :func:`lyapunov_2x2`.

Modes 0-2 keep no state. Mode 3 keeps the observer's; a second call at the same time (the
initialization's, then the first step's) recomputes that sample from the state before it.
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

_sqrt, _isfinite, _exp = math.sqrt, math.isfinite, math.exp
_STATE_VERSION = 1
_SAME_TIME = 1e-9
"""Two calls closer than 1e-9 max(1, |t|) are at the same time (the adapter's tolerance)."""


def observer_gains(bandwidth: float, h: float) -> tuple[float, float]:
    """(l1, l2) of :class:`RateObserver` putting both poles of its error dynamics at
    p = exp(-bandwidth h): the error obeys e_k = (I - L C) A e_k-1 with A = [[1, h], [0, 1]],
    C = [1, 0], whose characteristic polynomial is z^2 - (2 - l1 - l2 h) z + (1 - l1); so
    1 - l1 = p^2 and 2 - l1 - l2 h = 2 p."""
    p = _exp(-bandwidth * h)
    return 1.0 - p * p, (1.0 - p) * (1.0 - p) / h


class RateObserver:
    """The extended-state observer of robust_mode 3, for the three axes at once.

    Per axis, the law's model is theta_ddot = a + d: a, the acceleration applied, is the
    commanded one (what the mixer let through, tau_i / I_i) after the motor lag
    tau_m (a first-order lag, exact for a command held over the step), and d lumps
    everything else (model errors, wind torques, gyroscopic and drag torques, a failed
    rotor). The measured rate y_k is ``delay`` samples old, so the prediction uses the applied
    acceleration of ``delay`` samples earlier (a delay line). At each sample, with the step h:

        predict  w_p = w + h (a_old + d)
        correct  w = w_p + l1 (y - w_p),  d = d + l2 (y - w_p)     (:func:`observer_gains`)

    and the rate for the law is w predicted over the delay: w + h sum(a_j + d) over the line.
    The state is JSON-able (:meth:`get_state`)."""

    def __init__(self, bandwidth: float, tau_m: float, delay: int) -> None:
        self.bandwidth, self.tau_m, self.delay = bandwidth, tau_m, delay
        self._gains: tuple[float, float, float, float, float] | None = None  # h, l1, l2, decay, mean
        self.state: tuple | None = None
        """(t, w x3, d x3, lag output x3, commanded x3, line) after the last sample; None before."""
        self.before: tuple | None = None
        """The state before the last sample (a second call at its time starts from it)."""

    def _constants(self, h: float) -> tuple[float, float, float, float, float]:
        g = self._gains
        if g is None or g[0] != h:
            l1, l2 = observer_gains(self.bandwidth, h)
            tau = self.tau_m
            if tau > 0.0:
                decay = _exp(-h / tau)
                mean = tau / h * (1.0 - decay)  # mean over the step of the lag's free response
            else:
                decay = mean = 0.0
            g = self._gains = (h, l1, l2, decay, mean)
        return g

    def update(self, t: float, y: tuple[float, float, float]) -> tuple[float, ...]:
        """The sample at t with the measured rates ``y``: returns (w x3 predicted to now, d x3)."""
        state = self.state
        if state is not None and abs(t - state[0]) <= _SAME_TIME * max(1.0, abs(t)):
            state = self.before  # this sample again: from the state before it
        if state is None:  # the first sample: the rate as measured, nothing applied yet
            line = ((0.0, 0.0, 0.0),) * self.delay
            new = (t, y[0], y[1], y[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, line)
        else:
            t0, w1, w2, w3, d1, d2, d3, a1, a2, a3, c1, c2, c3, line = state
            h, l1, l2, decay, mean = self._constants(t - t0)
            # the lag over [t0, t] with the command c held: its mean and its end value
            m1, m2, m3 = c1 + (a1 - c1) * mean, c2 + (a2 - c2) * mean, c3 + (a3 - c3) * mean
            a1, a2, a3 = c1 + (a1 - c1) * decay, c2 + (a2 - c2) * decay, c3 + (a3 - c3) * decay
            if line:
                o1, o2, o3 = line[0]
                line = line[1:] + ((m1, m2, m3),)
            else:
                o1, o2, o3 = m1, m2, m3
            p1, p2, p3 = w1 + h * (o1 + d1), w2 + h * (o2 + d2), w3 + h * (o3 + d3)
            r1, r2, r3 = y[0] - p1, y[1] - p2, y[2] - p3
            new = (t, p1 + l1 * r1, p2 + l1 * r2, p3 + l1 * r3, d1 + l2 * r1, d2 + l2 * r2,
                   d3 + l2 * r3, a1, a2, a3, c1, c2, c3, line)
        self.before, self.state = state, new
        _, w1, w2, w3, d1, d2, d3 = new[:7]
        if new[13]:
            h = self._gains[0] if self._gains is not None else 0.0
            for o1, o2, o3 in new[13]:
                w1, w2, w3 = w1 + h * (o1 + d1), w2 + h * (o2 + d2), w3 + h * (o3 + d3)
        return w1, w2, w3, d1, d2, d3

    def lead(self) -> float:
        """The time the measurements are behind by (``delay`` steps of the last step)."""
        return self.delay * self._gains[0] if self._gains is not None else 0.0

    def command(self, c: tuple[float, float, float]) -> None:
        """The acceleration commanded at the last sample, held until the next."""
        st = self.state
        self.state = st[:10] + (c[0], c[1], c[2], st[13])

    def get_state(self) -> list:
        def dump(st):
            return None if st is None else list(st[:13]) + [[list(r) for r in st[13]]]
        return [dump(self.state), dump(self.before)]

    def set_state(self, state) -> None:
        def load(st):
            if st is None:
                return None
            if len(st) != 14 or len(st[13]) != self.delay:
                raise ValueError(f"observer state of {len(st)} entries and a line of "
                                 f"{len(st[13]) if len(st) == 14 else '?'}, expected 14 and {self.delay}")
            return tuple(float(v) for v in st[:13]) + (tuple(tuple(float(v) for v in r) for r in st[13]),)
        now, before = state
        self.state, self.before = load(now), load(before)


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
    """The controller: memoryless in time in robust_mode 0-2; in mode 3 the state of its
    observer (:meth:`get_state`)."""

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
        layers = (p.epsilon_phi, p.epsilon_theta, p.epsilon_psi)
        self._per_axis = (p.robust_mode == 3 or any(layers)) and p.robust_mode != 1
        """Per-axis layers: u_i = rho z_i / max(||z||, epsilon_i); else the single epsilon."""
        self._switches = (p.external_references, p.tilt_compensation, p.robust_mode, p.rho, p.epsilon,
                          p.exact_compensation, p.Ix, p.Iy, p.Iz, self._per_axis)
        self.epsilons = tuple(e if e > 0.0 else p.epsilon for e in layers)
        self.observer = RateObserver(p.observer_bandwidth, p.observer_tau_m, p.observer_delay_steps)

    def get_state(self) -> list:
        """The observer's state (robust_mode 3; unused otherwise), JSON-able."""
        return [_STATE_VERSION, self.observer.get_state()]

    def set_state(self, state) -> None:
        """Restore what :meth:`get_state` returned (possibly through JSON)."""
        try:
            version, observer = state
            if version != _STATE_VERSION:
                raise ValueError(f"state version {version!r}, expected {_STATE_VERSION}")
            self.observer.set_state(observer)
        except (TypeError, ValueError) as err:
            raise InputError(f"malformed controller state: {err}") from None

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
        external, tilt, mode, rho, epsilon, exact, ix, iy, iz, per_axis = self._switches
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
        if mode == 3:  # the observer's rates, predicted over the delay, and its disturbances
            phi_dot, theta_dot, psi_dot, dhx, dhy, dhz = self.observer.update(
                t, (phi_dot, theta_dot, psi_dot))
            lead = self.observer.lead()
            phi, theta, psi = phi + lead * phi_dot, theta + lead * theta_dot, psi + lead * psi_dot
        ax, bx, kdx, kpx, ay, by, kdy, kpy, az, bz, kdz, kpz = self._gains
        ex, ey, ez = rx - phi, ry - theta, rz - psi
        dex, dey, dez = drx - phi_dot, dry - theta_dot, drz - psi_dot
        zx = ax * ex + bx * dex
        zy = ay * ey + by * dey
        zz = az * ez + bz * dez
        znorm = _sqrt(zx * zx + zy * zy + zz * zz)
        if mode == 0 or znorm == 0.0:
            ux = uy = uz = 0.0
        elif per_axis:
            epx, epy, epz = self.epsilons
            ux = (rho / (epx if znorm < epx else znorm)) * zx
            uy = (rho / (epy if znorm < epy else znorm)) * zy
            uz = (rho / (epz if znorm < epz else znorm)) * zz
        else:
            scale = rho / (epsilon if (mode == 2 and znorm < epsilon) else znorm)
            ux, uy, uz = scale * zx, scale * zy, scale * zz
        if mode == 3:
            ux, uy, uz = ux - dhx, uy - dhy, uz - dhz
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
        if mode == 3:  # what the mixer let through, as accelerations: the observer's input
            self.observer.command((db * (s2 - s4) / ix, db * (s1 - s3) / iy,
                                   k * (s1 + s3 - s2 - s4) / iz))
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
