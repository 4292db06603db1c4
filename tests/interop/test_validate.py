"""``quadfmu validate``: an independent correct plant passes, classic mistakes are caught by
name, a plant that breaks the contract is refused, the tolerances are what docs/design.md
("Validating a third-party plant") says they are, and every failure is explained: --align,
the diagnosis, cases not run (INCOMPLETE), --param on both sides."""

from __future__ import annotations

import dataclasses
import json
import math
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from quadfmu.cli import main
from quadfmu.fmi.running.master import simulate_system
from quadfmu.studies import validate as val

VARIANTS = ("correct", "swap24", "gyro_sign", "drag_sign")
EULER_LACKS = ["max_step", "x0", "y0", "z0", "vx0", "vy0", "vz0", "tau_m", "motor_Omega_min",
               "motor_Omega_max", "motor_slew_max", "eff1", "eff2", "eff3", "eff4", "fault_time",
               "drag_body_rates"]
"""Our plant's parameters that the EulerPlant does not have."""
STAND_AND_OPEN = [c for c in val.cases() if c.system == "stand"]
"""The suite without its free-flight closed loops (those are tested on their own, shortened)."""


@pytest.fixture(scope="module")
def reference_runs(built) -> dict[str, val.Run]:
    """Our plant through the whole suite, once for the module."""
    base = val.plant_parameters(built.fmus["plant"])
    return val.run_suite(built.fmus["plant"], built.ssp, STAND_AND_OPEN, base)


@pytest.fixture(scope="module")
def reports(built, euler_plants, reference_runs, tmp_path_factory) -> dict[str, dict[str, Any]]:
    """Every EulerPlant variant validated once: {variant: report.json as a dict}."""
    out = {}
    for variant in VARIANTS:
        folder = tmp_path_factory.mktemp(f"validate_{variant}")
        report, _ = val.validate(euler_plants[variant], reference=built.fmus["plant"], ssp=built.ssp,
                                 output_dir=folder, reference_runs=reference_runs, suite=STAND_AND_OPEN,
                                 diagnosis=False)
        data = json.loads((folder / "report.json").read_text())
        assert data["passed"] == report.passed
        data["_dir"] = folder
        out[variant] = data
    return out


def case(data: dict[str, Any], name: str) -> dict[str, Any]:
    return next(c for c in data["cases"] if c["name"] == name)


def failing(data: dict[str, Any]) -> set[tuple[str, str]]:
    return {(f["case"], f["signal"]) for f in data["failures"]}


def relative_errors(data: dict[str, Any], name: str) -> list[float]:
    """max error / max|y_ref| of each signal of a case (signals with a scale above 1e-6)."""
    tol = val.Tolerance(**data["tolerance"])
    out = []
    for s in case(data, name)["signals"]:
        scale = (s["allowed"] - tol.atol) / tol.rtol
        if scale > 1e-6:
            out.append(float(s["max_error"]) / scale)
    return out


# -- the correct independent plant ----------------------------------------------------------
def test_the_independent_correct_plant_passes_every_case(reports):
    data = reports["correct"]
    assert data["passed"] and not data["refused"] and data["failures"] == []
    assert data["verdict"] == "PASSED"
    assert [c["status"] for c in data["cases"]] == ["pass"] * len(STAND_AND_OPEN)
    assert [c["name"] for c in data["cases"]] == [c.name for c in STAND_AND_OPEN]
    assert all(len(c["signals"]) == len(val.SIGNALS) for c in data["cases"] if c["status"] == "pass")
    assert data["contract"]["ok"] and data["contract"]["missing_parameters"] == EULER_LACKS
    folder = data["_dir"]
    assert (folder / "report.md").is_file() and not list(folder.glob("*.png"))
    md = (folder / "report.md").read_text()
    assert "**PASSED**" in md and "| closed_loop | pass |" in md


