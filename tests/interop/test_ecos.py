"""Ecos (0.7.2, ``pip install ecospy tbb``: a C++ co-simulation engine nobody here wrote) runs
the stand's and the flight's SSP to within 1e-12 of the project's Jacobi master
(docs/interop.md, "Ecos").

Ecos is a Jacobi master that keeps time as a running sum and steps in a ``std::thread``; it
applies one named parameter set (``init(parameter_set=...)``, the CLI's ``--parameterSet``) and
none without a name. The systems' sets are named after the system (``stand``, ``flight``), one
name across the components. It is driven here through its Python API (its CSV writer keeps 6
decimals), every Real output read after every step. Ecos leaves each SSP it unpacked in the
temporary folder (``ecos_ssp_*``): each test gives it one of its own (``ecos_tmp``) and removes it.
"""

from __future__ import annotations

import ctypes
import importlib.metadata
import shutil
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from quadfmu.fmi.running.master import simulate_system
from quadfmu.fmi.shared.systems import SYSTEMS

STOP = 10.0
STEP = 1e-3


def _ecospy():
    """The ecospy module, with the tbb wheel's libtbb.so.12 loaded first (ecospy's library needs
    it and does not look in the tbb wheel); skips with the reason when either cannot be had."""
    try:
        dist = importlib.metadata.distribution("tbb")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("tbb is not installed (pip install tbb; the test extra has it)")
    lib = next((f for f in dist.files or () if f.name.startswith("libtbb.so.12")), None)
    if lib is None:
        pytest.skip("the tbb wheel has no libtbb.so.12 here")
    try:
        ctypes.CDLL(str(lib.locate()), mode=ctypes.RTLD_GLOBAL)
        import ecospy
    except ImportError as err:
        pytest.skip(f"ecospy cannot be imported: {err}")
    except OSError as err:
        pytest.skip(f"Ecos cannot load: {err}")
    return ecospy


@pytest.fixture
def ecos_tmp(tmp_path, monkeypatch):
    """A temporary folder of the test's own for Ecos (``TMPDIR``, which it reads when it unpacks),
    removed afterwards with what Ecos left in it. Not the shared one: a test on another worker
    would take this one's ``ecos_ssp_*`` for its own and remove it while this one runs."""
    folder = tmp_path / "ecos-tmp"
    folder.mkdir()
    monkeypatch.setenv("TMPDIR", str(folder))
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


def run_ecos(ssp: Path, parameter_set: str | None, columns: list[str], steps: int) -> np.ndarray:
    """Every ``component.name`` of ``columns`` after each of ``steps`` steps of Ecos."""
    ecospy = _ecospy()
    ids = [c.replace(".", "::", 1) for c in columns]
    rows: list[list[float]] = []

    class Recorder(ecospy.SimulationListener):
        def post(self, info):
            rows.append([sim.get_real(i) for i in ids])

    with ecospy.EcosSimulation(ssp_path=str(ssp), step_size=STEP) as sim:
        sim.add_listener("quadfmu", Recorder())
        sim.init(parameter_set=parameter_set)
        sim.step(steps)
        sim.terminate()
    return np.array(rows)


def outputs(built, system: str) -> list[str]:
    cols = []
    for comp in SYSTEMS[system].components:
        md = read_model_description(str(built.fmus[comp]))
        cols += [f"{comp}.{v.name}" for v in md.modelVariables
                 if v.causality == "output" and v.type == "Real"]
    return cols


@pytest.mark.parametrize("system", ["stand", "flight"])
def test_ecos_runs_the_system_as_our_jacobi_master_does(built, system, ecos_tmp):
    _ecospy()
    ssp = built.systems[system][0]
    columns = outputs(built, system)
    steps = round(STOP / STEP)
    got = run_ecos(ssp, SYSTEMS[system].name, columns, steps)
    master = simulate_system(ssp, stop_time=STOP, step=STEP, algorithm="jacobi")
    assert got.shape == (steps, len(columns))
    for j, name in enumerate(columns):
        want = master.array(name)[1:]
        scale = max(1.0, float(np.max(np.abs(want))))
        assert np.max(np.abs(got[:, j] - want)) <= 1e-12 * scale, name


@pytest.mark.parametrize("system", ["stand", "flight"])
def test_ecos_without_a_parameter_set_runs_the_system_right_too(built, system, ecos_tmp):
    """No name, no set applied (Ecos says nothing): the system's FMUs carry its values, so the
    run is still the system's (before, the flight flew nothing, 2 m and 0.54 rad off)."""
    _ecospy()
    ssp = built.systems[system][0]
    columns = outputs(built, system)
    steps = round(STOP / STEP)
    named = run_ecos(ssp, SYSTEMS[system].name, columns, steps)
    unnamed = run_ecos(ssp, None, columns, steps)
    assert np.array_equal(named, unnamed)
