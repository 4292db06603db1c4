"""The design of a campaign: one point of the parameter space per run.

Every sampler draws points of the unit hypercube, and each parameter's distribution maps its
coordinate to a value through its inverse CDF. So a normal mass and a log-uniform ε fit any
sampler, and Sobol indices computed on the unit sample hold for the mapped values.

* ``random``: run ``i`` draws its coordinates from its own generator, seeded by
  ``numpy.random.SeedSequence([seed, i])``: a run's values depend on the campaign seed and
  its number only, not on how many runs there are or which worker runs it.
* ``lhs`` and ``sobol``: ``scipy.stats.qmc`` Latin hypercube and scrambled Sobol sequence,
  seeded by the campaign seed.
* ``saltelli``: SALib's Saltelli design (``SALib.sample.sobol``, first and total order,
  N (D + 2) runs for a base sample N), seeded by the campaign seed.
* ``grid``: the product of the axes, first axis slowest.

The ``seed`` column of a run is ``SeedSequence([seed, run])``'s first 32-bit word.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadfmu.studies.campaign.spec import CampaignSpec, Parameter

_TINY = 2.0**-53


@dataclass(frozen=True)
class Point:
    """One run of the design: its number, its seed and its parameter values."""

    run: int
    seed: int
    values: dict[str, Any]


def run_seed(seed: int, run: int) -> int:
    """The seed of run ``run`` of a campaign seeded ``seed`` (a 32-bit integer)."""
    return int(np.random.SeedSequence([seed, run]).generate_state(1, np.uint32)[0])


def unit_sample(spec: CampaignSpec) -> np.ndarray:
    """The design in the unit hypercube, one row per run (not for the grid)."""
    d = len(spec.parameters)
    if spec.sampler == "random":
        return np.array([np.random.Generator(np.random.PCG64(np.random.SeedSequence([spec.seed, i])))
                         .random(d) for i in range(spec.runs)]).reshape(spec.runs, d)
    if spec.sampler == "lhs":
        from scipy.stats import qmc

        return qmc.LatinHypercube(d, seed=np.random.default_rng(spec.seed)).random(spec.runs)
    if spec.sampler == "sobol":
        from scipy.stats import qmc

        with warnings.catch_warnings():  # balance properties want a power of 2; any n is allowed
            warnings.simplefilter("ignore", UserWarning)
            return qmc.Sobol(d, scramble=True, seed=np.random.default_rng(spec.seed)).random(spec.runs)
    if spec.sampler == "saltelli":
        from SALib.sample import sobol

        return sobol.sample(salib_problem(spec), spec.runs, calc_second_order=False,
                            scramble=True, seed=spec.seed)
    raise ValueError(f"no unit sample for the {spec.sampler} sampler")


def salib_problem(spec: CampaignSpec) -> dict[str, Any]:
    """SALib's problem: the parameters over the unit interval (their distributions map it)."""
    return {"num_vars": len(spec.parameters), "names": spec.names,
            "bounds": [[0.0, 1.0]] * len(spec.parameters)}


def value_of(p: Parameter, u: float) -> Any:
    """The parameter's value at coordinate ``u`` of the unit interval (its inverse CDF)."""
    u = min(max(float(u), _TINY), 1.0 - _TINY)
    if p.dist == "values":
        return p.values[min(int(u * len(p.values)), len(p.values) - 1)]
    if p.dist == "uniform":
        return p.low + u * (p.high - p.low)
    if p.dist == "log-uniform":
        return math.exp(math.log(p.low) + u * (math.log(p.high) - math.log(p.low)))
    if p.dist == "normal":
        from scipy.special import ndtri

        return p.mean + p.std * float(ndtri(u))
    if p.dist == "truncated-normal":
        from scipy.stats import truncnorm

        a, b = (p.low - p.mean) / p.std, (p.high - p.mean) / p.std
        return float(truncnorm.ppf(u, a, b, loc=p.mean, scale=p.std))
    if p.dist == "integers":
        span = int(p.high) - int(p.low)
        return int(p.low) + min(int(u * span), span - 1)
    raise ValueError(f"unknown distribution {p.dist!r}")


def design(spec: CampaignSpec) -> list[Point]:
    """Every run of the campaign, in run order."""
    if spec.sampler == "grid":
        axes = [p.grid_values() for p in spec.parameters]
        rows = [dict(zip(spec.names, combo)) for combo in itertools.product(*axes)]
    else:
        sample = unit_sample(spec)
        rows = [{p.name: value_of(p, u) for p, u in zip(spec.parameters, row)} for row in sample]
    return [Point(i, run_seed(spec.seed, i), _native(values, spec)) for i, values in enumerate(rows)]


def _native(values: dict[str, Any], spec: CampaignSpec) -> dict[str, Any]:
    out = {}
    for p in spec.parameters:
        v = values[p.name]
        if p.kind in ("Integer", "Enumeration"):
            v = int(v)
        elif p.kind == "Boolean":
            v = bool(v)
        elif p.kind == "Real":
            v = float(v)
        out[p.name] = v
    return out


def total_runs(spec: CampaignSpec) -> int:
    """How many runs the design has (saltelli: N (D + 2))."""
    if spec.sampler == "saltelli":
        return spec.runs * (len(spec.parameters) + 2)
    return spec.runs