def test_the_tolerances_are_honest_about_the_integration_error(built, reports, reference_runs):
    """docs/design.md's figures ("The tolerances"): a step-halving estimate of our own truncation error,
    the observed difference to the correct EulerPlant, and the margins on both sides."""
    base = {**val.plant_parameters(built.fmus["plant"]), "max_step": "0.0005"}
    tol = val.Tolerance()
    correct = {c["name"]: {s["signal"]: s["max_error"] for s in c["signals"]}
               for c in reports["correct"]["cases"]}
    for c in val.cases():
        if c.system != "stand":  # the correct EulerPlant skips the flight cases (no z0)
            continue
        if c.closed_loop:
            half = simulate_system(built.ssp, stop_time=c.stop_time, parameters={"plant.max_step": "0.0005"},
                                   record=[f"plant.{s}" for s in val.SIGNALS], logger=lambda m: None)
        else:
            half = val.run_case(c, built.fmus["plant"], built.ssp, base).result
        ref = reference_runs[c.name].result
        rich_abs, rich_rel, euler_abs = 0.0, 0.0, 0.0
        for s in val.SIGNALS:
            y1, y2 = ref.array(f"plant.{s}"), half.array(f"plant.{s}")
            est = float(np.max(np.abs(y1 - y2))) * 16.0 / 15.0
            scale = float(np.max(np.abs(y1)))
            assert tol.allowed(scale) >= 1e5 * est, (c.name, s, est)  # five orders of margin
            rich_abs = max(rich_abs, est)
            if scale > 1e-3:
                rich_rel = max(rich_rel, est / scale)
            euler_abs = max(euler_abs, correct[c.name][s])
        assert rich_abs < 2e-13, (c.name, rich_abs)
        assert rich_rel < 5e-13, (c.name, rich_rel)
        # the correct EulerPlant differs by our truncation error, nothing else
        assert euler_abs <= 2.0 * rich_abs + 1e-15 and rich_abs <= 2.0 * euler_abs + 1e-15, (
            c.name, euler_abs, rich_abs)
    # the mistakes: >= 5e-3 of the scale in every case that catches them, ~1 where designed to
    for variant, designed in (("swap24", "roll_step"), ("gyro_sign", "gyroscopic"),
                              ("drag_sign", "pitch_step"), ("drag_sign", "wind_step")):
        data = reports[variant]
        assert max(relative_errors(data, designed)) > 0.5, (variant, designed)
        for c in data["cases"]:
            if c["status"] == "fail":
                assert max(relative_errors(data, c["name"])) >= 5e-3, (variant, c["name"])


# -- the classic mistakes --------------------------------------------------------------------
def test_rotors_2_and_4_swapped_are_caught_by_the_roll_step(reports):
    data = reports["swap24"]
    assert not data["passed"]
    assert {("roll_step", "phi"), ("roll_step", "p"), ("roll_step", "phi_dot")} <= failing(data)
    # rotors 2 and 4 play no part in the pitch, yaw, torque and gyroscopic cases as designed
    for name in ("pitch_step", "yaw_step", "torque_step", "gyroscopic", "hover", "climb", "wind_step"):
        assert case(data, name)["status"] == "pass", name
    assert {c for c, _ in failing(data)} == {"roll_step", "closed_loop"}
    roll = case(data, "roll_step")
    assert roll["status"] == "fail" and roll["plot"] == "roll_step.png"
    phi = next(s for s in roll["signals"] if s["signal"] == "phi")
    assert not phi["within_band"]  # a different model, not a solver difference
    assert (data["_dir"] / "roll_step.png").stat().st_size > 10_000
    assert "| roll_step | fail |" in (data["_dir"] / "report.md").read_text()


def test_the_gyroscopic_sign_is_caught_by_the_gyroscopic_case(reports):
    data = reports["gyro_sign"]
    assert not data["passed"]
    assert {("gyroscopic", "p"), ("gyroscopic", "q")} <= failing(data)
    # without body rates and Omega_r together there is no gyroscopic torque to get wrong
    for name in ("pitch_step", "roll_step", "yaw_step", "torque_step", "hover", "climb", "wind_step"):
        assert case(data, name)["status"] == "pass", name
    assert {c for c, _ in failing(data)} == {"gyroscopic", "closed_loop"}


