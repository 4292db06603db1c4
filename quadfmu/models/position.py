"""The outer translational loop of free flight: position -> thrust and attitude references.

The seed (section 3) closes the attitude loop only and names the next step: "the desired
trajectory is the horizontal position and the outer loop controller generates the attitude
references". This is that outer loop. Per sample at time t, with the measured position p and
velocity v (NED) and yaw psi:

1. **Reference.** The mission gives p_r, v_r, a_r (:mod:`quadfmu.models.trajectory`): hover,
   minimum-jerk waypoint segments, or a figure-eight.
2. **Desired acceleration** (PID with feed-forward), per axis i:
   a_d = a_r + k_p e + k_d e_dot + k_i int(e), e = p_r - p, e_dot = v_r - v.
   Anti-windup: the integral term k_i int(e) is clamped to +-``a_int_max``, and an axis stops
   integrating while its command is limited (conditional integration).
3. **Thrust vector** from eq. (15), m dv/dt = -T R e3 + m g e3 + K_D (W - v), solved for the
   force the rotors must give with the wind unknown (W = 0 in the model):
   u = T R e3 / m = g e3 - a_d - K_D_hat v / m.
   Limits: u_z in [T_min, T_max] / m; the horizontal part is scaled so that the tilt
   atan(|u_h| / u_z) <= ``tilt_max``, then again so that |u| <= T_max / m.
4. **Underactuated inversion** for the yaw psi: R e3 = u / |u| and T = m |u|. Rotating u by
   -psi, u' = Rz(-psi) u, the third column of Rz(-psi) R is [s_theta c_phi, -s_phi,
   c_theta c_phi] (seed eq. 1), so
   phi_c = atan2(-u'_y, sqrt(u'_x^2 + u'_z^2)), theta_c = atan2(u'_x, u'_z).
5. **Reference derivatives.** The IDC law (eq. 22) needs Theta_ref, its rate and its
   acceleration. phi_c and theta_c depend on the measured state, whose derivatives are not
   measured, so they are passed through a critically damped second-order command filter
   (natural frequency ``omega_f``):  r'' = omega_f^2 (c - r) - 2 omega_f r'.
   Its outputs r, r', r'' are exactly consistent (r' is the derivative of r, r'' that of
   r'), whatever the command does. The filter is discretised exactly for c held over the
   step (zero-order hold), so the sampled r and r' lie on one continuous trajectory.
   The yaw reference is the constant ``psi_ref`` with zero derivatives.

The state (three integrals, two filter states per filtered axis) advances in :meth:`step`
after the outputs of t are formed: sample and hold, like the other components.
docs/design.md derives and discusses the law.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .errors import InputError, ParameterError
from .params import G_STANDARD, check_finite
from .trajectory import FigureEight, PathSample, Vec3, WaypointPath

INPUT_NAMES = ("x", "y", "z", "vx", "vy", "vz", "psi")
"""The position controller's inputs (plant outputs), in the order of :meth:`PositionController.step`."""

COMMAND_NAMES = ("phi_cmd", "theta_cmd", "psi_cmd", "phi_cmd_dot", "theta_cmd_dot",
                 "psi_cmd_dot", "phi_cmd_ddot", "theta_cmd_ddot", "psi_cmd_ddot", "thrust_cmd")
"""The commands to the attitude controller: the first ten outputs, and the controller's
extra inputs (connected name -> name)."""

OUTPUT_NAMES = COMMAND_NAMES + (
    "x_ref", "y_ref", "z_ref", "vx_ref", "vy_ref", "vz_ref", "ax_ref", "ay_ref", "az_ref",
    "e_x", "e_y", "e_z", "ax_cmd", "ay_cmd", "az_cmd", "phi_raw", "theta_raw", "tilt_cmd",
    "tilt_limited", "thrust_limited")
"""The position controller's outputs, in the order :meth:`PositionController.step` returns them."""

MISSIONS = {0: "hover", 1: "waypoints", 2: "figure-eight"}
MAX_WAYPOINTS = 8
"""Waypoint slots of :class:`PositionParams` (flat parameters: wp1_x ... wp8_z)."""

DEFAULT_WAYPOINTS = ((2.0, 0.0, -1.0), (2.0, 2.0, -1.0), (0.0, 2.0, -1.0), (0.0, 0.0, -1.0))
"""The default mission: a 2 m square at 1 m altitude (NED z = -1 m), back to the origin."""

