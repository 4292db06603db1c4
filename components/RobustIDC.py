"""RobustIDC.fmu: the robust inverse dynamics attitude controller of the seed (eqs. 20-40),
a thin adapter over :class:`quadfmu.models.controller.RobustIDC`. Signals follow docs/interface.md.

At each communication point t_k it samples its inputs and holds its outputs, computed
from them, over [t_k, t_k+1]. In robust_mode 0-2 it has no state, so any communication step
works; in robust_mode 3 its observer's state is part of the FMU state, and the observer takes
the step from the communication points."""

from __future__ import annotations

from ..models import controller
from ..models.adapter import EULER, ROTORS, CoreAdapter, Var, parameter_rows, per_axis, signal_rows
from ..models.params import ControllerParams

_P = ControllerParams()

_PARAMETERS = {
    "m": ("tunable", "kg", "Controller's mass estimate (hover thrust m g)"),
    "g": ("tunable", "m/s2", "Controller's gravity estimate"),
    "d": ("tunable", "m", "Controller's arm-length estimate (mixer)"),
    "b": ("tunable", "N.s2/rad2", "Controller's thrust-coefficient estimate (mixer)"),
    "k": ("tunable", "N.m.s2/rad2", "Controller's drag-torque-coefficient estimate (mixer)"),
    "Ix": ("tunable", "kg.m2", "Controller's inertia estimate about x_B (M_hat = I_B, eq. 40)"),
    "Iy": ("tunable", "kg.m2", "Controller's inertia estimate about y_B"),
    "Iz": ("tunable", "kg.m2", "Controller's inertia estimate about z_B"),
    "omega_phi": ("tunable", "rad/s", "Roll error natural frequency, K_p = omega^2 (eq. 23)"),
    "omega_theta": ("tunable", "rad/s", "Pitch error natural frequency"),
    "omega_psi": ("tunable", "rad/s", "Yaw error natural frequency"),
    "zeta_phi": ("tunable", "1", "Roll error damping ratio, K_d = 2 zeta omega (eq. 23)"),
    "zeta_theta": ("tunable", "1", "Pitch error damping ratio"),
    "zeta_psi": ("tunable", "1", "Yaw error damping ratio"),
    "T_e": ("tunable", "1", "Weight of e in T of the Lyapunov equation A^T P + P A = -T (eq. 32)"),
    "T_edot": ("tunable", "1", "Weight of e_dot in T (eq. 32)"),
    "robust_mode": ("tunable", "", "0: no robust term; 1: switching law (eq. 33); 2: boundary layer (eq. 38); 3: observer-based (docs/design.md)"),
    "rho": ("tunable", "rad/s2", "Robust gain rho (eqs. 33, 35, 38)"),
    "epsilon": ("tunable", "1", "Boundary-layer thickness on ||z|| (eq. 38); z has the scaling of P, no unit"),
    "epsilon_phi": ("tunable", "1", "Roll boundary layer: u_phi = rho z_phi / max(||z||, epsilon_phi); 0: epsilon"),
    "epsilon_theta": ("tunable", "1", "Pitch boundary layer (0: epsilon)"),
    "epsilon_psi": ("tunable", "1", "Yaw boundary layer (0: epsilon)"),
    "observer_bandwidth": ("tunable", "rad/s", "robust_mode 3: the observer's poles, at exp(-bandwidth h)"),
    "observer_tau_m": ("tunable", "s", "robust_mode 3: the motor time constant the observer assumes"),
    "observer_delay_steps": ("fixed", "", "robust_mode 3: the measurement delay the observer assumes, in samples"),
    "exact_compensation": ("tunable", "", "False: M_hat = I_B, N_hat = 0 (eq. 40); true: exact M, N"),
    "tilt_compensation": ("tunable", "", "True: thrust m g / (cos phi cos theta); false: m g"),
    "external_references": ("tunable", "", "True: references, rates, accelerations and thrust from the *_cmd inputs (free flight); false: internal cubics and m g (the stand)"),
    "Omega_min": ("tunable", "rad/s", "Lower rotor-speed limit of the mixer"),
    "Omega_max": ("tunable", "rad/s", "Upper rotor-speed limit of the mixer"),
    **per_axis(EULER, ("{a}_t0", "tunable", "s", "{Axis} reference: start of the cubic segment"),
               ("{a}_t1", "tunable", "s", "{Axis} reference: end of the cubic segment"),
               ("{a}_start", "tunable", "rad", "{Axis} reference before {a}_t0"),
               ("{a}_end", "tunable", "rad", "{Axis} reference after {a}_t1")),
}