def test_the_drag_sign_is_caught_by_the_rate_and_wind_cases(reports):
    data = reports["drag_sign"]
    assert not data["passed"]
    assert {("pitch_step", "theta_dot"), ("roll_step", "phi_dot"), ("yaw_step", "psi_dot"),
            ("wind_step", "vx"), ("wind_step", "vy"), ("wind_step", "vz")} <= failing(data)
    # no motion, or no translational drag (K_D = 0 by default): nothing to get wrong
    assert case(data, "hover")["status"] == "pass" and case(data, "climb")["status"] == "pass"
    wind = case(data, "wind_step")
    assert set(wind["failing_signals"]) == {"x", "y", "z", "vx", "vy", "vz"}
    assert {c for c, _ in failing(data)} == {"pitch_step", "roll_step", "yaw_step", "torque_step",
                                             "gyroscopic", "wind_step", "closed_loop"}


# -- refusals and skips ----------------------------------------------------------------------
def _with_edited_model_description(src: Path, dst: Path, edits: list[tuple[bytes, bytes]]) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                for old, new in edits:
                    assert old in data, old
                    data = data.replace(old, new)
            zout.writestr(item, data)
    return dst


def test_a_plant_that_breaks_the_contract_is_refused_by_name(built, tmp_path, capsys):
    torque_z = b'Disturbance torque about z_B" causality='
    broken = _with_edited_model_description(built.fmus["plant"], tmp_path / "Broken.fmu", [
        (b'name="psi_dot"', b'name="psi_rate"'), (torque_z + b'"input"', torque_z + b'"output"')])
    report, runs = val.validate(broken, reference=built.fmus["plant"], ssp=built.ssp,
                              output_dir=tmp_path / "out")
    assert report.refused and not report.passed and report.cases == [] and runs == {}
    assert "psi_dot: missing (a Real output is required)" in report.mismatches
    assert "tau_wind_z: causality is output, must be input" in report.mismatches
    data = json.loads((tmp_path / "out" / "report.json").read_text())
    assert data["refused"] and not data["contract"]["ok"]
    rc = main(["validate", "--plant", str(broken), "--reference", str(built.fmus["plant"]),
               "--ssp", str(built.ssp), "--output-dir", str(tmp_path / "cli")])
    out = capsys.readouterr().out
    assert rc == val.EXIT_REFUSED == 2
    assert "REFUSED" in out and "psi_dot: missing" in out and "tau_wind_z: causality" in out


def test_a_case_whose_settings_the_plant_lacks_is_not_run_and_the_suite_is_incomplete(
        built, euler_plants, tmp_path, reference_runs):
    no_p0 = _with_edited_model_description(euler_plants["correct"], tmp_path / "NoP0.fmu",
                                           [(b'name="p0"', b'name="p_initial"')])
    suite = [c for c in val.cases() if c.name in ("pitch_step", "gyroscopic")]
    report, _ = val.validate(no_p0, reference=built.fmus["plant"], ssp=built.ssp, suite=suite,
                             reference_runs=reference_runs)
    assert [c.status for c in report.cases] == ["pass", "not run"]
    assert "p0 = 0.6 (the plant has no p0" in report.cases[1].message and "p0" in report.missing_parameters
    assert not report.passed and report.verdict == "INCOMPLETE" and report.exit_code == 3
    text = val.summary(report)
    assert "NOT RUN  gyroscopic: it needs p0 = 0.6" in text and "PASSED" not in text
    assert text.splitlines()[-1].startswith("INCOMPLETE: 1 of 2 cases compared and passed, 1 not run")


