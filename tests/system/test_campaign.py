"""quadfmu campaign: the spec's checks, the designs, and campaigns on Dask.

The campaigns are small (tens of runs of 1.5 s or less) and share one LocalCluster per worker
count; one runs on a separately started ``dask scheduler`` and two ``dask worker`` processes
on 127.0.0.1.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import tomllib

from quadfmu.cli import SSP_SYSTEMS
from quadfmu.studies.campaign import samplers
from quadfmu.studies.campaign.command import run_campaign
from quadfmu.studies.campaign.spec import CampaignSpecError, load, parse

BIN = Path(sys.executable).parent
ONE = '[parameters]\n"plant.m" = { values = [4.0] }\n'
UNCERTAIN = """
[campaign]
system = "{ssp}"
sampler = "random"
runs = 16
seed = 11
stop_time = 1.5
flush_every = 2

[parameters]
"plant.Iy" = {{ dist = "uniform", relative = 0.3 }}
"plant.m" = {{ dist = "normal", mean = 4.493, std = 0.2 }}
"controller.rho" = {{ values = [10.0, 20.0, 40.0] }}
"wind.seed" = {{ dist = "integers", low = 0, high = 1000000 }}
"""


def write_spec(folder: Path, text: str, name: str = "spec.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def same_table(a: Path, b: Path) -> bool:
    """The runs.parquet of two campaigns agree in every column but the wall time, bit for bit."""
    tables = [pq.read_table(x / "runs.parquet").drop(["wall_s"]) for x in (a, b)]
    return tables[0].equals(tables[1])


@pytest.fixture(scope="module")
def clients():
    """Two LocalClusters: one worker and two, process workers of one thread each."""
    from quadfmu.studies.campaign.executor import cluster

    with cluster(workers=1) as one, cluster(workers=2) as two:
        yield {1: one, 2: two}


@pytest.fixture(scope="module")
def uncertain(built, tmp_path_factory, clients):
    """The uncertainty spec, run once on two workers."""
    base = tmp_path_factory.mktemp("campaign")
    spec_path = write_spec(base, UNCERTAIN.format(ssp=built.ssp))
    outcome = run_campaign(load(spec_path), base / "two", client=clients[2], log=lambda _: None)
    return spec_path, base, outcome


# -- the spec --------------------------------------------------------------------------
@pytest.mark.parametrize(("entry", "message"), [
    ('"plant.nope" = { dist = "uniform", low = 1, high = 2 }',
     r'"plant.nope"\]?.*not a parameter.*plant has'),
    ('"plant.Iy" = { dist = "gamma", low = 1, high = 2 }', r'\[parameters\] "plant.Iy": dist must be one of'),
    ('"plant.Iy" = { dist = "uniform", low = 0.3, high = 0.2 }',
     r'"plant.Iy": high .* must exceed low.*empty'),
    ('"plant.Iy" = { values = [] }', r'"plant.Iy": values must be a non-empty list'),
    ('"plant.Iy" = { dist = "normal", mean = 0.2 }', r'"plant.Iy": normal needs std'),
    ('"plant.m" = { values = [4.0, -1.0] }', r'"plant.m": -1.0 is outside the parameter.s domain'),
    ('"wind.seed" = { dist = "uniform", low = 0, high = 9 }', r'"wind.seed": is an Integer parameter'),
    ('"plant.Iy" = { dist = "log-uniform", low = 0, high = 1 }', r'log-uniform needs low > 0'),
    ('"algorithm" = { values = ["euler"] }', r'"algorithm": values must be gauss-seidel or jacobi'),
])
def test_bad_parameters_are_refused_before_anything_runs_naming_the_field(built, tmp_path, entry, message):
    text = f'[campaign]\nsystem = "{built.ssp}"\nruns = 4\n\n[parameters]\n{entry}\n'
    with pytest.raises(CampaignSpecError, match=message):
        load(write_spec(tmp_path, text))


@pytest.mark.parametrize(("text", "message"), [
    ('[campaign]\nsampler = "mc"\n', r"\[campaign\] sampler: must be one of"),
    ('[campaign]\nruns = 0\n' + ONE, r"\[campaign\] runs: must be at least 1"),
    ('[campaign]\nruns = 4\n', r"\[parameters\]: is empty"),
    ('[campaign]\nrunz = 4\n', r"\[campaign\]: unknown field\(s\) runz"),
    ('[campaign]\nsampler = "grid"\n[parameters]\n"plant.m" = { dist = "uniform", low = 4, high = 5 }\n',
     r'"plant.m": a grid axis needs values'),
    ('[campaign]\nsampler = "saltelli"\nruns = 6\n[parameters]\n"plant.m" = { dist = "uniform", low = 4, '
     'high = 5 }\n"plant.Iy" = { dist = "uniform", low = 0.1, high = 0.2 }\n', r"power of 2"),
    ('[campaign]\nruns = 4\n' + ONE + '[specs]\nrms_e_thta = { max = 1 }\n',
     r'\[specs\] "rms_e_thta": no such metric'),
    ('[campaign]\nruns = 4\n' + ONE + '[metrics]\nx = { signal = "plant.nope" }\n',
     r'\[metrics\] "x": signal .plant.nope. is not a Real output'),
])
def test_bad_campaign_fields_are_refused_naming_them(built, tmp_path, text, message):
    import tomllib

    raw = tomllib.loads(text)
    raw.setdefault("campaign", {})["system"] = str(built.ssp)
    with pytest.raises(CampaignSpecError, match=message):
        parse(raw, tmp_path / "spec.toml")


def test_shipped_campaigns_are_valid(built):
    shipped = sorted((Path(__file__).resolve().parents[2] / "campaigns").glob("*.toml"))
    assert len(shipped) >= 3
    for path in shipped:
        # each against the built copy of the system its own [campaign] system names
        stem = Path(tomllib.loads(path.read_text())["campaign"]["system"]).stem
        spec = load(path, system=built.systems[SSP_SYSTEMS[stem]][0])
        assert samplers.total_runs(spec) == len(samplers.design(spec))


# -- designs ---------------------------------------------------------------------------
def test_a_random_run_depends_on_the_seed_and_its_number_only(built, tmp_path):
    small = load(write_spec(tmp_path, UNCERTAIN.format(ssp=built.ssp).replace("runs = 16", "runs = 5")))
    large = load(write_spec(tmp_path, UNCERTAIN.format(ssp=built.ssp), "large.toml"))
    a, b = samplers.design(small), samplers.design(large)
    assert [p.values for p in a] == [p.values for p in b[:5]]
    assert [p.seed for p in a] == [samplers.run_seed(11, i) for i in range(5)]
    assert len({p.values["wind.seed"] for p in b}) == len(b)
    iy = [p.values["plant.Iy"] for p in b]
    assert 0.177 * 0.7 <= min(iy) and max(iy) <= 0.177 * 1.3


def test_lhs_sobol_grid_and_saltelli_designs(built, tmp_path):
    base = f'[campaign]\nsystem = "{built.ssp}"\nseed = 4\n'
    params = ('[parameters]\n"plant.Iy" = { dist = "log-uniform", low = 0.1, high = 0.3 }\n'
              '"plant.m" = { dist = "truncated-normal", mean = 4.5, std = 1.0, low = 4.0, high = 5.0 }\n')
    for sampler in ("lhs", "sobol"):
        spec = load(write_spec(tmp_path, base + f'sampler = "{sampler}"\nruns = 8\n' + params))
        points = samplers.design(spec)
        assert len(points) == 8
        assert all(0.1 <= p.values["plant.Iy"] <= 0.3 and 4.0 <= p.values["plant.m"] <= 5.0 for p in points)
        assert [p.values for p in samplers.design(spec)] == [p.values for p in points]
    lhs = load(write_spec(tmp_path, base + 'sampler = "lhs"\nruns = 8\n' + params))
    iy = [p.values["plant.Iy"] for p in samplers.design(lhs)]
    strata = sorted(int(8 * math.log(x / 0.1) / math.log(3.0)) for x in iy)
    assert strata == list(range(8))  # one point per stratum: a Latin hypercube
    salt = load(write_spec(tmp_path, base + 'sampler = "saltelli"\nruns = 8\n' + params))
    assert len(samplers.design(salt)) == samplers.total_runs(salt) == 8 * 4
    grid = load(write_spec(tmp_path, base + 'sampler = "grid"\n[parameters]\n'
                           '"controller.rho" = { values = [5.0, 10.0] }\n'
                           '"controller.epsilon" = { dist = "log-uniform", low = 1e-4, high = 1e-2, '
                           'points = 3 }\n'
                           '"algorithm" = { values = ["gauss-seidel", "jacobi"] }\n'))
    points = samplers.design(grid)
    assert grid.runs == len(points) == 12
    assert points[0].values == {"controller.rho": 5.0, "controller.epsilon": pytest.approx(1e-4),
                                "algorithm": "gauss-seidel"}
    assert points[-1].values["algorithm"] == "jacobi"


# -- campaigns ---------------------------------------------------------------------------
def test_the_table_has_its_columns_and_is_the_same_with_one_worker_and_two(uncertain, clients):
    spec_path, base, two = uncertain
    table = pq.read_table(base / "two" / "runs.parquet")
    assert table.column_names[:6] == ["run", "seed", "plant.Iy", "plant.m", "controller.rho", "wind.seed"]
    for column in ("rms_e_theta", "max_e_theta", "max_abs_phi", "max_abs_psi", "chattering",
                   "saturated_fraction", "status", "error", "wall_s"):
        assert column in table.column_names
    assert table.column("run").to_pylist() == list(range(16))
    assert set(table.column("status").to_pylist()) <= {"ok", "off_target", "chatters", "diverged", "failed"}
    assert (base / "two" / "report.md").is_file()
    one = run_campaign(load(spec_path), base / "one", client=clients[1], log=lambda _: None)
    assert one.ran == 16
    assert same_table(base / "one", base / "two")


def test_a_row_equals_a_quadfmu_simulate_run_of_its_parameters(uncertain, built, tmp_path):
    from quadfmu.cli import main
    from quadfmu.results import Result
    from quadfmu.studies.campaign.metrics import ATTITUDE_METRICS, attitude_metrics

    _, base, _ = uncertain
    row = pq.read_table(base / "two" / "runs.parquet").to_pylist()[5]
    params = {k: row[k] for k in ("plant.Iy", "plant.m", "controller.rho", "wind.seed")}
    csv = tmp_path / "run.csv"
    argv = ["simulate", str(built.ssp), "--stop-time", "1.5", "--output", str(csv), "--quiet"]
    for k, v in params.items():
        argv += ["--param", f"{k}={v!r}"]
    assert main(argv) == 0
    metrics, _ = attitude_metrics(Result.read_csv(csv), params)
    for name in ATTITUDE_METRICS:
        assert abs(metrics[name] - row[name]) <= 1e-12 * max(1.0, abs(row[name])), name


def test_an_interrupted_campaign_keeps_its_runs_and_resume_runs_only_the_rest(uncertain, clients):
    spec_path, base, _ = uncertain
    out = base / "interrupted"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([str(BIN / "quadfmu"), "campaign", str(spec_path), "--workers", "1",
                             "--output-dir", str(out)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 120
        while not list((out / "runs").glob("part-*.parquet")):
            assert proc.poll() is None, proc.stdout.read().decode()
            assert time.monotonic() < deadline, "no part file within 120 s"
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    kept = pq.read_table(out / "runs.parquet")
    assert 0 < kept.num_rows < 16
    assert not (out / "report.md").exists()
    from quadfmu.studies.campaign.store import CampaignDirError

    with pytest.raises(CampaignDirError, match="--resume"):
        run_campaign(load(spec_path), out, client=clients[2], log=lambda _: None)
    resumed = run_campaign(load(spec_path), out, resume=True, client=clients[2], log=lambda _: None)
    assert resumed.ran == 16 - kept.num_rows and resumed.skipped == kept.num_rows
    assert same_table(out, base / "two")


def test_a_resume_refuses_another_spec(uncertain, tmp_path, clients):
    from quadfmu.studies.campaign.store import CampaignDirError

    spec_path, base, _ = uncertain
    other = load(write_spec(tmp_path, spec_path.read_text().replace("seed = 11", "seed = 12")))
    mine = load(spec_path).digest(load(spec_path).system.read_bytes())[:12]
    theirs = other.digest(other.system.read_bytes())[:12]
    with pytest.raises(CampaignDirError, match=f"another campaign.*spec hash {mine}.*campaign id .*"
                                               f"spec hash {theirs}.*choose another --output-dir"):
        run_campaign(other, base / "two", resume=True, client=clients[2], log=lambda _: None)


def test_a_failing_run_is_recorded_with_its_error_and_the_campaign_goes_on(built, tmp_path, clients):
    # a normal mass of mean 1 kg and std 3 kg draws negative masses: the plant refuses them
    spec = load(write_spec(tmp_path, f'[campaign]\nsystem = "{built.ssp}"\nruns = 8\nseed = 2\n'
                           'stop_time = 0.2\n[parameters]\n'
                           '"plant.m" = { dist = "normal", mean = 1.0, std = 3.0 }\n'))
    outcome = run_campaign(spec, tmp_path / "out", client=clients[2], log=lambda _: None)
    rows = outcome.table.to_pylist()
    assert len(rows) == 8
    failed = [r for r in rows if r["status"] == "failed"]
    assert failed and len(failed) < 8
    for r in rows:
        if r["plant.m"] <= 0:
            assert r["status"] == "failed" and "plant" in r["error"] and math.isnan(r["rms_e_theta"])
        else:
            assert r["error"] is None and math.isfinite(r["rms_e_theta"])
    report = (tmp_path / "out" / "report.md").read_text()
    assert f"| failed | {len(failed)} |" in report


def test_saltelli_gives_sobol_indices_and_a_grid_gives_a_status_map(built, tmp_path, clients):
    salt = load(write_spec(tmp_path, f'[campaign]\nsystem = "{built.ssp}"\nsampler = "saltelli"\nruns = 4\n'
                           'seed = 5\nstop_time = 1.3\n[parameters]\n"plant.Iy" = { dist = "uniform", '
                           'relative = 0.3 }\n"plant.Kmy" = { dist = "uniform", relative = 0.3 }\n',
                           "salt.toml"))
    outcome = run_campaign(salt, tmp_path / "salt", client=clients[2], log=lambda _: None)
    assert outcome.table.num_rows == 16
    report = (tmp_path / "salt" / "report.md").read_text()
    assert "## Sobol indices" in report and "`plant.Kmy`" in report
    assert (tmp_path / "salt" / "figures" / "sobol.png").is_file()
    grid = load(write_spec(tmp_path, f'[campaign]\nsystem = "{built.ssp}"\nsampler = "grid"\n'
                           'stop_time = 1.2\n'
                           '[parameters]\n"controller.rho" = { values = [20.0, 400.0] }\n'
                           '"controller.epsilon" = { values = [0.002, 0.0002] }\n'
                           '"algorithm" = { values = ["gauss-seidel", "jacobi"] }\n'
                           '[campaign.trajectories]\nsignals = ["plant.theta"]\nevery = 100\n', "grid.toml"))
    outcome = run_campaign(grid, tmp_path / "grid", client=clients[2], log=lambda _: None)
    rows = {(r["controller.rho"], r["controller.epsilon"], r["algorithm"]): r["status"]
            for r in outcome.table.to_pylist()}
    assert rows[(20.0, 0.002, "gauss-seidel")] == "ok"
    assert rows[(400.0, 0.0002, "jacobi")] in ("chatters", "diverged")
    report = (tmp_path / "grid" / "report.md").read_text()
    assert "## Status map" in report and (tmp_path / "grid" / "figures" / "status_map.png").is_file()
    import pyarrow.dataset as ds

    traj = ds.dataset(tmp_path / "grid" / "trajectories", partitioning="hive").to_table()
    assert sorted(set(traj.column("run").to_pylist())) == list(range(8))
    assert traj.num_rows == 8 * 13  # 1.2 s at 1 ms, every 100th sample


def test_the_report_executor_on_dask_gives_the_serial_records(built, clients):
    from quadfmu.studies.campaign.executor import DaskExecutor
    from quadfmu.studies.report.runs import SerialExecutor, spec

    specs = [spec("a", "a", {"controller.rho": 10.0}, keep=True), spec("b", "b", {"plant.Iy": 0.2},
             algorithm="jacobi"), spec("c", "c", {"controller.robust_mode": 1})]
    serial = dict(SerialExecutor(built.ssp).run(specs))
    parallel = dict(DaskExecutor(built.ssp, client=clients[2]).run(specs))
    assert sorted(parallel) == [0, 1, 2]
    for i in range(3):
        a, b = serial[i], parallel[i]
        assert b.spec == a.spec and b.error == a.error
        assert np.array_equal(np.array(list(a.metrics.values()), dtype=float),
                              np.array(list(b.metrics.values()), dtype=float), equal_nan=True)
    assert all(np.array_equal(serial[0].signals[k], parallel[0].signals[k]) for k in serial[0].signals)


def test_a_lost_worker_s_runs_are_redone(uncertain, clients):
    import threading

    spec_path, base, _ = uncertain
    client = clients[2]
    victim = next(iter(client.run(os.getpid).values()))
    out = base / "lost"
    killed = {}

    def kill_once_runs_are_under_way() -> None:
        deadline = time.monotonic() + 120
        while not list((out / "runs").glob("part-*.parquet")) and time.monotonic() < deadline:
            time.sleep(0.01)
        killed["rows_done"] = sum(pq.read_table(f).num_rows for f in (out / "runs").glob("part-*.parquet"))
        os.kill(victim, signal.SIGKILL)

    killer = threading.Thread(target=kill_once_runs_are_under_way)
    killer.start()
    outcome = run_campaign(load(spec_path), out, client=client, log=lambda _: None)
    killer.join()
    assert killed["rows_done"] < 16  # the worker died mid-campaign
    assert victim not in client.run(os.getpid).values()
    assert outcome.table.num_rows == 16
    assert set(outcome.table.column("status").to_pylist()) != {"failed"}
    assert same_table(out, base / "two")


# -- a cluster started apart -------------------------------------------------------------
@pytest.fixture
def tcp_cluster(tmp_path):
    """``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1 (real TCP)."""
    scheduler_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(scheduler_file)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists():
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.1)
        for _ in range(2):
            procs.append(subprocess.Popen(
                [str(BIN / "dask"), "worker", "--scheduler-file", str(scheduler_file), "--nthreads", "1",
                 "--nworkers", "1", "--host", "127.0.0.1", "--no-dashboard"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        import json

        from distributed import Client

        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=90)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.mark.slow  # its own scheduler and two workers: half a minute of start-up (.ci/run's slow pass)
def test_a_campaign_on_a_separately_started_cluster_gives_the_same_table(uncertain, tcp_cluster):
    spec_path, base, _ = uncertain
    outcome = run_campaign(load(spec_path), base / "tcp", scheduler=tcp_cluster, log=lambda _: None)
    assert outcome.ran == 16
    assert same_table(base / "tcp", base / "two")
