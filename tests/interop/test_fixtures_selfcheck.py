"""Self-checks of the independent interop fixtures (third-party EulerPlant FMU and C host).

These tests validate the fixtures themselves against physics / closed-form results, so that
the fixtures can later be trusted as independent references for the project's plant and as
a non-Python host. Nothing here imports ``quadfmu``.
"""

from __future__ import annotations

import importlib.util
import math
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

HERE = Path(__file__).resolve().parent
C_HOST_SRC = HERE / "c_host" / "fmi2_host.c"

# contract defaults
M, G, D, B, K, JP = 4.493, 9.81, 0.38, 8.8e-5, 3.24e-6, 1.46e-3
IX, IY, IZ = 0.177, 0.177, 0.334
KM = 0.35
H = 1e-3

# rotor 1 faster than the others: moderate so that theta stays well below pi/2 after 1 s
OMEGA_PITCH = (370.0, 354.0, 354.0, 354.0)
OMEGA_HOVER = math.sqrt(M * G / (4.0 * B))


def _load_build_module():
    spec = importlib.util.spec_from_file_location("quadfmu_interop_thirdparty_build",
                                                  HERE / "thirdparty" / "build.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


build_mod = _load_build_module()


@pytest.fixture(scope="module")
def fmu_dirs(tmp_path_factory):
    """Build and unzip every variant once; {variant: (fmu_file, unzipped_dir)}."""
    base = tmp_path_factory.mktemp("eulerplant")
    out = {}
    for variant in build_mod.VARIANTS:
        fmu = build_mod.build_euler_plant(base / "fmus", variant=variant)
        assert fmu.name == f"EulerPlant_{variant}.fmu" and fmu.is_file()
        unzipped = Path(fmpy.extract(str(fmu), unzipdir=str(base / f"unzipped_{variant}")))
        out[variant] = (fmu, unzipped)
    yield out
    shutil.rmtree(base, ignore_errors=True)


def simulate(fmu_dir, stop, start_values, outputs, interval=H):
    # Simulating from the unzipped directory: fmpy does not extract anything under /tmp.
    return fmpy.simulate_fmu(str(fmu_dir), stop_time=stop, output_interval=interval,
                             start_values=dict(start_values), output=list(outputs))


def rotors(omegas):
    return {f"Omega{i + 1}": float(w) for i, w in enumerate(omegas)}


# ---------------------------------------------------------------------------------------
# correct variant: physics
# ---------------------------------------------------------------------------------------
def test_build_metadata(fmu_dirs):
    md = fmpy.read_model_description(str(fmu_dirs["correct"][1]))
    assert md.coSimulation.modelIdentifier == "EulerPlant"
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert outs == ["phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot", "p", "q", "r",
                    "x", "y", "z", "vx", "vy", "vz"]
    byname = {v.name: v for v in md.modelVariables}
    for name in ["Omega1", "Omega2", "Omega3", "Omega4", "wind_x", "wind_y", "wind_z",
                 "tau_wind_x", "tau_wind_y", "tau_wind_z"]:
        assert byname[name].causality == "input" and byname[name].type == "Real"
    for name, value in [("m", M), ("g", G), ("d", D), ("b", B), ("k", K), ("Jp", JP), ("Ix", IX),
                        ("Iy", IY), ("Iz", IZ), ("Kmx", KM), ("Kdx", 0.0)]:
        assert byname[name].causality == "parameter" and float(byname[name].start) == value
    assert byname["on_stand"].type == "Boolean" and byname["on_stand"].start in ("true", True)
    for variant, (_, d) in fmu_dirs.items():
        md_v = fmpy.read_model_description(str(d))
        assert f"variant: {variant})" in md_v.description


AFTER_A_RUN = """
import sys, zipfile
from pathlib import Path
import fmpy
sys.path.insert(0, sys.argv[1])
from build import build_euler_plant
fmpy.simulate_fmu(sys.argv[2], stop_time=0.002, output_interval=0.001)  # in process: PythonFMU's
print(sys.modules["pythonfmu"].__file__)                                # copy from its resources/
fmu = build_euler_plant(Path(sys.argv[3]), label="after_a_run", before_step="        pass\\n")
print(" ".join(n for n in zipfile.ZipFile(fmu).namelist() if n.startswith("binaries/linux64/")))
"""


def test_a_plant_built_after_an_fmu_ran_in_the_process_has_its_binary(fmu_dirs, tmp_path):
    """FMPy runs a PythonFMU FMU in the host's interpreter, which then holds the FMU's bundled
    copy of PythonFMU (no binaries) as ``pythonfmu``; the builder must not build with it."""
    proc = subprocess.run([sys.executable, "-c", AFTER_A_RUN, str(HERE / "thirdparty"),
                           str(fmu_dirs["correct"][0]), str(tmp_path)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    copy, binaries = proc.stdout.splitlines()[-2:]
    assert "resources" in Path(copy).parts  # the situation the test is about
    assert binaries == "binaries/linux64/EulerPlant.so"


def test_stand_pitch_nose_up_initial_acceleration_and_yaw_sign(fmu_dirs):
    outs = ["phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot", "p", "q", "r",
            "x", "y", "z", "vx", "vy", "vz"]
    res = simulate(fmu_dirs["correct"][1], 1.0, rotors(OMEGA_PITCH), outs)
    t = res["time"]
    assert len(t) == 1001 and abs(t[-1] - 1.0) < 1e-12
    # nose up: theta strictly increasing
    assert np.all(np.diff(res["theta"]) > 0.0)
    assert 0.1 < res["theta"][-1] < 1.2
    # initial pitch acceleration d*b*(O1^2 - O3^2)/Iy (from q at the first communication point)
    a0 = D * B * (OMEGA_PITCH[0] ** 2 - OMEGA_PITCH[2] ** 2) / IY
    assert res["q"][0] == 0.0
    assert res["q"][1] / H == pytest.approx(a0, rel=0.01)
    # rotor 1 (CCW) faster than 2 and 4 -> positive yaw torque -> positive yaw rate
    assert res["r"][-1] > 0.0 and res["psi_dot"][-1] > 0.0
    # on the stand the centre of mass does not move
    for name in ["x", "y", "z", "vx", "vy", "vz"]:
        assert np.all(res[name] == 0.0), name
    # Euler-rate outputs follow Theta_dot = T_theta omega
    phi, th = res["phi"], res["theta"]
    p, q, r = res["p"], res["q"], res["r"]
    np.testing.assert_allclose(res["phi_dot"], p + (np.sin(phi) * q + np.cos(phi) * r) * np.tan(th),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["theta_dot"], np.cos(phi) * q - np.sin(phi) * r, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["psi_dot"], (np.sin(phi) * q + np.cos(phi) * r) / np.cos(th),
                               rtol=0, atol=1e-12)


def test_initial_outputs_reflect_initial_conditions(fmu_dirs):
    sv = {"phi0": 0.1, "theta0": -0.2, "psi0": 0.3, "p0": 0.4, "q0": -0.5, "r0": 0.6}
    res = simulate(fmu_dirs["correct"][1], 0.002, sv, ["phi", "theta", "psi", "p", "q", "r", "psi_dot"])
    for name in ["phi", "theta", "psi", "p", "q", "r"]:
        assert res[name][0] == sv[name + "0"], name
    expected = (math.sin(0.1) * -0.5 + math.cos(0.1) * 0.6) / math.cos(-0.2)
    assert res["psi_dot"][0] == pytest.approx(expected, rel=1e-14)


def test_free_flight_hover_keeps_altitude(fmu_dirs):
    sv = {**rotors([OMEGA_HOVER] * 4), "on_stand": False}
    res = simulate(fmu_dirs["correct"][1], 2.0, sv, ["z", "vz", "x", "y", "theta", "phi"])
    assert len(res["time"]) == 2001
    assert np.max(np.abs(res["z"])) < 1e-9
    assert np.max(np.abs(res["vz"])) < 1e-9
    for name in ["x", "y", "theta", "phi"]:
        assert np.max(np.abs(res[name])) < 1e-12, name


def test_free_fall(fmu_dirs):
    res = simulate(fmu_dirs["correct"][1], 2.0, {"on_stand": False}, ["z", "vz", "x"])
    t = res["time"]
    assert np.max(np.abs(res["z"] - 0.5 * G * t ** 2)) < 1e-9
    assert np.max(np.abs(res["vz"] - G * t)) < 1e-9
    assert res["z"][-1] == pytest.approx(2.0 * G, rel=1e-12)  # NED: falling means z grows
    assert np.all(res["x"] == 0.0)


def test_on_stand_is_the_default(fmu_dirs):
    res = simulate(fmu_dirs["correct"][1], 0.05, {}, ["z", "vz"])
    assert np.all(res["z"] == 0.0) and np.all(res["vz"] == 0.0)


def test_non_finite_input_is_rejected(fmu_dirs):
    messages = []

    def logger(component_env, instance_name, status, category, message):
        messages.append(message.decode() if isinstance(message, bytes) else str(message))

    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException, match="fmi2DoStep"):
        fmpy.simulate_fmu(str(fmu_dirs["correct"][1]), stop_time=0.01, output_interval=H,
                          start_values={"Omega2": float("nan")}, output=["phi"],
                          debug_logging=True, logger=logger)
    assert any("Omega2" in m for m in messages), messages


# ---------------------------------------------------------------------------------------
# deliberate mistakes differ from "correct" in the expected way
# ---------------------------------------------------------------------------------------
def test_variant_swap24_rolls_the_wrong_way(fmu_dirs):
    omegas = (354.0, 370.0, 354.0, 354.0)  # Omega2 (left rotor) step: roll right, phi > 0
    a0 = D * B * (omegas[1] ** 2 - omegas[3] ** 2) / IX
    good = simulate(fmu_dirs["correct"][1], 0.2, rotors(omegas), ["phi", "p"])
    bad = simulate(fmu_dirs["swap24"][1], 0.2, rotors(omegas), ["phi", "p"])
    assert good["phi"][-1] > 0.0 and good["p"][1] / H == pytest.approx(a0, rel=0.01)
    assert bad["phi"][-1] < 0.0 and bad["p"][1] / H == pytest.approx(-a0, rel=0.01)
    # pitch (rotors 1/3) is untouched by the 2/4 swap
    good_p = simulate(fmu_dirs["correct"][1], 0.2, rotors(OMEGA_PITCH), ["theta", "r"])
    bad_p = simulate(fmu_dirs["swap24"][1], 0.2, rotors(OMEGA_PITCH), ["theta", "r"])
    np.testing.assert_array_equal(good_p["theta"], bad_p["theta"])
    np.testing.assert_array_equal(good_p["r"], bad_p["r"])


def test_variant_gyro_sign_flips_gyroscopic_roll_acceleration(fmu_dirs):
    omegas = (400.0, 300.0, 400.0, 300.0)  # no net rotor torque about x/y; Omega_r = 200 rad/s
    q0 = 1.0
    a_gyro = JP * (omegas[0] - omegas[1] + omegas[2] - omegas[3]) * q0 / IX  # p_dot(0) = Jp Omega_r q / Ix
    sv = {**rotors(omegas), "q0": q0}
    good = simulate(fmu_dirs["correct"][1], 0.01, sv, ["p"])
    bad = simulate(fmu_dirs["gyro_sign"][1], 0.01, sv, ["p"])
    assert good["p"][1] / H == pytest.approx(a_gyro, rel=0.01)
    assert bad["p"][1] / H == pytest.approx(-a_gyro, rel=0.01)
    # without spinning rotors both variants coincide
    sv0 = {"q0": q0}
    np.testing.assert_array_equal(simulate(fmu_dirs["correct"][1], 0.01, sv0, ["p", "q"])["q"],
                                  simulate(fmu_dirs["gyro_sign"][1], 0.01, sv0, ["p", "q"])["q"])


def test_variant_drag_sign_makes_decaying_rates_grow(fmu_dirs):
    sv = {"p0": 1.0}
    good = simulate(fmu_dirs["correct"][1], 0.5, sv, ["p"])
    bad = simulate(fmu_dirs["drag_sign"][1], 0.5, sv, ["p"])
    t = good["time"]
    # pure roll with theta = 0: phi_dot = p, so Ix p_dot = -Kmx p  ->  p = exp(-Kmx t / Ix)
    np.testing.assert_allclose(good["p"], np.exp(-KM * t / IX), rtol=1e-10, atol=0)
    assert np.all(np.diff(good["p"]) < 0.0)
    np.testing.assert_allclose(bad["p"], np.exp(+KM * t / IX), rtol=1e-10, atol=0)
    assert np.all(np.diff(bad["p"]) > 0.0)
    # translational drag: hovering in a 3 m/s north wind with Kdx = 0.5 -> drift towards the wind
    kdx, wx = 0.5, 3.0
    svt = {**rotors([OMEGA_HOVER] * 4), "on_stand": False, "Kdx": kdx, "wind_x": wx}
    good_t = simulate(fmu_dirs["correct"][1], 1.0, svt, ["vx"])
    bad_t = simulate(fmu_dirs["drag_sign"][1], 1.0, svt, ["vx"])
    tt = good_t["time"]
    np.testing.assert_allclose(good_t["vx"], wx * (1.0 - np.exp(-kdx * tt / M)), rtol=0, atol=1e-10)
    np.testing.assert_allclose(bad_t["vx"], wx * (1.0 - np.exp(+kdx * tt / M)), rtol=0, atol=1e-10)
    assert good_t["vx"][-1] > 0.0 > bad_t["vx"][-1]


# ---------------------------------------------------------------------------------------
# C host
# ---------------------------------------------------------------------------------------
def _libpython():
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    for key in ("INSTSONAME", "LDLIBRARY"):
        name = sysconfig.get_config_var(key)
        if name and ".so" in name and (Path(libdir) / name).is_file():
            return Path(libdir) / name
    pytest.fail(f"no shared libpython found in LIBDIR={libdir!r}; PythonFMU needs one for a C host")


def test_c_host_matches_fmpy(fmu_dirs, tmp_path):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler (cc/gcc) found")
    exe = tmp_path / "fmi2_host"
    subprocess.run([cc, "-O2", "-std=c99", "-Wall", "-o", str(exe), str(C_HOST_SRC), "-ldl"],
                   check=True, capture_output=True, text=True)

    fmu_file = fmu_dirs["correct"][0]
    unzipped = Path(fmpy.extract(str(fmu_file), unzipdir=str(tmp_path / "unzipped")))
    md = fmpy.read_model_description(str(unzipped))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ident = md.coSimulation.modelIdentifier

    import pythonfmu
    env = dict(os.environ)
    env["LD_PRELOAD"] = str(_libpython())
    env["PYTHONPATH"] = str(Path(pythonfmu.__file__).resolve().parent.parent)
    csv = tmp_path / "out.csv"
    names = ["theta", "q", "r", "phi"]
    cmd = [str(exe), str(unzipped), ident, md.guid, "1", repr(H), str(csv),
           "--outputs", ",".join(str(vr[n]) for n in names), "--names", ",".join(names)]
    for i, w in enumerate(OMEGA_PITCH):
        cmd += ["--input", f"{vr[f'Omega{i + 1}']}={w!r}"]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr

    header = csv.read_text().splitlines()[0]
    assert header == "time," + ",".join(names)
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    ref = simulate(unzipped, 1.0, rotors(OMEGA_PITCH), names)
    assert data.shape == (len(ref["time"]), 1 + len(names)) == (1001, 5)
    assert np.max(np.abs(data[:, 0] - ref["time"])) < 1e-12
    for j, n in enumerate(names, start=1):
        assert np.max(np.abs(data[:, j] - ref[n])) < 1e-12, n
    assert data[-1, 1] > 0.1  # something actually happened (theta grew)

    # a failing fmi2 call (non-finite input -> fmi2Fatal) makes the host exit non-zero
    bad = cmd[:cmd.index("--input")] + ["--input", f"{vr['Omega2']}=nan"]
    proc = subprocess.run(bad, env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0 and "fmi2DoStep" in proc.stderr
    shutil.rmtree(unzipped, ignore_errors=True)