# -- the command line ------------------------------------------------------------------------
def test_cli_exit_codes(built, euler_plants, tmp_path, capsys):
    common = ["--reference", str(built.fmus["plant"]), "--ssp", str(built.ssp)]
    ok = main(["validate", "--plant", str(euler_plants["correct"]), *common, "--cases",
               "pitch_step,gyroscopic", "--output-dir", str(tmp_path / "ok")])
    out = capsys.readouterr().out
    assert ok == val.EXIT_PASS == 0 and "PASSED" in out and "\n  gyroscopic    PASS" in out
    bad = main(["validate", "--plant", str(euler_plants["gyro_sign"]), *common, "--cases",
                "gyroscopic", "--output-dir", str(tmp_path / "bad")])
    out = capsys.readouterr().out
    assert bad == val.EXIT_FAIL == 1 and "FAILED: 1 of 1 cases" in out and "\n  gyroscopic    FAIL" in out
    # the plant has Jp but models it otherwise: the diagnosis says so
    # (Jp alone, unless the time budget of a one-case suite ran out before narrowing it down)
    assert "explained by Jp" in out and "on both plants the case agrees to" in out
    assert "models the effect otherwise than ours" in out
    assert (tmp_path / "bad" / "gyroscopic.png").is_file()
    # a looser tolerance cannot hide a wrong model: the band still catches it
    loose = main(["validate", "--plant", str(euler_plants["gyro_sign"]), *common, "--cases",
                  "gyroscopic", "--tolerance", "1", "--output-dir", str(tmp_path / "loose")])
    assert loose == 1
    capsys.readouterr()
    assert main(["validate", "--plant", str(tmp_path / "nope.fmu"), *common,
                 "--output-dir", str(tmp_path / "nope")]) == 2
    assert "does not exist" in capsys.readouterr().out
    assert main(["validate", "--plant", str(euler_plants["correct"]), "--cases", "bogus"]) == 2
    assert "unknown case(s) bogus" in capsys.readouterr().err
    assert main(["validate", "--plant", str(euler_plants["correct"]), "--tolerance", "nan"]) == 2
    with pytest.raises(SystemExit) as info:
        main(["validate"])  # --plant is required
    assert info.value.code == 2


def test_cli_builds_our_plant_as_the_reference_by_default(euler_plants, tmp_path, capsys):
    rc = main(["validate", "--plant", str(euler_plants["correct"]), "--cases", "hover",
               "--output-dir", str(tmp_path / "out")])
    out = capsys.readouterr().out
    assert rc == 0 and "ours, built from the sources" in out
    assert "parameters it lacks, our solver's (no bearing on it): max_step\n" in out
    from quadfmu.fmi.shared.contract import plant_parameter

    by_kind: dict[str, list[str]] = {}
    for name in EULER_LACKS[1:]:
        by_kind.setdefault(plant_parameter(name).kind, []).append(name)
    for kind, names in by_kind.items():
        assert f"parameters it lacks, {val.KIND_LABEL[kind]}: " + ", ".join(names) + "\n" in out
    assert out.count("parameters it lacks") == 1 + len(by_kind)  # said once, however many cases ran
    data = json.loads((tmp_path / "out" / "report.json").read_text())
    assert data["passed"] and data["cases"][0]["name"] == "hover"


def test_a_signal_check_compares_angles_modulo_two_pi():
    t = np.linspace(0.0, 1.0, 1001)
    y_ref = np.pi - 0.01 + 0.02 * t  # crosses +pi: an Euler integrator need not wrap
    wrapped = (y_ref + np.pi) % (2 * np.pi) - np.pi
    check, _ = val.compare_signal("psi", t, wrapped, y_ref, val.Tolerance())
    assert check.passed and check.max_error < 1e-12
    check, _ = val.compare_signal("x", t, wrapped, y_ref, val.Tolerance())  # not an angle
    assert not check.passed and math.isclose(check.max_error, 2 * np.pi, rel_tol=1e-9)
    # a solver-level difference fails the tight check but stays inside the cross-check band
    check, _ = val.compare_signal("theta", t, y_ref * (1 + 1e-4), y_ref, val.Tolerance())
    assert not check.passed and check.band_outliers == 0
    nan = wrapped.copy()
    nan[500] = np.nan
    assert not val.compare_signal("psi", t, nan, y_ref, val.Tolerance())[0].passed


