"""The campaign's rows of the robustness catalogue (docs/robustness.md, issue 17).

Each case runs ``python -m quadfmu.cli campaign`` as a user would (``TMPDIR`` on an empty
folder), and checks the exit code, the culprit named, no traceback, no temporary folder left,
and that what was on disk before is intact. The refusals happen before any folder is made or
any Dask worker starts, so most cases take about a second; the few that run a campaign use
one worker and eight runs of 0.3 s.
"""

from __future__ import annotations

import errno
import fcntl
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

from .conftest import Run, assert_clean, run_cli

SPEC = """
[campaign]
system = "{ssp}"
sampler = "random"
runs = {runs}
seed = 3
stop_time = {stop}
flush_every = 1
{extra}
[parameters]
"plant.Iy" = {{ dist = "uniform", relative = 0.2 }}
{params}
"""


def spec(tmp_path: Path, ssp: Path, runs: int = 8, stop: float = 0.3, extra: str = "", params: str = "",
         name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(SPEC.format(ssp=ssp, runs=runs, stop=stop, extra=extra, params=params))
    return path


def campaign(tmp_path: Path, *args: str, timeout: float = 300) -> Run:
    return run_cli(["campaign", *args], tmp_path, timeout=timeout)


def table(folder: Path):
    return pq.read_table(folder / "runs.parquet").drop(["wall_s"])


# -- refused before anything is made --------------------------------------------------------
def test_a_folder_holding_a_users_files_is_refused_and_left_as_it_was(built, tmp_path):
    out = tmp_path / "mine"
    (out / "figures").mkdir(parents=True)
    for rel, text in (("report.md", "my notes"), ("spec.toml", "mine"), ("figures/pic.png", "png")):
        (out / rel).write_text(text)
    run = campaign(tmp_path, str(spec(tmp_path, built.ssp)), "--workers", "1", "--output-dir", str(out))
    assert_clean(run, 2, "did not write", "report.md", "--force")
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == [
        "figures", "figures/pic.png", "report.md", "spec.toml"]
    assert (out / "report.md").read_text() == "my notes"
    forced = campaign(tmp_path, str(spec(tmp_path, built.ssp)), "--workers", "1", "--output-dir", str(out),
                      "--force")
    assert_clean(forced, 2, "report.md", "never does, even with --force")
    assert (out / "spec.toml").read_text() == "mine" and (out / "figures" / "pic.png").read_text() == "png"


def test_a_folder_of_another_tool_is_refused(built, tmp_path):
    out = tmp_path / "report"
    out.mkdir()
    (out / "report.md").write_text("the report")
    (out / ".quadfmu-report.json").write_text('{"tool": "quadfmu report", "files": ["report.md"]}\n')
    run = campaign(tmp_path, str(spec(tmp_path, built.ssp)), "--output-dir", str(out), "--force")
    assert_clean(run, 2, "report.md")
    assert (out / "report.md").read_text() == "the report"


@pytest.mark.parametrize(("args", "named"), [
    (["--workers", "0"], "--workers must be between 1 and"),
    (["--scheduler", "tcp://127.0.0.1:notaport"], "is not a scheduler address"),
    (["--scheduler", "gopher://127.0.0.1:8786"], "unknown protocol 'gopher'"),
    (["--scheduler", "tcp://127.0.0.1:1"], "no Dask scheduler reachable there"),
])
def test_a_bad_cluster_request_is_refused_before_the_folder_is_made(built, tmp_path, args, named):
    out = tmp_path / "out"
    started = time.monotonic()
    run = campaign(tmp_path, str(spec(tmp_path, built.ssp)), "--output-dir", str(out), *args)
    assert_clean(run, 2, named)
    assert not out.exists()
    assert time.monotonic() - started < 60  # bounded: a refused connection, not a 20 s timeout per try


@pytest.mark.parametrize(("extra", "params", "named"), [
    ("", '\n[fixed]\n"plant.m" = -1.0\n', '[fixed]'),
    ("", '"controller.epsilon" = { values = [0.002, 0.0] }', '"controller.epsilon"'),
])
def test_a_fixed_or_varied_value_outside_its_domain_is_refused(built, tmp_path, extra, params, named):
    out = tmp_path / "out"
    path = spec(tmp_path, built.ssp, extra=extra, params=params)
    run = campaign(tmp_path, str(path), "--output-dir", str(out))
    assert_clean(run, 2, named, "spec")
    assert "--param" not in run.text
    assert not out.exists()


def test_a_stop_time_off_the_step_grid_is_refused(built, tmp_path):
    run = campaign(tmp_path, str(spec(tmp_path, built.ssp, stop=0.3005)), "--output-dir", "out")
    assert_clean(run, 2, "[campaign] stop_time and step", "whole number")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("params", "named"), [
    ('"position.mission" = { values = [0, 7] }', '"position.mission"'),
    ('"position.tilt_max" = { dist = "uniform", low = -0.1, high = 0.3 }', '"position.tilt_max"'),
    ('"position.n_waypoints" = { values = [2, 99] }', '"position.n_waypoints"'),
])
def test_the_position_loop_is_checked_as_simulate_checks_it(built, tmp_path, params, named):
    flight = built.systems["flight"][0]
    text = SPEC.format(ssp=flight, runs=4, stop=0.3, extra="", params=params).replace(
        '"plant.Iy" = { dist = "uniform", relative = 0.2 }', "")
    path = tmp_path / "flight.toml"
    path.write_text(text)
    run = campaign(tmp_path, str(path), "--output-dir", "out")
    assert_clean(run, 2, named)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("text", "named"), [
    ('[campaign]\nsystem = "{ssp}"\nruns = 1000000000\nstop_time = 0.3\n'
     '[parameters]\n"plant.Iy" = {{ dist = "uniform", relative = 0.2 }}\n', "1,000,000,000 runs"),
    ('[campaign]\nsystem = "{ssp}"\nsampler = "grid"\nstop_time = 0.3\n[parameters]\n'
     '"plant.Iy" = {{ dist = "uniform", low = 0.1, high = 0.2, points = 1000000000000000 }}\n',
     "runs: about"),
])
def test_a_campaign_beyond_the_size_bounds_is_refused_with_its_estimate(built, tmp_path, text, named):
    path = tmp_path / "huge.toml"
    path.write_text(text.format(ssp=built.ssp))
    started = time.monotonic()
    run = campaign(tmp_path, str(path), "--output-dir", "out")
    assert_clean(run, 2, named, "on disk", "of computing", "--force")
    assert time.monotonic() - started < 60 and not (tmp_path / "out").exists()


