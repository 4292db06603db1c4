"""The default scenario in the direct engine: tracking, parasitic motion, chattering."""

from __future__ import annotations

import ast
import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quadfmu.cli import main
from quadfmu.engine import COLUMNS, simulate_direct
from quadfmu.models.errors import ParameterError, SimulationError
from quadfmu.models.scenario import Scenario
from quadfmu.studies.design import rho_bound
from quadfmu.studies.metrics import compute_metrics

ROOT = Path(__file__).resolve().parents[2]
CORE_MODULES = ("models/errors", "models/params", "models/plant", "models/controller",
                "models/trajectory", "models/wind", "models/scenario", "engine", "interrupt",
                "results/__init__", "results/table", "results/recorder")
"""The direct engine and what it records with: the standard library only. The writers
(results/files.py) bring numpy and pyarrow, and only a run that writes a file imports them."""


@pytest.fixture(scope="module")
def runs():
    out = {}
    for mode in (0, 1, 2):
        sc = Scenario().with_overrides({"controller.robust_mode": mode})
        out[mode] = (sc, simulate_direct(sc))
    return out


@pytest.fixture(scope="module")
def metrics(runs):
    return {mode: compute_metrics(res, sc) for mode, (sc, res) in runs.items()}


def test_time_grid_comes_from_an_integer_counter(runs):
    _, res = runs[2]
    t = res.array("time")
    assert len(t) == 10_001
    assert np.array_equal(t, np.arange(10_001) * 1e-3)
    assert res.names == COLUMNS


def test_default_robust_term_tracks_the_pitch_reference(metrics):
    m = metrics[2]
    assert m.rms_theta_error <= 0.002
    assert m.rms_theta_error <= 0.25 * metrics[0].rms_theta_error
    assert m.max_abs_phi < 0.002 and m.max_abs_psi < 0.002
    assert not m.diverged and m.saturation_share == 0.0


def test_boundary_layer_does_not_chatter_but_the_switching_law_does(metrics):
    assert metrics[2].chattering_index <= 1.5 * metrics[0].chattering_index
    assert metrics[1].chattering_index > 100 * metrics[2].chattering_index


def test_the_default_design_also_holds_under_jacobi_exchange(metrics):
    # Jacobi (libcosim, FMPy's container) adds one step of delay to every connection
    sc = Scenario()
    m = compute_metrics(simulate_direct(sc, algorithm="jacobi"), sc)
    assert m.rms_theta_error <= 0.002 and m.max_abs_phi < 0.002 and m.max_abs_psi < 0.002
    assert m.chattering_index <= 1.5 * metrics[0].chattering_index
    assert m.saturation_share == 0.0
    # while rho = 30, smooth under Gauss-Seidel, chatters against its limits under Jacobi
    hot = sc.with_overrides({"controller.rho": 30})
    gs = compute_metrics(simulate_direct(hot), hot)
    jac = compute_metrics(simulate_direct(hot, algorithm="jacobi"), hot)
    assert gs.chattering_index <= 1.5 * metrics[0].chattering_index
    assert jac.chattering_index > 100 * metrics[0].chattering_index and jac.saturation_share > 0


def test_default_rho_satisfies_the_bound_of_eq_35():
    bound = rho_bound()
    assert 0.0 < bound.lam < 1.0
    assert bound.rho_min <= Scenario().controller.rho
    # and it is a bound that reacts to the disturbance: ten times the torques, a higher rho
    big = Scenario().with_overrides({"wind.tau_step_y": 1.0, "wind.tau_pulse_amp_x": 0.5,
                                     "wind.tau_sin_amp_z": 0.2})
    assert rho_bound(big).rho_min > bound.rho_min + 1.0


def test_controller_and_wind_columns_are_held_values_computed_at_the_previous_point(runs):
    # row k+1 holds the controller output computed at t_k from the plant's row k
    _, res = runs[2]
    theta = res.array("plant.theta")
    err = res.array("controller.e_theta")
    ref = res.array("controller.theta_ref")
    np.testing.assert_allclose(err[1:], ref[1:] - theta[:-1], atol=1e-15)
    assert res.column("wind.tau_wind_y")[5001] == 0.1  # the step at t = 5 s, applied over [5, 5.001]
    assert res.column("wind.tau_wind_y")[5000] == 0.0


def test_bad_stop_time_and_divergence_are_reported(tmp_path):
    with pytest.raises(ParameterError, match="whole number"):
        simulate_direct(stop_time=1.0005, step=1e-3)
    # An absurd robust gain at a coarse step drives the loop unstable: the run stops with
    # the component and time named, and what was computed is kept.
    sc = Scenario().with_overrides({"controller.rho": 1e4, "controller.robust_mode": 2,
                                    "controller.Omega_max": 1e9})
    with pytest.raises(SimulationError) as info:
        simulate_direct(sc, stop_time=10.0, step=0.02)
    assert "at t =" in str(info.value)
    assert info.value.result is not None and len(info.value.result) > 1


def test_cli_writes_csv_with_component_columns(tmp_path):
    out = tmp_path / "r.csv"
    rc = main(["simulate", "--engine", "direct", "--stop-time", "0.5", "--output", str(out),
               "--param", "controller.robust_mode=0", "--param", "plant.Iy=0.2", "--quiet"])
    assert rc == 0
    with out.open() as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert header[0] == "time" and "plant.theta" in header and "controller.theta_ref" in header
    assert "controller.Omega1" in header and "wind.tau_wind_y" in header
    assert len(rows) == 502
    u = [float(r[header.index("controller.u_theta")]) for r in rows[1:]]
    assert max(map(abs, u)) == 0.0  # robust_mode = 0 took effect


def test_cli_refuses_an_unknown_parameter_with_the_known_ones(tmp_path, capsys):
    rc = main(["simulate", "--engine", "direct", "--stop-time", "0.1", "--quiet",
               "--output", str(tmp_path / "r.csv"), "--param", "controller.rhoo=3"])
    assert rc == 2  # bad input
    err = capsys.readouterr().err
    assert "rhoo" in err and "robust_mode" in err and "epsilon" in err
    rc = main(["simulate", "--engine", "direct", "--stop-time", "0.1", "--quiet",
               "--output", str(tmp_path / "r.csv"), "--param", "rotor.x=3"])
    assert rc == 2 and "plant, controller, wind" in capsys.readouterr().err


def _imports(path: Path) -> set[str]:
    """Modules imported at module level (a function may import numpy lazily for analysis,
    like Result.array; the subprocess check below shows the run itself loads none)."""
    tree = ast.parse(path.read_text())
    names = set()
    for node in tree.body:
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_core_runtime_imports_only_the_standard_library():
    for mod in CORE_MODULES:
        third_party = {n for n in _imports(ROOT / "quadfmu" / f"{mod}.py")
                       if n != "quadfmu" and n not in sys.stdlib_module_names}
        assert not third_party, f"quadfmu/{mod}.py imports {third_party}"
    code = ("import sys, quadfmu.engine as e; from quadfmu.results import Recorder; "
            "e.simulate_direct(stop_time=0.01); "
            "e.simulate_direct(stop_time=0.01, recorder=Recorder(chunk_rows=3), record=['plant.theta']); "
            "bad = [m for m in ('numpy', 'pyarrow', 'scipy', 'fmpy', 'pythonfmu', 'matplotlib') "
            "if m in sys.modules]; print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]"