# -- the contract's parameter table, --param, --align, the diagnosis, INCOMPLETE ----------------
def test_every_parameter_of_our_plant_has_a_row_in_the_contract_table(built):
    """Adding a parameter to the plant (a motor lag tau_m, say) without its contract row fails."""
    from quadfmu.fmi.shared.contract import EFFECT, PLANT_PARAMETERS, effects

    names = [row.name for row in PLANT_PARAMETERS]
    assert len(names) == len(set(names))
    assert set(names) == set(val.plant_parameters(built.fmus["plant"]))
    for row in PLANT_PARAMETERS:
        assert (row.off is not None) == (row.kind in ("effect", "mode", "initial")), row
        assert bool(row.effect) == (row.kind == EFFECT), row
    found = {e: [r.name for r in rows] for e, rows in effects().items()}
    for effect, rows in {"Jp": ["Jp"], "K_D": ["Kdx", "Kdy", "Kdz"], "K_m": ["Kmx", "Kmy", "Kmz"]}.items():
        assert found[effect] == rows  # (a new effect, tau_m say, is one more row and entry)
    doc = (Path(__file__).resolve().parents[2] / "docs" / "interface.md").read_text()
    assert "| `Kmx`, `Kmy`, `Kmz` | effect `K_m` | 0 |" in doc


def test_a_plant_lacking_k_m_and_jp_fails_with_the_diagnosis_naming_them_and_passes_aligned(
        built, euler_plants, tmp_path, capsys):
    common = ["--plant", str(euler_plants["no_km_jp"]), "--reference", str(built.fmus["plant"]),
              "--ssp", str(built.ssp), "--cases", "pitch_step,gyroscopic,hover"]
    rc = main(["validate", *common, "--output-dir", str(tmp_path / "plain")])
    out = capsys.readouterr().out
    assert rc == 1 and "FAILED: 2 of 3 cases" in out
    assert "parameters it lacks, optional effects (left out of the plant): Jp, Kmx, Kmy, Kmz" in out
    data = json.loads((tmp_path / "plain" / "report.json").read_text())
    pitch, gyro = case(data, "pitch_step")["diagnosis"], case(data, "gyroscopic")["diagnosis"]
    assert pitch["verdict"] == gyro["verdict"] == "explained"
    assert pitch["effects"] == ["K_m"] and sorted(gyro["effects"]) == ["Jp", "K_m"]
    assert "explained by K_m: with Kmx = Kmy = Kmz = 0 on our plant the case agrees to" in out
    assert pitch["agrees_to"] < 1e-12 and gyro["agrees_to"] < 1e-12
    assert "--align compares like with like" in out
    assert case(data, "hover")["diagnosis"] is None  # it passed: nothing to explain
    assert data["timing"]["diagnosis_s"] <= val.DIAGNOSIS_BUDGET * data["timing"]["suite_s"] + 1.0
    assert "time: suite" in out and "budget 3x" in out

    rc = main(["validate", *common, "--align", "--output-dir", str(tmp_path / "aligned")])
    out = capsys.readouterr().out
    assert rc == 0 and out.splitlines()[-2] == "PASSED"
    assert "--align: on our plant Jp = 0, Kmx = 0, Kmy = 0, Kmz = 0" in out
    data = json.loads((tmp_path / "aligned" / "report.json").read_text())
    assert data["aligned"] == {"Jp": 0.0, "Kmx": 0.0, "Kmy": 0.0, "Kmz": 0.0}
    assert "--align: on our plant" in (tmp_path / "aligned" / "report.md").read_text()