def test_an_output_name_that_is_not_utf8_is_refused_leaving_nothing(built, tmp_path):
    name = os.fsdecode(b"out-\xff")
    run = campaign(tmp_path, str(spec(tmp_path, built.ssp)), "--output-dir", name)
    assert_clean(run, 2, "not valid UTF-8")
    assert sorted(os.listdir(os.fsencode(tmp_path))) == sorted(
        n for n in os.listdir(os.fsencode(tmp_path)) if b"\xff" not in n)


def test_a_read_only_file_system_is_refused_before_the_run(built, tmp_path):
    if not os.path.isdir("/sys") or os.access("/sys", os.W_OK) and os.path.exists("/sys/quadfmu-out"):
        pytest.skip("no read-only /sys here")
    run = campaign(tmp_path, str(spec(tmp_path, built.ssp)), "--output-dir", "/sys/quadfmu-out")
    assert_clean(run, 2, "/sys/quadfmu-out", "not writable")


def test_a_read_only_folder_is_refused_before_the_run(built, tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes into read-only folders (the read-only file system case covers it)")
    parent = tmp_path / "ro"
    parent.mkdir()
    parent.chmod(0o555)
    try:
        run = campaign(tmp_path, str(spec(tmp_path, built.ssp)), "--output-dir", str(parent / "out"))
        assert_clean(run, 2, str(parent / "out"))
    finally:
        parent.chmod(0o755)


def test_a_full_disk_is_a_named_error_with_no_temporary_file(built, tmp_path, monkeypatch):
    """ENOSPC while a part file is written: an OSError naming the file, its .tmp removed."""
    import pyarrow as pa

    from quadfmu.exits import describe, exit_code
    from quadfmu.studies.campaign import store

    def full(table, where, **kw):
        Path(where).write_bytes(b"half")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(store.pq, "write_table", full)
    target = tmp_path / "part-000000.parquet"
    with pytest.raises(OSError) as got:
        store._atomic_write(pa.table({"run": [1]}), target)
    assert exit_code(got.value) == 2 and str(target) in describe(got.value)
    assert "No space left" in describe(got.value) and list(tmp_path.iterdir()) == []


# -- campaigns that run ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def finished(built, tmp_path_factory):
    """One uninterrupted campaign through the command line: the reference table."""
    base = tmp_path_factory.mktemp("campaign_faults")
    path = spec(base, built.ssp)
    run = campaign(base, str(path), "--workers", "1", "--output-dir", "ref")
    assert_clean(run, 0, "wrote")
    return base, path, table(base / "ref")


def start(base: Path, path: Path, out: str) -> subprocess.Popen:
    tmpdir = base / "TMPDIR"
    tmpdir.mkdir(exist_ok=True)
    env = {**os.environ, "TMPDIR": str(tmpdir), "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "quadfmu.cli", "campaign", str(path), "--workers", "1",
                             "--output-dir", out], cwd=base, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def wait_for_rows(base: Path, out: str, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + 240
    while not list((base / out / "runs").glob("part-*.parquet")):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.02)


@pytest.mark.parametrize(("how", "code"), [
    ("group-SIGINT", 130),
    # the same path with the other signal and exit code: half a minute more, for .ci/run's slow pass
    pytest.param("SIGTERM", 143, marks=pytest.mark.slow)])
def test_an_interrupted_campaign_ends_cleanly_and_resume_completes_the_same_table(finished, how, code):
    base, path, reference = finished
    out = f"stopped-{how}"
    proc = start(base, path, out)
    try:
        wait_for_rows(base, out, proc)
        if how == "group-SIGINT":
            os.killpg(proc.pid, signal.SIGINT)  # the terminal's Ctrl-C: the workers get it too
        else:
            proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    leftovers = sorted(p.name for p in (base / "TMPDIR").iterdir())
    assert_clean(Run(proc.returncode, stdout, stderr, leftovers), code, "interrupted by", "--resume")
    assert len([x for x in stderr.splitlines() if "interrupted" in x]) == 1
    kept = table(base / out)
    assert 0 < kept.num_rows < 8
    assert "failed" not in kept.column("status").to_pylist()  # cancelled runs are not failures
    assert not (base / out / "report.md").exists() and not (base / out / ".quadfmu-campaign.lock").exists()
    again = campaign(base, str(path), "--workers", "1", "--output-dir", out)
    assert_clean(again, 2, "unfinished", "--resume")
    resumed = campaign(base, str(path), "--workers", "1", "--output-dir", out, "--resume")
    assert_clean(resumed, 0, "wrote")
    assert table(base / out).equals(reference)
    assert not (base / out / "runs").exists()  # no empty runs/ folder left


def test_a_finished_campaign_is_not_run_again(finished):
    base, path, reference = finished
    again = campaign(base, str(path), "--workers", "1", "--output-dir", "ref")
    assert_clean(again, 2, "finished", "choose another --output-dir")
    assert "give --resume" not in again.text
    before = (base / "ref" / "report.md").stat().st_mtime_ns
    resumed = campaign(base, str(path), "--workers", "1", "--output-dir", "ref", "--resume")
    assert_clean(resumed, 0, "nothing to run")
    assert "Dask" not in resumed.text and (base / "ref" / "report.md").stat().st_mtime_ns == before
    assert table(base / "ref").equals(reference)


def test_a_damaged_part_file_is_named_and_repair_keeps_every_readable_row(finished):
    import shutil

    base, path, reference = finished
    out = base / "damaged"
    shutil.copytree(base / "ref", out)
    runs = pq.read_table(out / "runs.parquet")
    (out / "runs").mkdir()
    pq.write_table(runs.slice(0, 5).replace_schema_metadata(runs.schema.metadata), out / "runs.parquet")
    (out / "runs" / "part-000007.parquet").write_bytes(b"PAR1 not really")
    meta = (out / "campaign.json").read_text().replace('"finished": true', '"finished": false')
    (out / "campaign.json").write_text(meta)
    run = campaign(base, str(path), "--workers", "1", "--output-dir", str(out), "--resume")
    assert_clean(run, 2, "part-000007.parquet is damaged", "--resume --repair")
    assert (out / "runs" / "part-000007.parquet").read_bytes() == b"PAR1 not really"
    repaired = campaign(base, str(path), "--workers", "1", "--output-dir", str(out), "--resume", "--repair")
    assert_clean(repaired, 0, "part-000007.parquet.damaged", "wrote")
    assert table(out).equals(reference)


def test_another_campaigns_table_is_refused_never_merged(finished, built):
    import shutil

    base, path, _ = finished
    other = spec(base, built.ssp, name="other.toml").read_text().replace("seed = 3", "seed = 4")
    (base / "other.toml").write_text(other)
    out = base / "mixed"
    shutil.copytree(base / "ref", out)
    run = campaign(base, str(base / "other.toml"), "--output-dir", str(out), "--resume")
    assert_clean(run, 2, "another campaign", "spec hash", "campaign id")


def test_one_campaign_per_folder_and_a_stale_lock_is_named(finished):
    import shutil

    base, path, reference = finished
    out = base / "locked"
    shutil.copytree(base / "ref", out)
    meta = (out / "campaign.json").read_text().replace('"finished": true', '"finished": false')
    (out / "campaign.json").write_text(meta)
    lock = out / ".quadfmu-campaign.lock"
    with open(lock, "w") as held:
        held.write(f"pid {os.getpid()} on here since now\n")
        held.flush()
        fcntl.flock(held, fcntl.LOCK_EX)
        run = campaign(base, str(path), "--workers", "1", "--output-dir", str(out), "--resume")
        assert_clean(run, 2, "in use by another quadfmu campaign", f"pid {os.getpid()}")
    lock.write_text("pid 999999 on here since yesterday\n")  # left by a process that died
    run = campaign(base, str(path), "--workers", "1", "--output-dir", str(out), "--resume")
    assert_clean(run, 0, "pid 999999", "no longer running")
    assert table(out).equals(reference) and not lock.exists()


# -- the other commands' cases of issue 17 -------------------------------------------------
@pytest.fixture
def broken_ssp(built, tmp_path) -> Path:
    path = tmp_path / "broken.ssp"
    path.write_bytes(built.ssp.read_bytes()[:3000])  # truncated: not a zip any more
    return path


def test_report_refuses_a_broken_ssp_before_any_worker_or_folder(broken_ssp, tmp_path):
    run = run_cli(["report", "--ssp", str(broken_ssp), "--quick", "--output-dir", "rep"], tmp_path)
    assert_clean(run, 2, str(broken_ssp))
    assert "worker" not in run.text and not (tmp_path / "rep").exists()


@pytest.mark.parametrize("flag", ["--ssp", "--reference"])
def test_validate_refuses_a_broken_input_instead_of_failing_a_case(built, broken_ssp, tmp_path, flag):
    run = run_cli(["validate", "--plant", str(built.fmus["plant"]), flag, str(broken_ssp)], tmp_path)
    assert_clean(run, 2, str(broken_ssp))
    assert "FAILED" not in run.text


def test_a_decimation_beyond_the_step_count_is_warned_about(built, tmp_path):
    run = run_cli(["simulate", str(built.ssp), "--stop-time", "0.01", "--decimate", "50", "--quiet",
                   "--output", "r.csv"], tmp_path)
    assert_clean(run, 0, "--decimate 50 is beyond the run's 10 steps", "only the t = 0 row")


def test_a_double_ctrl_c_on_simulate_leaves_nothing(built, tmp_path):
    tmpdir = tmp_path / "TMPDIR"
    tmpdir.mkdir()
    env = {**os.environ, "TMPDIR": str(tmpdir)}
    for k in range(3):
        argv = [sys.executable, "-m", "quadfmu.cli", "simulate", str(built.ssp), "--stop-time", "30",
                "--quiet", "--output", f"r{k}.csv"]
        proc = subprocess.Popen(argv, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        deadline = time.monotonic() + 120  # the run has started once its results file is open
        while not list(tmp_path.glob(f".r{k}.csv.*.tmp")) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.01)
        time.sleep(0.05 * k)
        proc.send_signal(signal.SIGINT)
        time.sleep(0.01 * k)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
        left = sorted(p.name for p in tmpdir.iterdir())
        assert_clean(Run(proc.returncode, out, err, left), 130, "interrupted")
        assert not list(tmp_path.glob(".r*.tmp"))


# -- a cluster that stops answering (issue 29) ----------------------------------------------
def _workers_of(proc: subprocess.Popen) -> list:
    """The local cluster's worker processes (spawned children of the command), alive."""
    import psutil

    found = []
    for child in psutil.Process(proc.pid).children(recursive=True):
        try:
            if "spawn" in " ".join(child.cmdline()) and child.status() != psutil.STATUS_ZOMBIE:
                found.append(child)
        except psutil.Error:
            continue
    return found


def _start_campaign(base: Path, path: Path, out: str, *args: str) -> subprocess.Popen:
    tmpdir = base / "TMPDIR"
    tmpdir.mkdir(exist_ok=True)
    env = {**os.environ, "TMPDIR": str(tmpdir), "PYTHONUNBUFFERED": "1"}
    logs = base / f"{out}.log"
    return subprocess.Popen([sys.executable, "-m", "quadfmu.cli", "campaign", str(path), "--output-dir", out,
                             *args], cwd=base, env=env, stdout=open(logs, "w"), stderr=subprocess.STDOUT,
                            text=True)


def _ended(proc: subprocess.Popen, base: Path, out: str, timeout: float) -> Run:
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        log = (base / f"{out}.log").read_text()[-3000:]
        pytest.fail(f"the campaign did not end within {timeout} s: {log}")
    text = (base / f"{out}.log").read_text()
    return Run(proc.returncode, text, "", sorted(p.name for p in (base / "TMPDIR").iterdir()))


def _stop_one_worker(base: Path, out: str, proc: subprocess.Popen) -> Any:
    deadline = time.monotonic() + 240
    while True:
        workers = _workers_of(proc)
        if len(workers) >= 2 and list((base / out / "runs").glob("part-*.parquet")):
            workers[0].send_signal(signal.SIGSTOP)
            return workers[0]
        assert proc.poll() is None, (base / f"{out}.log").read_text()
        assert time.monotonic() < deadline, "no runs within 240 s"
        time.sleep(0.05)


def test_a_stopped_worker_costs_a_rerun_not_the_campaign(finished):
    base, path, reference = finished
    out = "stopped-worker"
    proc = _start_campaign(base, path, out, "--workers", "2", "--run-timeout", "10")
    stopped = None
    try:
        stopped = _stop_one_worker(base, out, proc)
        run = _ended(proc, base, out, timeout=300)
    finally:
        if stopped is not None and stopped.is_running():
            stopped.kill()
        if proc.poll() is None:
            proc.kill()
    assert_clean(run, 0, "wrote")
    got = table(base / out)
    assert got.equals(reference), (run.text, got.column("error").to_pylist())  # every run, as unstalled


def test_ctrl_c_ends_a_campaign_whose_worker_is_stopped(finished):
    base, path, _ = finished
    out = "stopped-worker-int"
    proc = _start_campaign(base, path, out, "--workers", "2")
    stopped = None
    try:
        stopped = _stop_one_worker(base, out, proc)
        time.sleep(2)
        proc.send_signal(signal.SIGINT)
        sent = time.monotonic()
        run = _ended(proc, base, out, timeout=120)
        took = time.monotonic() - sent
    finally:
        if stopped is not None and stopped.is_running():
            stopped.kill()
        if proc.poll() is None:
            proc.kill()
    assert_clean(run, 130, "interrupted by SIGINT", "--resume")
    assert took < 60
    assert "failed" not in table(base / out).column("status").to_pylist()


@pytest.fixture
def external_cluster(tmp_path):
    """A ``dask scheduler`` and one ``dask worker`` of our own, as processes: (scheduler, address)."""
    import json

    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("the dask command is not installed beside this Python")
    file = tmp_path / "scheduler.json"
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    sched = subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                              "--scheduler-file", str(file)], cwd=tmp_path, env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = None
    try:
        deadline = time.monotonic() + 60
        while not file.exists() or not file.read_text().strip():
            assert time.monotonic() < deadline and sched.poll() is None, "no scheduler within 60 s"
            time.sleep(0.1)
        address = json.loads(file.read_text())["address"]
        worker = subprocess.Popen([str(dask), "worker", "--scheduler-file", str(file), "--nthreads", "1",
                                   "--nworkers", "1", "--no-dashboard", "--local-directory", str(tmp_path)],
                                  cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        yield sched, address
    finally:
        for p in (worker, sched):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGCONT)
                p.kill()
                p.wait()


@pytest.mark.parametrize("how", ["SIGSTOP", "SIGKILL"])
def test_a_scheduler_that_stops_or_dies_ends_the_campaign_with_a_named_error(
        built, tmp_path, external_cluster, how):
    sched, address = external_cluster
    path = spec(tmp_path, built.ssp, runs=40)
    out = "lost"
    proc = _start_campaign(tmp_path, path, out, "--scheduler", address, "--run-timeout", "5")
    try:
        deadline = time.monotonic() + 240
        while not list((tmp_path / out / "runs").glob("part-*.parquet")):
            assert proc.poll() is None, (tmp_path / f"{out}.log").read_text()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        sched.send_signal(getattr(signal, how))
        sent = time.monotonic()
        run = _ended(proc, tmp_path, out, timeout=120)
        took = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
    assert_clean(run, 1, "Dask scheduler at", "--resume", "runs.parquet")
    assert "internal error" not in run.text and "CancelledError" not in run.text.split("error:")[-1][:40]
    assert took < 60
    assert 0 < table(tmp_path / out).num_rows < 40