FLIGHT_KD = (0.55, 0.55, 3.2)
"""Translational drag K_D = diag(Kdx, Kdy, Kdz) of the Table 1 vehicle in flight (N.s/m),
derived in docs/design.md ("Translational drag"): rotor drag from blade flapping plus the
airframe's parasitic drag horizontally, rotor heave damping from blade-element momentum
theory vertically."""


def _waypoint_fields() -> dict[str, float]:
    out = {}
    for i in range(MAX_WAYPOINTS):
        point = DEFAULT_WAYPOINTS[i] if i < len(DEFAULT_WAYPOINTS) else (0.0, 0.0, -1.0)
        for axis, value in zip("xyz", point):
            out[f"wp{i + 1}_{axis}"] = value
    return out


@dataclass(frozen=True)
class _PositionBase:
    """Position controller and mission (see the module docstring)."""

    m: float = 4.493
    """Mass estimate (kg)."""
    g: float = G_STANDARD
    """Gravity estimate (m/s^2)."""
    Kdx: float = FLIGHT_KD[0]
    """Drag estimate along x_E (N.s/m): the feed-forward -K_D v / m of step 3."""
    Kdy: float = FLIGHT_KD[1]
    """Drag estimate along y_E (N.s/m)."""
    Kdz: float = FLIGHT_KD[2]
    """Drag estimate along z_E (N.s/m)."""
    kp_xy: float = 6.75
    """Horizontal position gain (1/s^2): a triple pole at -1.5 rad/s gives 3 (1.5)^2."""
    kd_xy: float = 4.5
    """Horizontal velocity gain (1/s): 3 (1.5)."""
    ki_xy: float = 3.375
    """Horizontal integral gain (1/s^3): (1.5)^3."""
    kp_z: float = 27.0
    """Vertical position gain (1/s^2): a triple pole at -3 rad/s gives 3 (3)^2."""
    kd_z: float = 9.0
    """Vertical velocity gain (1/s): 3 (3)."""
    ki_z: float = 27.0
    """Vertical integral gain (1/s^3): (3)^3."""
    a_int_max: float = 3.0
    """Bound on each axis's integral term k_i int(e) (m/s^2), the anti-windup clamp."""
    tilt_max: float = 0.35
    """Largest commanded tilt of the thrust from the vertical (rad), about 20 deg."""
    thrust_min: float = 8.8
    """Smallest commanded total thrust (N): 0.2 m g."""
    thrust_max: float = 88.0
    """Largest commanded total thrust (N): 2 m g, leaving the mixer room for the torques."""
    omega_f: float = 20.0
    """Natural frequency of the critically damped reference filter of phi and theta (rad/s)."""
    psi_ref: float = 0.0
    """Yaw reference (rad), constant."""
    mission: int = 1
    """0: hover at the start point; 1: the waypoints; 2: a figure-eight about the start point."""
    x_start: float = 0.0
    """Start (and hover) point, north (m)."""
    y_start: float = 0.0
    """Start point, east (m)."""
    z_start: float = -1.0
    """Start point, down (m): -1 m is 1 m altitude."""
    t_start: float = 2.0
    """Time the mission leaves the start point (s)."""
    v_max: float = 1.0
    """Speed bound of the waypoint segments (m/s)."""
    a_max: float = 1.0
    """Acceleration bound of the waypoint segments (m/s^2)."""
    n_waypoints: int = len(DEFAULT_WAYPOINTS)
    """Number of waypoints used (0 to 8), flown in order from the start point."""

    def __post_init__(self) -> None:
        _check(self)


_WAYPOINT_DEFAULTS = _waypoint_fields()

PositionParams = dataclasses.make_dataclass(
    "PositionParams",
    [(name, float, dataclasses.field(default=value)) for name, value in _WAYPOINT_DEFAULTS.items()]
    + [("fig8_amplitude", float, dataclasses.field(default=2.0)),
       ("fig8_period", float, dataclasses.field(default=12.0)),
       ("fig8_laps", float, dataclasses.field(default=1.0)),
       ("fig8_ramp", float, dataclasses.field(default=3.0))],
    bases=(_PositionBase,), frozen=True)
PositionParams.__module__ = __name__
PositionParams.__doc__ = (
    "Parameters of :class:`PositionController`: the law, its limits and the mission. Flat and "
    "SI like every FMU parameter: waypoint i is (wp<i>_x, wp<i>_y, wp<i>_z) in NED (m); the "
    "figure-eight has amplitude fig8_amplitude (m, half its length), period fig8_period (s) "
    "per lap, fig8_laps laps, and fig8_ramp (s) of smooth speed-up and slow-down.")


