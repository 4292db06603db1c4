"""Runs that hang, interrupts that land inside a plant, and plants that log a lot (issue 29).

Third-party plants built from tests/interop/thirdparty/ with a few lines put at the start of
their ``do_step``: one that never returns from ``fmi2DoStep`` after t = 0.05 s (a Python
sleep of an hour inside the FMU call), one that takes 0.5 s per step after t = 0.05 s, and
one that logs 100 kB per step. Every command runs as a user runs it (``python -m
quadfmu.cli``, TMPDIR on an empty folder) under a subprocess timeout, so that a test of a
hang cannot hang itself.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quadfmu.results.files import PARTIAL_PREFIX

from .conftest import Run, assert_clean, run_cli

ROOT = Path(__file__).resolve().parents[2]

PLANTS = {
    "hang": "        if current_time >= 0.05:\n            import time\n            time.sleep(3600)\n",
    "slow": "        if current_time >= 0.05:\n            import time\n            time.sleep(0.5)\n",
    "chatty": "        self.log('x' * 100000)\n",
}
"""Label -> the lines put at the start of the plant's do_step."""


@pytest.fixture(scope="session")
def bad_plants(tmp_path_factory):
    """{label: FMU} of the plants of PLANTS."""
    from tests.conftest import _load, once

    mod = _load("quadfmu_tests_thirdparty_build", ROOT / "tests" / "interop" / "thirdparty" / "build.py")
    return once(tmp_path_factory, "bad_plants", lambda base: {
        label: mod.build_euler_plant(base, label=label, before_step=lines)
        for label, lines in PLANTS.items()})


