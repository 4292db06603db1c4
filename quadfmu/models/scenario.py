"""The default scenario (the seed's experiment) and ``component.name=value`` overrides.

Components are named ``plant``, ``controller`` and ``wind`` everywhere: in the SSP, in the
result columns, and in parameter overrides such as ``controller.robust_mode=0``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from quadfmu.models.errors import ParameterError
from quadfmu.models.params import ControllerParams, PlantParams, with_overrides
from quadfmu.models.wind import WindParams, default_scenario_wind

COMPONENTS = ("plant", "controller", "wind")

STOP_TIME = 10.0
"""Length of the default scenario (s)."""
STEP = 1e-3
"""Communication step of the default scenario (s), the seed's 1 ms."""


@dataclass(frozen=True)
class Scenario:
    """Parameters of the three components of one closed-loop run."""

    plant: PlantParams = field(default_factory=PlantParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    wind: WindParams = field(default_factory=default_scenario_wind)

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A copy with ``{"controller.rho": 10, ...}`` applied (values may be strings)."""
        per_component: dict[str, dict[str, Any]] = {c: {} for c in COMPONENTS}
        for key, value in overrides.items():
            comp, _, name = key.partition(".")
            if comp not in per_component or not name:
                raise ParameterError(
                    f"parameter {key!r} must be written component.name with component one of "
                    f"{', '.join(COMPONENTS)}")
            per_component[comp][name] = value
        changes = {}
        for comp, values in per_component.items():
            if values:
                try:
                    changes[comp] = with_overrides(getattr(self, comp), values)
                except ParameterError as err:
                    raise ParameterError(f"{comp}: {err}") from None
                except ValueError as err:  # a domain check of the parameter class
                    raise ParameterError(f"{comp}: {err}") from None
        return dataclasses.replace(self, **changes)

    def parameters(self) -> dict[str, Any]:
        """Every parameter as ``{"plant.m": 4.493, ...}``."""
        out: dict[str, Any] = {}
        for comp in COMPONENTS:
            params = getattr(self, comp)
            for f in dataclasses.fields(params):
                out[f"{comp}.{f.name}"] = getattr(params, f.name)
        return out


def parse_assignments(items: Iterable[str]) -> dict[str, str]:
    """``["controller.rho=10", ...]`` -> ``{"controller.rho": "10", ...}``."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise ParameterError(f"--param {item!r} must look like component.name=value")
        out[key.strip()] = value.strip()
    return out