def test_a_plant_without_on_stand_is_incomplete_never_passed(built, euler_plants, tmp_path, capsys):
    fmu = str(euler_plants["no_stand"])
    rc = main(["validate", "--plant", fmu, "--reference", str(built.fmus["plant"]), "--ssp",
               str(built.ssp), "--cases", "pitch_step,roll_step,hover", "--output-dir", str(tmp_path / "v")])
    out = capsys.readouterr().out
    assert rc == val.EXIT_INCOMPLETE == 3
    assert "PASSED" not in out and "INCOMPLETE: 1 of 3 cases compared and passed, 2 not run" in out
    assert out.count("it needs on_stand = true (the plant has no on_stand") == 1  # once, for both cases
    assert "NOT RUN  pitch_step, roll_step: it needs on_stand = true" in out
    data = json.loads((tmp_path / "v" / "report.json").read_text())
    assert data["verdict"] == "INCOMPLETE" and not data["passed"]
    assert [c["status"] for c in data["cases"]] == ["not run", "not run", "pass"]
    # the stand system refuses it, with the reason; the flight system flies it
    rc = main(["simulate", str(built.ssp), "--plant", fmu, "--stop-time", "0.01", "--quiet",
               "--output", str(tmp_path / "stand.csv")])
    err = capsys.readouterr().err
    assert rc == 2 and "has no on_stand" in err and "quadrotor_flight.ssp" in err
    assert not (tmp_path / "stand.csv").exists()
    flight = Path(built.ssp).with_name("quadrotor_flight.ssp")
    assert main(["simulate", str(flight), "--plant", fmu, "--stop-time", "0.01", "--quiet",
                 "--output", str(tmp_path / "flight.csv")]) == 0
    assert (tmp_path / "flight.csv").is_file()
    err = capsys.readouterr().err
    assert err.count("were skipped") == 1 and "declares no unit for 25 contract signal(s)" in err


def test_a_misspelt_param_is_refused_for_every_plant(built, euler_plants, tmp_path, capsys):
    ours = str(built.fmus["plant"])
    common = ["--reference", ours, "--ssp", str(built.ssp), "--cases", "hover"]
    euler = str(euler_plants["correct"])
    for plant, setting in ((euler, "plant.on_stnd=false"), (ours, "plant.on_stnd=false"),
                           (euler, "reference.on_stnd=false")):
        rc = main(["validate", "--plant", plant, *common, "--param", setting,
                   "--output-dir", str(tmp_path / "v")])
        err = capsys.readouterr().err
        assert rc == 2 and "has no parameter 'on_stnd'" in err, (plant, setting, err)
    assert main(["validate", "--plant", ours, *common, "--param", "controller.rho=1"]) == 2
    assert "plant.NAME=VALUE" in capsys.readouterr().err
    # an optional effect the plant lacks: refused, with the way to compare like with like
    simple = str(euler_plants["no_km_jp"])
    assert main(["validate", "--plant", simple, *common, "--param", "plant.Kmx=0"]) == 2
    assert "--align sets ours to Kmx = 0 instead" in capsys.readouterr().err
    for plant in (str(euler_plants["correct"]), ours):
        rc = main(["simulate", str(built.ssp), "--plant", plant, "--param", "plant.on_stnd=false",
                   "--stop-time", "0.01", "--quiet", "--output", str(tmp_path / "s.csv")])
        assert rc == 2 and "on_stnd" in capsys.readouterr().err, plant
    # both sides, one syntax: our K_m off on both plants compares like with like
    rc = main(["validate", "--plant", str(euler_plants["correct"]), "--reference", ours, "--ssp",
               str(built.ssp), "--cases", "pitch_step", "--param", "plant.Kmx=0", "--param",
               "reference.Kmx=0", "--output-dir", str(tmp_path / "both")])
    assert rc == 0, capsys.readouterr()
    data = json.loads((tmp_path / "both" / "report.json").read_text())
    assert data["settings"] == {"plant": {"Kmx": "0"}, "reference": {"Kmx": "0"}}
    # one side only: a real difference, found and explained
    rc = main(["validate", "--plant", str(euler_plants["correct"]), "--reference", ours, "--ssp",
               str(built.ssp), "--cases", "pitch_step", "--param", "reference.Kmx=0",
               "--output-dir", str(tmp_path / "one")])
    out = capsys.readouterr().out
    assert rc == 1 and "explained by " in out and "K_m" in out.split("explained by ")[1].split(":")[0]


