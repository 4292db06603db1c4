"""QuadrotorPlant.fmu: the 6-DOF quadrotor of the seed (eqs. 1-19), a thin adapter over
:class:`quadfmu.models.plant.Quadrotor`. Signals follow docs/interface.md."""

from __future__ import annotations

import math

from ..models import plant
from ..models.adapter import EULER, NED, ROTORS, CoreAdapter, Var, parameter_rows, per_axis, signal_rows
from ..models.params import PlantParams
from ..models.wind import SIGNALS as WIND_SIGNALS

_P = PlantParams()
MAX_SUBSTEPS = 1_000_000
"""Most RK4 substeps one fmi2DoStep may take (about 6 s of computing)."""
_HOVER = math.sqrt(_P.m * _P.g / (4.0 * _P.b))

_PARAMETERS = {
    "m": ("tunable", "kg", "Mass"),
    "g": ("tunable", "m/s2", "Gravity acceleration"),
    "d": ("tunable", "m", "Arm length, centre of mass to rotor axis"),
    "b": ("tunable", "N.s2/rad2", "Thrust coefficient, F_i = b Omega_i^2"),
    "k": ("tunable", "N.m.s2/rad2", "Rotor drag-torque coefficient, tau_i = k Omega_i^2"),
    "Jp": ("tunable", "kg.m2", "Rotor moment of inertia about its axis"),
    **per_axis(NED, ("I{a}", "tunable", "kg.m2", "Body inertia about {a}_B")),
    "Kdx": ("tunable", "N.s/m", "Translational drag along x_E, F_D = -K_D (v - W)"),
    "Kdy": ("tunable", "N.s/m", "Translational drag along y_E"),
    "Kdz": ("tunable", "N.s/m", "Translational drag along z_E"),
    "Kmx": ("tunable", "N.m.s/rad", "Rotational drag on the roll rate, tau_D = -K_m Theta_dot"),
    "Kmy": ("tunable", "N.m.s/rad", "Rotational drag on the pitch rate"),
    "Kmz": ("tunable", "N.m.s/rad", "Rotational drag on the yaw rate"),
    "on_stand": ("fixed", "", "True: centre of mass fixed (test stand, 3 DOF); false: 6 DOF"),
    "max_step": ("fixed", "s", "Largest internal RK4 step; it divides the communication step"),
    **per_axis(EULER, ("{a}0", "fixed", "rad", "Initial {axis} angle"),
               ("{rate}0", "fixed", "rad/s", "Initial body {axis} rate"), by_row=True),
    **per_axis(NED, ("{a}0", "fixed", "m", "Initial {dir} position"),
               ("v{a}0", "fixed", "m/s", "Initial {dir} velocity"), by_row=True),
    "tau_m": ("tunable", "s", "Motor time constant, dOmega/dt = (Omega_cmd - Omega)/tau_m; 0: no lag (the seed)"),
    "motor_Omega_min": ("tunable", "rad/s", "Lowest speed the motors reach"),
    "motor_Omega_max": ("tunable", "rad/s", "Highest speed the motors reach; 0: no limit"),
    "motor_slew_max": ("tunable", "rad/s2", "Largest rate of change of a rotor speed; 0: no limit"),
    **per_axis(ROTORS, ("eff{a}", "tunable", "1", "Effectiveness of rotor {a} from fault_time on (0..1)")),
    "fault_time": ("tunable", "s", "Time after the start of the run from which eff1..eff4 apply"),
    "drag_body_rates": ("tunable", "", "False: tau_D = -K_m Theta_dot (the contract); true: -K_m omega, dissipative at any attitude"),
}

VARIABLES = signal_rows("input", "continuous", per_axis(
    ROTORS, ("Omega{a}", "rad/s", "Speed of rotor {a} ({where}, {arm}, {spin} from above), >= 0")), _HOVER,
) + signal_rows("input", "continuous", WIND_SIGNALS, 0.0) + (
    Var("phi", "output", "continuous", None, "rad", "Roll angle (ZYX Euler)"),
    Var("theta", "output", "continuous", None, "rad", "Pitch angle (ZYX Euler), positive nose up"),
    Var("psi", "output", "continuous", None, "rad", "Yaw angle (ZYX Euler)"),
    Var("phi_dot", "output", "continuous", None, "rad/s", "Roll angle rate, Theta_dot = T_theta omega"),
    Var("theta_dot", "output", "continuous", None, "rad/s", "Pitch angle rate"),
    Var("psi_dot", "output", "continuous", None, "rad/s", "Yaw angle rate"),
) + signal_rows("output", "continuous", {
    **per_axis(EULER, ("{rate}", "rad/s", "Body {axis} rate")),
    **per_axis(NED, ("{a}", "m", "Position of the centre of mass, {dir}")),
    **per_axis(NED, ("v{a}", "m/s", "Velocity, {dir}")),
}) + parameter_rows(_P, _PARAMETERS)


class QuadrotorPlant(CoreAdapter):
    """Quadrotor rigid body, seed eqs. 1-19, quaternion attitude, fixed-step RK4."""

    VARIABLES = VARIABLES
    PARAMS = PlantParams
    CORE = plant.Quadrotor
    INPUTS = plant.INPUT_NAMES
    OUTPUTS = plant.OUTPUT_NAMES
    DESCRIPTION = ("6-DOF quadrotor (NED, ZYX Euler outputs, quaternion RK4) of 'Inverse dynamics "
                   "control for a 3DOF quadrotor'; on_stand fixes the centre of mass")

    def _initial_outputs(self, t: float, inputs: list[float]) -> tuple[float, ...]:
        return self.core.outputs()

    def _step(self, t: float, h: float, inputs: list[float]) -> tuple[float, ...]:
        self.core.step(h, inputs)
        return self.core.outputs()

    def _step_limit(self, step_size: float) -> str | None:
        if self._params_dirty or self.params is None:
            return None  # checked again once the parameters are applied
        n = math.ceil(step_size / self.params.max_step - 1e-9)
        if n > MAX_SUBSTEPS:
            return (f"communicationStepSize {step_size!r} s needs {n} RK4 substeps of at most max_step = "
                    f"{self.params.max_step!r} s, more than the {MAX_SUBSTEPS} one step may take")
        return None