def _check(p) -> None:  # noqa: ANN001 (a PositionParams)
    check_finite(p)
    positive = ("m", "g", "kp_xy", "kd_xy", "kp_z", "kd_z", "a_int_max", "tilt_max", "thrust_max",
                "omega_f", "v_max", "a_max", "fig8_amplitude", "fig8_period", "fig8_laps")
    for name in positive:
        if getattr(p, name) <= 0.0:
            raise ParameterError(f"position parameter {name} must be > 0, got {getattr(p, name)!r}")
    for name in ("Kdx", "Kdy", "Kdz", "ki_xy", "ki_z", "thrust_min", "fig8_ramp"):
        if getattr(p, name) < 0.0:
            raise ParameterError(f"position parameter {name} must be >= 0, got {getattr(p, name)!r}")
    if not p.tilt_max < 0.5 * math.pi:
        raise ParameterError(f"position parameter tilt_max must be below pi/2, got {p.tilt_max!r}")
    if not p.thrust_min < p.thrust_max:
        raise ParameterError("position parameters need thrust_min < thrust_max, got "
                             f"{p.thrust_min!r} and {p.thrust_max!r}")
    if p.mission not in MISSIONS:
        raise ParameterError(f"position parameter mission must be one of {dict(MISSIONS)}, got {p.mission!r}")
    if not 0 <= p.n_waypoints <= MAX_WAYPOINTS:
        raise ParameterError(f"position parameter n_waypoints must be 0 to {MAX_WAYPOINTS}, "
                             f"got {p.n_waypoints!r}")
    if p.fig8_laps * p.fig8_period < p.fig8_ramp:
        raise ParameterError("position parameters: fig8_laps * fig8_period must be at least fig8_ramp "
                             "(two ramps of fig8_ramp cover one period's worth of phase)")


def mission_path(p: PositionParams) -> WaypointPath | FigureEight:
    """The reference path of the parameters' mission."""
    start: Vec3 = (p.x_start, p.y_start, p.z_start)
    if p.mission == 2:
        return FigureEight(p.t_start, start, p.fig8_amplitude, p.fig8_period, p.fig8_laps, p.fig8_ramp)
    points = [start]
    if p.mission == 1:
        points += [(getattr(p, f"wp{i}_x"), getattr(p, f"wp{i}_y"), getattr(p, f"wp{i}_z"))
                   for i in range(1, p.n_waypoints + 1)]
    return WaypointPath.timed(p.t_start, tuple(points), p.v_max, p.a_max)


def thrust_attitude(u: Vec3, psi: float) -> tuple[float, float, float]:
    """Step 4 of the module docstring: (|u|, phi, theta) with R(phi, theta, psi) e3 = u / |u|."""
    ux, uy, uz = u
    c, s = math.cos(psi), math.sin(psi)
    px, py = c * ux + s * uy, -s * ux + c * uy
    return (math.sqrt(ux * ux + uy * uy + uz * uz), math.atan2(-py, math.sqrt(px * px + uz * uz)),
            math.atan2(px, uz))


def limit_thrust_vector(u: Vec3, p: PositionParams) -> tuple[Vec3, bool, bool]:
    """Step 3's limits: (u limited, tilt limited?, vertical thrust limited?)."""
    ux, uy, uz = u
    lo, hi = p.thrust_min / p.m, p.thrust_max / p.m
    z_limited = not lo <= uz <= hi
    uz = min(max(uz, lo), hi)
    horiz = math.sqrt(ux * ux + uy * uy)
    cap = min(uz * math.tan(p.tilt_max), math.sqrt(max(hi * hi - uz * uz, 0.0)))
    tilt_limited = horiz > cap
    if tilt_limited:
        scale = cap / horiz
        ux, uy = ux * scale, uy * scale
    return (ux, uy, uz), tilt_limited, z_limited


def filter_step(r: float, dr: float, c: float, w: float, h: float) -> tuple[float, float]:
    """Exact step of r'' = w^2 (c - r) - 2 w r' over h with c held: with e = r - c,
    e(h) = exp(-w h) ((1 + w h) e + h r'), r'(h) = exp(-w h) (-w^2 h e + (1 - w h) r')."""
    e = r - c
    decay = math.exp(-w * h)
    wh = w * h
    return c + decay * ((1.0 + wh) * e + h * dr), decay * (-w * wh * e + (1.0 - wh) * dr)