_OUTPUTS = {
    **per_axis(ROTORS, ("Omega{a}", "rad/s", "Rotor {a} ({where}) speed command")),
    "phi_ref": ("rad", "Roll reference"),
    "theta_ref": ("rad", "Pitch reference (third-order polynomial)"),
    "psi_ref": ("rad", "Yaw reference"),
    **per_axis(EULER, ("{a}_ref_dot", "rad/s", "{Axis} reference rate")),
    "e_phi": ("rad", "Roll error phi_ref - phi (eq. 24)"),
    "e_theta": ("rad", "Pitch error theta_ref - theta"),
    "e_psi": ("rad", "Yaw error psi_ref - psi"),
    **per_axis(EULER, ("e_{a}_dot", "rad/s", "{Axis} rate error")),
    "tau_phi": ("N.m", "Commanded roll torque u_T (eq. 21), before saturation"),
    "tau_theta": ("N.m", "Commanded pitch torque"),
    "tau_psi": ("N.m", "Commanded yaw torque"),
    "thrust": ("N", "Commanded total thrust"),
    "u_phi": ("rad/s2", "Robust term u, roll (eqs. 33/38; robust_mode 3: minus the disturbance estimate)"),
    "u_theta": ("rad/s2", "Robust term u, pitch"),
    "u_psi": ("rad/s2", "Robust term u, yaw"),
    "z_phi": ("1", "z = B^T P x, roll: a e + b e_dot (eq. 37)"),
    "z_theta": ("1", "z, pitch"),
    "z_psi": ("1", "z, yaw"),
    "z_norm": ("1", "||z||, compared with epsilon"),
    "n_saturated": ("1", "Number of rotors at a mixer limit (0-4)"),
}

_CALCULATED = {
    "a_phi": "Sliding-surface coefficient a, roll (eq. 37): P_12 of eq. (32)",
    "a_theta": "Sliding-surface coefficient a, pitch",
    "a_psi": "Sliding-surface coefficient a, yaw",
    "b_phi": "Sliding-surface coefficient b, roll (eq. 37): P_22 of eq. (32)",
    "b_theta": "Sliding-surface coefficient b, pitch",
    "b_psi": "Sliding-surface coefficient b, yaw",
}

_INPUTS = {
    **per_axis(EULER, ("{a}", "rad", "Measured {axis} angle"), ("{a}_dot", "rad/s", "Measured {axis} angle rate"),
               ("{a}_cmd", "rad", "Commanded {axis} reference (read with external_references)"),
               ("{a}_cmd_dot", "rad/s", "Rate of the commanded {axis} reference"),
               ("{a}_cmd_ddot", "rad/s2", "Acceleration of the commanded {axis} reference"), by_row=True),
    "thrust_cmd": ("N", "Commanded total thrust (read with external_references)"),
}

VARIABLES = (
    signal_rows("input", "continuous", _INPUTS, 0.0, {"thrust_cmd": _P.m * _P.g})
    + signal_rows("output", "discrete", _OUTPUTS)
    + tuple(Var(n, "calculatedParameter", "tunable", None, "1", d) for n, d in _CALCULATED.items())
    + parameter_rows(_P, _PARAMETERS)
)


class RobustIDC(CoreAdapter):
    """Robust inverse dynamics attitude control with a boundary layer, seed eqs. 20-40."""

    VARIABLES = VARIABLES
    PARAMS = ControllerParams
    CORE = controller.RobustIDC
    INPUTS = controller.INPUT_NAMES
    OUTPUTS = controller.OUTPUT_NAMES
    DESCRIPTION = ("Robust inverse dynamics attitude controller (Lyapunov robust term, boundary "
                   "layer) of 'Inverse dynamics control for a 3DOF quadrotor', with its mixer")

    def _calculated(self) -> dict[str, float]:
        return self.core.sliding_coefficients()

    def _initial_outputs(self, t: float, inputs: list[float]) -> tuple[float, ...]:
        return self.core.compute(t, *inputs)

    def _step(self, t: float, h: float, inputs: list[float]) -> tuple[float, ...]:
        return self.core.compute(t, *inputs)
