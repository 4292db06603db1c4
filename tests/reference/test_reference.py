"""Every shipped system through every engine gives the recorded results, bit for bit.

The references (tests/reference/manifest.json and the .npz files, see runs.py) were recorded
from the code of commit 201e367 by tests/reference/record.py, those of the systems with motors
and sensors from df42743, those of the observer-based law's systems (issue 28) from the commit
that added them. A change that is meant to keep
the results (a faster step, a new code path off by default) must pass these unchanged.
The stand (with and without motors and sensors) through the direct engine and the master
runs here; the 30 s flights, the containers and the other sensed runs are marked slow
(.ci/run runs them)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("quadfmu_reference_runs", HERE / "runs.py")
runs = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = runs
_spec.loader.exec_module(runs)

FAST = ("stand-direct-gauss-seidel", "stand-direct-jacobi", "stand-master-gauss-seidel",
        "stand_sensed-direct-gauss-seidel", "stand_observer-direct-gauss-seidel")


@pytest.mark.parametrize("name", [
    pytest.param(n, marks=() if n in FAST else pytest.mark.slow) for n in runs.RUNS])
def test_run_gives_the_recorded_bits(name, built, tmp_path):
    names, data = runs.run(name, built, tmp_path)
    problems = runs.compare(name, names, data)
    assert not problems, "\n".join(problems)


def test_every_run_has_its_reference_and_the_engines_agree():
    manifest = json.loads(runs.MANIFEST.read_text())
    assert set(manifest["runs"]) == set(runs.RUNS) and manifest["every"] == runs.EVERY
    for name, ref in manifest["runs"].items():
        with np.load(HERE / f"{name}.npz") as z:
            kept = z["rows"]
        assert kept.shape == ((ref["rows"] - 1) // runs.EVERY + 1, len(ref["columns"])), name
        assert np.array_equal(kept[:, 0], np.arange(0, ref["rows"], runs.EVERY) * 1e-3), name
    # the master reproduces the direct engine, and the containers the Jacobi engine, exactly
    by = manifest["runs"]
    for system in ("stand", "flight"):
        for alg in ("gauss-seidel", "jacobi"):
            assert by[f"{system}-master-{alg}"] == by[f"{system}-direct-{alg}"], (system, alg)
        box, jac = by[f"{system}-container"]["sha256"], by[f"{system}-direct-jacobi"]["sha256"]
        assert {c: jac[c] for c in box} == box, system
    assert by["stand_sensed-master-gauss-seidel"] == by["stand_sensed-direct-gauss-seidel"]
    for system, alg in (("stand_observer", "gauss-seidel"), ("stand_observer", "jacobi"),
                        ("flight_observer", "gauss-seidel")):
        assert by[f"{system}-master-{alg}"] == by[f"{system}-direct-{alg}"], (system, alg)


def test_a_changed_bit_is_found_and_located(built, tmp_path):
    names, data = runs.run("stand-direct-gauss-seidel", built, tmp_path)
    assert runs.compare("stand-direct-gauss-seidel", names, data) == []
    data = data.copy()
    k = names.index("plant.theta")
    data[5000, k] = np.nextafter(data[5000, k], np.inf)  # one ulp, at a recorded row
    problems = runs.compare("stand-direct-gauss-seidel", names, data)
    assert "plant.theta" in problems[0] and "t = 5.0 s" in problems[1], problems
    data[5000, k] = np.nextafter(data[5000, k], -np.inf)
    data[5001, k] = np.nextafter(data[5001, k], np.inf)  # between the recorded rows: found by the hash alone
    problems = runs.compare("stand-direct-gauss-seidel", names, data)
    assert len(problems) == 2 and "between them" in problems[1], problems