class PositionController:
    """The law of the module docstring; its state is three integrals and the filter states."""

    def __init__(self, params: PositionParams | None = None) -> None:
        self.params = params if params is not None else PositionParams()
        self.path = mission_path(self.params)
        self.reset()

    def reset(self) -> None:
        self._integral = [0.0, 0.0, 0.0]
        self._filter = [0.0, 0.0, 0.0, 0.0]  # phi, phi_dot, theta, theta_dot
        self._primed = False

    def get_state(self) -> tuple[float, ...]:
        return tuple(self._integral) + tuple(self._filter) + (float(self._primed),)

    def set_state(self, state: tuple[float, ...] | list[float]) -> None:
        if len(state) != 8:
            raise InputError(f"position controller state needs 8 values, got {len(state)}")
        self._integral = [float(v) for v in state[:3]]
        self._filter = [float(v) for v in state[3:7]]
        self._primed = bool(state[7])

    def reference(self, t: float) -> PathSample:
        return self.path(t)

    def initial(self, t: float, inputs: tuple[float, ...] | list[float]) -> tuple[float, ...]:
        """The outputs at the start time, with the filters set at rest on the first command
        (so a run that starts in hover starts in equilibrium); the integrals stay at zero."""
        self._primed = False
        return self._evaluate(t, inputs)[0]

    def step(self, t: float, h: float, inputs: tuple[float, ...] | list[float]) -> tuple[float, ...]:
        """The outputs at t from the inputs at t (held over the step), then the state to t + h."""
        outputs, e, limited, phi_c, theta_c = self._evaluate(t, inputs)
        p = self.params
        gains = (p.ki_xy, p.ki_xy, p.ki_z)
        for i in range(3):
            if gains[i] > 0.0 and not limited[i]:
                value = self._integral[i] + e[i] * h
                bound = p.a_int_max / gains[i]
                self._integral[i] = min(max(value, -bound), bound)
        f = self._filter
        f[0], f[1] = filter_step(f[0], f[1], phi_c, p.omega_f, h)
        f[2], f[3] = filter_step(f[2], f[3], theta_c, p.omega_f, h)
        return outputs

    def _evaluate(self, t: float, inputs: tuple[float, ...] | list[float]):
        if not math.isfinite(sum(inputs)):
            for name, value in zip(INPUT_NAMES, inputs):
                if not math.isfinite(value):
                    raise InputError(f"position controller input {name} must be finite, got {value!r}")
        x, y, z, vx, vy, vz, psi = inputs
        p = self.params
        (xr, yr, zr), (vxr, vyr, vzr), (axr, ayr, azr) = self.path(t)
        e = (xr - x, yr - y, zr - z)
        ed = (vxr - vx, vyr - vy, vzr - vz)
        integ = self._integral
        ax = axr + p.kp_xy * e[0] + p.kd_xy * ed[0] + p.ki_xy * integ[0]
        ay = ayr + p.kp_xy * e[1] + p.kd_xy * ed[1] + p.ki_xy * integ[1]
        az = azr + p.kp_z * e[2] + p.kd_z * ed[2] + p.ki_z * integ[2]
        inv_m = 1.0 / p.m
        u = (-ax - p.Kdx * vx * inv_m, -ay - p.Kdy * vy * inv_m, p.g - az - p.Kdz * vz * inv_m)
        u, tilt_limited, z_limited = limit_thrust_vector(u, p)
        norm, phi_c, theta_c = thrust_attitude(u, psi)
        thrust = p.m * norm
        f = self._filter
        if not self._primed:
            f[0], f[1], f[2], f[3] = phi_c, 0.0, theta_c, 0.0
            self._primed = True
        w = p.omega_f
        ddphi = w * w * (phi_c - f[0]) - 2.0 * w * f[1]
        ddtheta = w * w * (theta_c - f[2]) - 2.0 * w * f[3]
        tilt = math.atan2(math.sqrt(u[0] * u[0] + u[1] * u[1]), u[2])
        outputs = (f[0], f[2], p.psi_ref, f[1], f[3], 0.0, ddphi, ddtheta, 0.0, thrust,
                   xr, yr, zr, vxr, vyr, vzr, axr, ayr, azr, e[0], e[1], e[2], ax, ay, az,
                   phi_c, theta_c, tilt, float(tilt_limited), float(z_limited))
        limited = (tilt_limited, tilt_limited, z_limited)
        return outputs, e, limited, phi_c, theta_c