def start(args: list[str], cwd: Path) -> tuple[subprocess.Popen, Path]:
    tmpdir = cwd / "TMPDIR"
    tmpdir.mkdir(exist_ok=True)
    env = {**os.environ, "TMPDIR": str(tmpdir), "MPLBACKEND": "Agg"}
    proc = subprocess.Popen([sys.executable, "-m", "quadfmu.cli", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, tmpdir


def finish(proc: subprocess.Popen, tmpdir: Path, timeout: float = 60) -> Run:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"did not end within {timeout} s: {out}{err}")
    return Run(proc.returncode, out, err, sorted(p.name for p in tmpdir.iterdir()))


def wait_for(path_glob: str, folder: Path, proc: subprocess.Popen, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while not list(folder.glob(path_glob)):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, f"no {path_glob} within {timeout} s"
        time.sleep(0.05)


def rows_of(path: Path) -> tuple[int, str]:
    lines = path.read_text().splitlines()
    partial = [x for x in lines if x.startswith(PARTIAL_PREFIX)]
    return len(lines) - 1 - len(partial), partial[0] if partial else ""


# -- item 2: a plant that hangs -----------------------------------------------------------------
def test_a_plant_that_never_returns_from_do_step_is_named_after_the_step_timeout(built, bad_plants, tmp_path):
    started = time.monotonic()
    run = run_cli(["simulate", str(built.ssp), "--plant", str(bad_plants["hang"]), "--stop-time", "1",
                   "--step-timeout", "1", "--output", "r.csv"], tmp_path, timeout=90)
    assert_clean(run, 1, "plant: fmi2DoStep at t = 0.05 s", "did not return within 1 s (--step-timeout)",
                 "r.partial.csv")
    assert time.monotonic() - started < 60
    rows, reason = rows_of(tmp_path / "r.partial.csv")
    assert rows == 51 and "--step-timeout" in reason  # t = 0 ... 0.05: everything computed is kept
    assert not (tmp_path / "r.csv").exists()


WATCHED_CALL = """
import sys, time
from quadfmu import interrupt
interrupt.ENDING_PROCESS[0] = True  # as in the quadfmu command
limits = {"stop_at": {"stop_at": time.monotonic() + 0.2}, "run_timeout": {"run_timeout": 0.2},
          "both": {"stop_at": time.monotonic() + 0.2, "step_timeout": 0.5}}[sys.argv[1]]
with interrupt.watched(lambda frame: ("call", "a call of 3 s"), **limits) as flag:
    time.sleep(3.0)  # one call that returns long after the limit and its grace
print(f"alive: {flag[0]}")
"""
"""A run inside one call of 3 s, watched as in the command: a stop at 0.2 s, a run limit of
0.2 s, or the stop with a step limit of 0.5 s."""


@pytest.mark.parametrize("limit, code", [("stop_at", 0), ("run_timeout", 1), ("both", 1)])
def test_a_callers_own_stop_at_never_ends_the_process_as_a_time_limit_does(limit, code):
    """The diagnosis's budget (``stop_at``) stops a slow plant's run at its next communication
    point; a time limit ends the command once the call outlasts the grace (a hung plant), the
    step limit too when the call goes on after the stop."""
    proc = subprocess.run([sys.executable, "-c", WATCHED_CALL, limit], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == code, proc.stderr
    if limit == "stop_at":
        assert re.fullmatch(r"alive: a call of 3 s: did not return within 0\.\d+ s \(stop_at\)",
                            proc.stdout.strip()), proc.stdout
    else:
        assert "alive" not in proc.stdout
        limit = "0.2 s (--run-timeout)" if limit == "run_timeout" else "0.5 s (--step-timeout)"
        assert f"error: a call of 3 s: did not return within {limit}" in proc.stderr


def test_a_run_timeout_names_where_the_run_was(built, bad_plants, tmp_path):
    run = run_cli(["simulate", str(built.ssp), "--plant", str(bad_plants["slow"]), "--stop-time", "1",
                   "--run-timeout", "3", "--output", "r.parquet"], tmp_path, timeout=90)
    assert_clean(run, 1, "did not finish within 3 s (--run-timeout)", "plant: fmi2DoStep",
                 "r.partial.parquet")
    assert (tmp_path / "r.partial.parquet").is_file()


def test_the_first_ctrl_c_ends_a_run_stuck_in_a_plant(built, bad_plants, tmp_path):
    proc, tmpdir = start(["simulate", str(built.ssp), "--plant", str(bad_plants["hang"]), "--stop-time", "1",
                          "--output", "r.csv"], tmp_path)
    wait_for(".r.csv.*.tmp", tmp_path, proc)
    time.sleep(1.0)  # inside the endless step by now (0.05 s of steps take milliseconds)
    proc.send_signal(signal.SIGINT)
    sent = time.monotonic()
    run = finish(proc, tmpdir, timeout=30)
    assert time.monotonic() - sent < 10
    assert_clean(run, 130, "interrupted by SIGINT", "inside plant: fmi2DoStep", "r.partial.csv")
    assert rows_of(tmp_path / "r.partial.csv")[0] == 51


def test_validate_ends_on_a_hanging_plant_with_no_verdict(built, bad_plants, tmp_path):
    run = run_cli(["validate", "--plant", str(bad_plants["hang"]), "--reference", str(built.fmus["plant"]),
                   "--ssp", str(built.ssp), "--cases", "pitch_step", "--step-timeout", "1",
                   "--output-dir", "v"], tmp_path, timeout=120)
    assert_clean(run, 1, "plant: fmi2DoStep at t = 0.05 s", "--step-timeout")
    assert "FAILED" not in run.text and "PASSED" not in run.text
    assert not (tmp_path / "v").exists()


# -- item 3: a Ctrl-C inside the plant's own code ---------------------------------------------
def test_a_ctrl_c_inside_a_python_plants_do_step_is_an_interrupt_not_the_plants_failure(
        built, bad_plants, tmp_path):
    proc, tmpdir = start(["validate", "--plant", str(bad_plants["slow"]), "--reference",
                          str(built.fmus["plant"]), "--ssp", str(built.ssp), "--cases", "pitch_step",
                          "--output-dir", "v"], tmp_path)
    # the plant's steps after t = 0.05 s each sleep 0.5 s in its Python do_step: a signal sent
    # a few seconds in lands there (the reference's run and the plant's first steps take < 3 s)
    time.sleep(6)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    run = finish(proc, tmpdir, timeout=30)
    assert_clean(run, 130, "interrupted by SIGINT", "no verdict")
    for word in ("FAILED", "ERROR", "fatal", "fmi2DoStep failed"):
        assert word not in run.text, run.text
    assert not (tmp_path / "v").exists()  # no report blames the plant
    assert not list(tmpdir.iterdir())


@pytest.mark.parametrize("delay", [0.0, 0.3, 1.0])
def test_a_ctrl_c_while_validate_builds_our_plant_leaves_no_folder(built, tmp_path, delay):
    """Without --reference, validate builds our plant first (stripped libraries in
    ``quadfmu_strip_*`` folders, a build folder): a Ctrl-C at any moment of it is 130 and
    leaves nothing in TMPDIR."""
    proc, tmpdir = start(["validate", "--plant", str(built.fmus["plant"]), "--cases", "hover"], tmp_path)
    deadline = time.monotonic() + 120
    while not list(tmpdir.glob("quadfmu_*")):  # the build has begun
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.01)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    run = finish(proc, tmpdir, timeout=60)
    assert_clean(run, 130, "interrupted")
    assert "PASSED" not in run.text and "FAILED" not in run.text


# -- item 4: messages -------------------------------------------------------------------------
def test_a_plant_that_logs_a_lot_is_counted_kept_in_part_and_written_whole_if_asked(
        built, bad_plants, tmp_path):
    run = run_cli(["simulate", str(built.ssp), "--plant", str(bad_plants["chatty"]), "--stop-time", "0.2",
                   "--output", "r.csv", "--log-file", "fmu.log", "--quiet"], tmp_path, timeout=120)
    assert_clean(run, 0)
    lines = [x for x in (tmp_path / "fmu.log").read_text().splitlines() if x.startswith("[plant]")]
    # one per step, whole as the host received it: longer than what the run keeps in memory
    # (FMPy's logger proxy formats a message into 2,048 bytes before any Python logger sees it)
    from quadfmu.fmi.running.instance import MessageLog

    assert len(lines) == 200 and all(len(x) > MessageLog.TEXT + len("[plant] OK: ") for x in lines)


def test_the_messages_a_run_keeps_in_memory_are_bounded(built, bad_plants):
    from quadfmu.fmi.running.master import simulate_system

    result = simulate_system(built.ssp, stop_time=0.5, plant_fmu=bad_plants["chatty"], logger=lambda m: None,
                             quiet_skips=True)
    log = result.meta["log"]
    assert log.count >= 500 and log.by_status["ok"] >= 500  # every one counted
    kept = list(log)
    assert len(kept) == len(log) <= 300 and log.dropped == log.count - len(kept)
    assert sum(len(m.text) for m in kept) < 1_000_000  # 500 x 100 kB logged: 50 MB
    # cut to MessageLog.TEXT, saying how long it was (at most the 2,047 characters FMPy's logger
    # proxy passes on of the 100 kB the plant logged)
    assert kept[-1].component == "plant" and "... (cut: " in kept[-1].text
    assert len(kept[-1].text) < 2100


def test_our_fmus_pass_no_message_with_logging_off(built, tmp_path):
    """An FMU instantiated with loggingOn false calls no logger, even for a refused call, until
    fmi2SetDebugLogging turns logging on (the native loader drops it before the host's side)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2Real

    import quadfmu.fmi.running.instance as instance

    got: list = []
    instance.route_messages(got.append)
    folder = extract(str(built.fmus["plant"]), unzipdir=str(tmp_path / "plant"))
    md = read_model_description(folder)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="quiet")
    try:
        slave.instantiate(callbacks=instance._shared_callbacks(), loggingOn=False)
        slave.setupExperiment(startTime=0.0)
        assert slave.dll.fmi2DoStep(slave.component, fmi2Real(0.0), fmi2Real(1e-3), 1) == 3  # refused
        assert [m for m in got if m.component == "quiet"] == []
        slave.setDebugLogging(True, [])
        assert slave.dll.fmi2DoStep(slave.component, fmi2Real(0.0), fmi2Real(1e-3), 1) == 3
        assert any("fmi2DoStep" in m.text for m in got if m.component == "quiet")
        slave.fmi2FreeInstance(slave.component)
    finally:
        instance.route_messages(None)
