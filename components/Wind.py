"""Wind.fmu: wind velocity (mean, 1-cosine gust, Dryden turbulence) and body-axis
disturbance torques, a thin adapter over :class:`quadfmu.models.wind.WindGenerator`.

Sample and hold: the outputs after doStep(t, h) are the values at t, held over [t, t + h]
(the same rule as the controller's), and the random states then advance by h. All
randomness comes from one generator seeded by ``seed``; the FMU state includes it."""

from __future__ import annotations

from ..models import wind
from ..models.adapter import NED, CoreAdapter, parameter_rows, per_axis, signal_rows

_P = wind.default_scenario_wind()

_PARAMETERS = {
    "seed": ("fixed", "", "Seed of the one random generator of this FMU"),
    **per_axis(NED, ("wind_mean_{a}", "tunable", "m/s", "Mean wind, {dir}")),
    "gust_start": ("tunable", "s", "Start of the 1-cosine gust (MIL-F-8785C discrete gust)"),
    "gust_length": ("tunable", "s", "Rise time of the gust"),
    **per_axis(NED, ("gust_amp_{a}", "tunable", "m/s", "Gust amplitude, {dir}")),
    "turbulence_w20": ("fixed", "m/s", "Wind speed at 20 ft for Dryden turbulence (0: none; 7.7: light)"),
    "altitude": ("fixed", "m", "Altitude for the low-altitude Dryden forms (MIL-HDBK-1797)"),
    "airspeed_floor": ("fixed", "m/s", "Lower bound of the airspeed V in L/V (hover)"),
    **per_axis(NED, ("tau_const_{a}", "tunable", "N.m", "Constant disturbance torque about {a}_B"),
               ("tau_step_{a}", "tunable", "N.m", "Step torque about {a}_B, from tau_step_time_{a} on"),
               ("tau_step_time_{a}", "tunable", "s", "Time of the {a} step"),
               ("tau_sin_amp_{a}", "tunable", "N.m", "Amplitude of the {a} sinusoid"),
               ("tau_sin_freq_{a}", "tunable", "Hz", "Frequency of the {a} sinusoid"),
               ("tau_sin_phase_{a}", "tunable", "rad", "Phase of the {a} sinusoid"),
               ("tau_pulse_amp_{a}", "tunable", "N.m", "Peak of the {a} 1-cosine pulse"),
               ("tau_pulse_start_{a}", "tunable", "s", "Start of the {a} 1-cosine pulse"),
               ("tau_pulse_length_{a}", "tunable", "s", "Duration of the {a} 1-cosine pulse"),
               ("tau_noise_std_{a}", "fixed", "N.m", "Standard deviation of the {a} band-limited noise")),
    "tau_noise_bandwidth": ("fixed", "Hz", "Corner frequency of the torque noise"),
}

VARIABLES = signal_rows("output", "discrete", wind.SIGNALS) + parameter_rows(_P, _PARAMETERS)


class Wind(CoreAdapter):
    """Wind and disturbance-torque generator (MIL-F-8785C gust, Dryden turbulence)."""

    VARIABLES = VARIABLES
    PARAMS = wind.WindParams
    CORE = wind.WindGenerator
    INPUTS = ()
    OUTPUTS = wind.OUTPUT_NAMES
    DESCRIPTION = ("Wind velocity (mean, 1-cosine gust, Dryden turbulence) and body-axis "
                   "disturbance torques for the quadrotor FMUs")

    def _initial_outputs(self, t: float, inputs: list[float]) -> tuple[float, ...]:
        return self.core.output(t)

    def _step(self, t: float, h: float, inputs: list[float]) -> tuple[float, ...]:
        return self.core.step(t, h)
