"""Campaign throughput on Dask, the per-run overhead, and the full report's wall time.

    .venv/bin/python benchmarks/bench_campaign.py [--runs N] [--report] [--serial-report]

* runs per minute of the default scenario (10 s at 1 ms, Gauss-Seidel) with 1 and 2 local
  workers, after a warm-up task per worker (the cluster's start and the sessions' loading are
  one-off costs, printed apart);
* the per-run overhead: a campaign run on one worker (task, session reset, metrics, transfer)
  against one in-process ``simulate_system`` run of the same scenario;
* with ``--report``: ``quadfmu report`` (full plan) on the default workers, and with
  ``--serial-report`` also ``--serial``, the way it ran before (README: about 80 s).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def master_run_time(ssp: Path, repeats: int) -> float:
    from quadfmu.fmi.master import simulate_system
    from quadfmu.studies.report.runs import RECORD

    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        simulate_system(ssp, record=RECORD, logger=lambda m: None)
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def throughput(ssp: Path, workers: int, runs: int) -> tuple[float, float, float]:
    """(runs per minute, start-up s, seconds per run) of ``runs`` default-scenario tasks."""
    from distributed import wait

    from quadfmu.studies.campaign.command import _task
    from quadfmu.studies.campaign.executor import cluster, run_campaign_task, ship
    from quadfmu.studies.campaign.spec import parse

    spec = parse({"campaign": {"system": str(ssp), "runs": runs, "stop_time": 10.0},
                  "parameters": {"wind.seed": {"dist": "integers", "low": 0, "high": 1000}}},
                 ssp.parent / "bench.toml")
    started = time.perf_counter()
    with cluster(workers=workers) as client:
        data, sha = ship(client, ssp)
        names = list(client.scheduler_info()["workers"])
        warm = [client.submit(run_campaign_task, data, sha, _task(spec, -1 - i, {}, None, "gauss-seidel"),
                              pure=False, workers=[w]) for i, w in enumerate(names)]
        wait(warm)
        startup = time.perf_counter() - started
        t0 = time.perf_counter()
        futures = [client.submit(run_campaign_task, data, sha, _task(spec, i, {"wind.seed": i}, None,
                                                                     "gauss-seidel"), pure=False)
                   for i in range(runs)]
        results = client.gather(futures)
        wall = time.perf_counter() - t0
    assert all(r["error"] is None for r in results)
    return 60.0 * runs / wall, startup, wall / runs


def report_time(serial: bool) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [str(Path(sys.executable).parent / "quadfmu"), "report", "--output-dir", tmp]
        cmd += ["--serial"] if serial else []
        started = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, cwd=ROOT)
        return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=24, help="runs per throughput measurement (default 24)")
    parser.add_argument("--report", action="store_true", help="also time the full quadfmu report")
    parser.add_argument("--serial-report", action="store_true", help="and the full report with --serial")
    args = parser.parse_args()
    from quadfmu.fmi.build import build_all

    with tempfile.TemporaryDirectory() as tmp:
        ssp = build_all(Path(tmp) / "fmus", Path(tmp) / "ssp", container=False, log=lambda *_: None).ssp
        master = master_run_time(ssp, 5)
        print(f"in-process master run (simulate_system, 10 s at 1 ms): {master:.3f} s (median of 5)")
        rates = {}
        for workers in (1, 2):
            rate, startup, per_run = throughput(ssp, workers, args.runs)
            rates[workers] = rate
            print(f"{workers} worker(s): {rate:6.1f} runs/min ({per_run:.3f} s per run; cluster start and "
                  f"warm-up {startup:.1f} s, once)")
            if workers == 1:
                print(f"  per-run overhead of a campaign run against the in-process master run: "
                      f"{100.0 * (per_run / master - 1.0):+.1f} %")
        print(f"speed-up 2 workers / 1 worker: {rates[2] / rates[1]:.2f}x")
    if args.report or args.serial_report:
        print(f"quadfmu report (full plan), Dask on the default workers: {report_time(False):.1f} s")
    if args.serial_report:
        print(f"quadfmu report (full plan) --serial: {report_time(True):.1f} s")


if __name__ == "__main__":
    main()
