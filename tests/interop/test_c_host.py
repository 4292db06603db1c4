"""Our plant FMU in a non-Python host: tests/interop/c_host/fmi2_host.c, compiled here, runs it
with the interpreter library preloaded and gives FMPy's results to 1e-12."""

from __future__ import annotations

import os
import shutil
import subprocess
import sysconfig
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description

from quadfmu.fmi.master import simulate_open_loop

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "c_host" / "fmi2_host.c"
OUTPUTS = ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot", "p", "q", "r",
           "x", "y", "z", "vx", "vy", "vz")
INPUTS = {"Omega1": 370.0, "Omega2": 354.0, "Omega3": 350.0, "Omega4": 352.0, "wind_x": 1.0,
          "wind_y": -0.5, "wind_z": 0.2, "tau_wind_x": 0.01, "tau_wind_y": 0.0, "tau_wind_z": -0.005}
PARAMETERS = {"Kdx": 0.3, "Kdy": 0.3, "Kdz": 0.3, "p0": 0.1}
"""Free flight (on_stand false) with drag and wind, so that every output moves."""


def libpython() -> Path:
    """The shared interpreter library (PythonFMU binaries leave the Py_* symbols unresolved)."""
    libdir = Path(sysconfig.get_config_var("LIBDIR") or "")
    name = sysconfig.get_config_var("LDLIBRARY") or ""
    shared = name.endswith(".so") or ".so." in name
    if not shared or not (libdir / name).is_file():
        pytest.fail(f"no shared libpython ({libdir / name}): PythonFMU needs one in a C host")
    return libdir / name


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        pytest.skip("no C compiler (cc, gcc or clang)")
    exe = tmp_path_factory.mktemp("c_host") / "fmi2_host"
    subprocess.run([cc, "-O2", "-std=c99", "-Wall", "-o", str(exe), str(SOURCE), "-ldl"],
                   check=True, capture_output=True, text=True)
    return exe


@pytest.fixture(scope="module")
def plant(built, tmp_path_factory) -> tuple[Path, object]:
    folder = Path(extract(str(built.fmus["plant"]), unzipdir=str(tmp_path_factory.mktemp("plant"))))
    return folder, read_model_description(str(folder))


def command(host: Path, plant: tuple[Path, object], csv: Path, inputs: dict[str, float]) -> list[str]:
    folder, md = plant
    vr = {v.name: v.valueReference for v in md.modelVariables}
    cmd = [str(host), str(folder), md.coSimulation.modelIdentifier, md.guid, "1", "0.001", str(csv),
           "--outputs", ",".join(str(vr[n]) for n in OUTPUTS), "--names", ",".join(OUTPUTS),
           "--set-bool", f"{vr['on_stand']}=0", "--logging"]
    for name, value in PARAMETERS.items():
        cmd += ["--set", f"{vr[name]}={value!r}"]
    for name, value in inputs.items():
        cmd += ["--input", f"{vr[name]}={value!r}"]
    return cmd


def environment(preload: bool = True, pythonpath: bool = True) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONPATH")}
    if preload:
        env["LD_PRELOAD"] = str(libpython())
    if pythonpath:
        env["PYTHONPATH"] = sysconfig.get_paths()["purelib"]  # the venv's site-packages
    return env


def test_the_c_host_runs_our_plant_like_fmpy(host, plant, built, tmp_path):
    csv = tmp_path / "c_host.csv"
    proc = subprocess.run(command(host, plant, csv, INPUTS), env=environment(), capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert csv.read_text().splitlines()[0] == "time," + ",".join(OUTPUTS)
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    ref = simulate_open_loop(built.fmus["plant"], lambda t: INPUTS, 1.0, 1e-3,
                             parameters={**PARAMETERS, "on_stand": False})
    assert data.shape == (len(ref), 1 + len(OUTPUTS)) == (1001, 16)
    assert np.max(np.abs(data[:, 0] - ref.array("time"))) < 1e-12
    for j, name in enumerate(OUTPUTS, start=1):
        expected = ref.array(f"plant.{name}")
        assert np.max(np.abs(data[:, j] - expected)) < 1e-12, name
        assert np.ptp(expected) > 1e-4, name  # every output moves in this run


def test_the_plant_needs_only_its_own_resources_in_a_c_host(host, plant, tmp_path):
    """PythonFMU starts an interpreter of its own here; the FMU bundles pythonfmu and the
    runtime part of quadfmu, so no PYTHONPATH is needed for it."""
    csv = tmp_path / "bare.csv"
    proc = subprocess.run(command(host, plant, csv, INPUTS), env=environment(pythonpath=False),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert len(csv.read_text().splitlines()) == 1002


def test_without_the_preload_the_binary_does_not_load(host, plant, tmp_path):
    proc = subprocess.run(command(host, plant, tmp_path / "x.csv", INPUTS),
                          env=environment(preload=False), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "undefined symbol" in proc.stderr and "_Py" in proc.stderr


def test_an_fmu_error_reaches_the_c_hosts_logger_by_name(host, plant, tmp_path):
    proc = subprocess.run(command(host, plant, tmp_path / "nan.csv", {**INPUTS, "Omega2": float("nan")}),
                          env=environment(), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 3
    assert "[fmi2Error][logStatusError] fmi2_host: initialization: input Omega2 is not finite" in proc.stderr
    assert "fmi2ExitInitializationMode failed with status fmi2Fatal" in proc.stderr