def test_the_diagnosis_calls_a_rotor_swap_unexplained_with_where_it_appears(built, euler_plants,
                                                                          reference_runs):
    suite = [c for c in val.cases() if c.name == "roll_step"]
    report, _ = val.validate(euler_plants["swap24"], reference=built.fmus["plant"], ssp=built.ssp,
                             suite=suite, reference_runs=reference_runs)
    d = report.cases[0].diagnosis
    assert report.cases[0].status == "fail" and d["verdict"] == "unexplained"
    assert d["first_time"] == pytest.approx(0.201) and d["first_signal"] in ("p", "phi", "phi_dot")
    assert d["tried"] == [["Jp", "K_m"]]  # every active effect off at once, on both plants
    assert "unexplained: no optional effect switched off makes it agree" in d["text"]
    assert "numerical" not in d["text"] and "--tolerance" not in d["text"]


def test_the_band_rule_tells_a_coarse_solver_from_a_model_difference(built, euler_plants, reference_runs):
    """Explicit Euler, one step per doStep: inside the band, and the difference doubles with the
    step (numerical). A plant lacking K_m also stays inside the band in the closed loop, but the
    diagnosis explains it by K_m (a model difference), and the hint to loosen --tolerance is only
    given to the first."""
    suite = [c for c in val.cases() if c.name == "pitch_step"]
    report, _ = val.validate(euler_plants["euler1"], reference=built.fmus["plant"], ssp=built.ssp,
                             suite=suite, reference_runs=reference_runs)
    c = report.cases[0]
    assert c.status == "fail" and all(s.band_outliers == 0 for s in c.signals)
    assert c.diagnosis["verdict"] == "numerical"
    assert c.diagnosis["double_step_ratio"] == pytest.approx(2.0, rel=0.05)
    assert "a looser --tolerance may be used" in c.diagnosis["text"]
    closed = [dataclasses.replace(x, stop_time=3.0) for x in val.cases() if x.name == "closed_loop"]
    report, _ = val.validate(euler_plants["no_km_jp"], reference=built.fmus["plant"], ssp=built.ssp,
                             suite=closed)  # shortened: not the 10 s reference run of the fixture
    c = report.cases[0]
    assert c.status == "fail" and all(s.band_outliers == 0 for s in c.signals if not s.passed)
    assert c.diagnosis["verdict"] == "explained" and "K_m" in c.diagnosis["effects"]
    assert "--tolerance" not in c.diagnosis["text"]


def test_a_plant_without_z0_flies_the_free_flight_cases_from_the_origin(built, euler_plants):
    """The flight cases start at 1 m altitude through z0; a plant without it starts at z = 0,
    and so does ours for it (the position loop climbs to 1 m first). Shortened to 3 s here."""
    hold = next(c for c in val.cases() if c.name == "flight_hold")
    suite = [dataclasses.replace(hold, stop_time=3.0)]
    report, runs = val.validate(euler_plants["correct"], reference=built.fmus["plant"], ssp=built.ssp,
                                suite=suite)
    c = report.cases[0]
    assert c.status == "pass" and report.verdict == "PASSED", val.summary(report)
    assert c.notes == ["run from z0 = 0 on both plants (the plant has no z0; the case's z0 is -1)"]
    z = runs["flight_hold|z0=0"].result.array("plant.z")
    assert z[0] == 0.0 and z[-1] < -0.9  # climbed to about 1 m
    text = val.summary(report)
    assert text.count("run from z0 = 0") == 1


def test_the_units_a_plant_declares_are_checked_and_the_missing_ones_named(built, euler_plants):
    from fmpy import read_model_description

    from quadfmu.fmi.shared.contract import check_model_description, unit_warning

    ours = check_model_description(read_model_description(str(built.fmus["plant"])), "plant")
    assert ours.ok and ours.undeclared_units == [] and unit_warning(ours) is None
    theirs = check_model_description(read_model_description(str(euler_plants["correct"])), "plant")
    assert theirs.ok and len(theirs.undeclared_units) == 25
    assert "Omega1 (rad/s)" in theirs.undeclared_units and "tau_wind_x (N.m)" in theirs.undeclared_units
    assert "declares no unit for 25 contract signal(s)" in unit_warning(theirs)


def test_no_diagnosis_rerun_goes_on_past_its_deadline(built):
    """The diagnosis's budget bounds its time, not only its forecast: a rerun still going at
    the runner's deadline is stopped there (OutOfTimeError, nothing cached), none starts past it,
    and the validation's own --run-timeout, when the shorter, still ends the validation."""
    from quadfmu.fmi.running.master import RunTimeoutError
    from quadfmu.studies.validate.runs import OutOfTimeError, Runner

    plant = built.fmus["plant"]
    base = val.plant_parameters(plant)
    square = next(c for c in val.cases() if c.name == "flight_square")  # 18 s of closed-loop flight
    runner = Runner(plant, plant, built.ssp, base, frozenset(), {})
    runner.deadline = time.perf_counter() + 0.05  # less than the FMUs' instantiation alone
    with pytest.raises(OutOfTimeError) as stopped:
        runner.ref(square, {})
    assert isinstance(stopped.value.__cause__, RunTimeoutError)  # stopped while it ran
    assert stopped.value.__cause__.limit == "stop_at"  # at its next step: the process goes on
    assert runner.reference_runs == {} and runner.runs == 0 and runner.seconds == 0.0
    with pytest.raises(OutOfTimeError) as refused:
        runner.cand(square, {})
    assert refused.value.__cause__ is None and runner.candidate_runs == {}  # not started

    own = Runner(plant, plant, built.ssp, base, frozenset(), {}, val.Limits(10.0, 0.05))
    own.deadline = time.perf_counter() + 600.0
    with pytest.raises(RunTimeoutError, match=r"within 0.05 s \(--run-timeout\)"):
        own.ref(square, {})


def test_a_diagnosis_budget_of_nothing_leaves_each_failed_case_not_diagnosed(built, euler_plants):
    with pytest.raises(ValueError, match="diagnosis_budget must be a finite number >= 0, got -1"):
        val.validate(euler_plants["no_km_jp"], reference=built.fmus["plant"], ssp=built.ssp,
                     diagnosis_budget=-1)
    pitch = [c for c in val.cases() if c.name == "pitch_step"]
    report, _ = val.validate(euler_plants["no_km_jp"], reference=built.fmus["plant"], ssp=built.ssp,
                             suite=pitch, diagnosis_budget=0.0)
    (failed,) = [c for c in report.cases if c.status == "fail"]
    assert failed.diagnosis["verdict"] == "not diagnosed" and failed.diagnosis["tried"] == []
    assert "budget (0x the suite's own time) was spent" in failed.diagnosis["text"]
    assert report.timing["budget"] == 0.0


@pytest.mark.slow
def test_the_diagnosis_explains_each_failure_of_the_full_suite(built, euler_plants, capsys):
    """The full suite on a plant lacking K_m and Jp: 8 of 11 cases fail, and the diagnosis
    explains each, given the time (a budget of 10x: what the default of 2x allows on a busy
    machine is benchmarks/bench_validate.py's figure, not a test's)."""
    report, _ = val.validate(euler_plants["no_km_jp"], reference=built.fmus["plant"], ssp=built.ssp,
                             diagnosis_budget=10.0)
    assert report.verdict == "FAILED" and len(report.failures) > 0
    explained = [c.diagnosis["verdict"] for c in report.cases if c.status == "fail"]
    with capsys.disabled():
        print(f"\nvalidate, full suite: {report.timing['suite_s']:.1f} s, the diagnosis "
              f"{report.timing['diagnosis_s']:.1f} s; verdicts {explained}")
    assert explained.count("explained") == len(explained) == 8
    assert report.timing["diagnosis_s"] <= 10.0 * report.timing["suite_s"] + 1.0


def test_the_docs_list_the_cases_the_suite_runs():
    """docs/interop.md and docs/third-party-plant.md hold the case list generated from
    :func:`validate.cases` (``python build_fmus.py`` rewrites it)."""
    docs = Path(__file__).resolve().parents[2] / "docs"
    for name in ("interop.md", "third-party-plant.md"):
        text = (docs / name).read_text()
        assert val.CASES_BEGIN in text and val.with_case_table(text) == text, \
            f"docs/{name}: the case list is stale: run python build_fmus.py"
        assert f"The suite has {len(val.cases())} cases." in text
        for c in val.cases():
            assert f"| `{c.name}` |" in text, (name, c.name)
