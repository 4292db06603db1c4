"""``quadfmu campaign SPEC.toml [--workers N | --scheduler ADDRESS] [--output-dir DIR] [--resume]``.

The spec is read and checked whole first (nothing runs on a bad spec). Then the reference
runs (the campaign's fixed setting without robust term, once per step and algorithm), then the
design's runs on the Dask cluster, each row written to ``DIR/runs/`` as it arrives, then
``DIR/runs.parquet`` and the summary ``DIR/report.md`` with its figures.
"""

from __future__ import annotations

import argparse
import datetime
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadfmu.studies.campaign.executor import RETRIES, Task, cluster, run_campaign_task, ship
from quadfmu.studies.campaign.samplers import Point, design
from quadfmu.studies.campaign.spec import MASTER_SETTINGS, CampaignSpec, load
from quadfmu.studies.campaign.store import RunStore, metric_columns
from quadfmu.studies.report.runs import RECORD


class Progress:
    """A one-line progress bar on a terminal stream: done/total, runs/s, ETA, failures."""

    def __init__(self, total: int, stream: Any = None, label: str = "campaign", every: float = 0.5) -> None:
        self.total = total
        self.stream = stream if stream is not None else sys.stderr
        self.label = label
        self.every = every
        self.start = time.perf_counter()
        self.last = -math.inf
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, done: int, failed: int = 0, final: bool = False) -> None:
        now = time.perf_counter()
        if not final and now - self.last < (self.every if self.tty else 10.0):
            return
        self.last = now
        elapsed = now - self.start
        rate = done / elapsed if elapsed > 0 else 0.0
        left = self.total - done
        eta = datetime.timedelta(seconds=round(left / rate)) if rate > 0 else "?"
        width = 30
        filled = int(width * done / max(self.total, 1))
        line = (f"{self.label} [{'#' * filled}{'.' * (width - filled)}] {done}/{self.total} runs "
                f"{rate:5.2f} runs/s  ETA {eta}" + (f"  ({failed} failed)" if failed else ""))
        self.stream.write(("\r" if self.tty else "") + line + ("\n" if final or not self.tty else ""))
        self.stream.flush()


@dataclass
class Outcome:
    """What a campaign did: its folder, the table, and this invocation's counts."""

    out: Path
    table: Any
    ran: int
    skipped: int
    interrupted: bool = False
    wall: float = 0.0


def _settings(spec: CampaignSpec, values: Mapping[str, Any]) -> tuple[dict[str, Any], float | None, str]:
    """A point's component overrides (fixed, then varied), step and algorithm."""
    overrides = {**spec.fixed, **{k: v for k, v in values.items() if k not in MASTER_SETTINGS}}
    return overrides, values.get("step", spec.step), values.get("algorithm", spec.algorithm)


def _task(spec: CampaignSpec, run: int, overrides: dict[str, Any], step: float | None, algorithm: str,
          keep_trajectory: bool = True) -> Task:
    record = set(RECORD) if spec.attitude_metrics else set()
    record |= {m.signal for m in spec.extra_metrics} | set(spec.trajectory_signals)
    trajectory = ((spec.trajectory_signals, spec.trajectory_every)
                  if spec.trajectory_signals and keep_trajectory else None)
    return Task(run, overrides, spec.stop_time, step, algorithm, tuple(sorted(record)), spec.attitude_metrics,
                tuple((m.name, m.signal, m.stat, m.after) for m in spec.extra_metrics), trajectory,
                spec.renew_after)


def reference_key(step: float | None, algorithm: str) -> str:
    return f"{algorithm}@{step!r}"


def run_campaign(spec: CampaignSpec, out: Path, workers: int | None = None, scheduler: str | None = None,
                 resume: bool = False, stream: Any = None,
                 log: Callable[[str], None] | None = None, client: Any = None) -> Outcome:
    """Run (or finish) a campaign into ``out``; see the module docstring. ``client``: an
    open ``distributed.Client`` to use instead of ``workers`` or ``scheduler``."""
    from distributed import as_completed

    from quadfmu.studies.campaign.metrics import status_of

    log = log or (lambda text: print(text, flush=True))
    started = time.perf_counter()
    system_bytes = spec.system.read_bytes()
    digest = spec.digest(system_bytes)
    store = RunStore(out, spec, digest)
    points = design(spec)
    meta = store.open(resume, {"digest": digest, "name": spec.name, "spec": str(spec.path),
                               "system": str(spec.system), "sampler": spec.sampler, "runs": len(points),
                               "parameters": spec.names, "references": {}})
    (out / "spec.toml").write_text(spec.path.read_text())
    done = store.done()
    todo = [p for p in points if p.run not in done]
    log(f"quadfmu campaign: {spec.name}: {len(points)} runs ({spec.sampler}), {len(done)} already done, "
        f"{len(todo)} to run, into {out}")
    outcome = Outcome(out, None, 0, len(done))
    interrupted = False
    failed = 0
    try:
        with cluster(workers, scheduler, client) as client:
            data, sha = ship(client, spec.system)
            log(f"  Dask: {len(client.scheduler_info().get('workers', {}))} worker(s) at "
                f"{client.scheduler.address}")
            references = dict(meta.get("references") or {})
            if spec.attitude_metrics:
                references = _references(client, data, sha, spec, points, references)
                meta["references"] = references
                store.write_meta(meta)
            futures = {}
            for p in todo:
                overrides, step, algorithm = _settings(spec, p.values)
                task = _task(spec, p.run, overrides, step, algorithm)
                futures[client.submit(run_campaign_task, data, sha, task, key=f"run-{digest[:8]}-{p.run}",
                                      retries=RETRIES, pure=False)] = p
            progress = Progress(len(todo), stream)
            progress(0)
            for future in as_completed(futures):
                p = futures[future]
                row = _row(future, p, spec)
                _, step, algorithm = _settings(spec, p.values)
                ref = references.get(reference_key(step, algorithm))
                row["status"] = status_of(row, ref, spec.attitude_metrics)
                failed += row["status"] == "failed"
                trajectory = row.pop("trajectory", None)
                if trajectory is not None:
                    store.write_trajectory(p.run, trajectory)
                store.add(row)
                outcome.ran += 1
                progress(outcome.ran, failed)
            progress(outcome.ran, failed, final=True)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        outcome.table = store.consolidate()
    outcome.interrupted = interrupted
    outcome.wall = time.perf_counter() - started
    if interrupted:
        log(f"\ninterrupted: {outcome.table.num_rows} of {len(points)} runs are in {store.final}; "
            "run the same command with --resume to finish")
        return outcome
    from quadfmu.studies.campaign.summary import write_summary

    report = write_summary(spec, out, outcome.table, meta)
    log(f"wrote {store.final} ({outcome.table.num_rows} runs) and {report} in {outcome.wall:.1f} s")
    return outcome


def _row(future: Any, p: Point, spec: CampaignSpec) -> dict[str, Any]:
    """The table row of a finished task; a task that raised (a worker lost too often, a bug)
    is a failed run with that error."""
    try:
        got = future.result()
    except Exception as err:  # KilledWorker and the like: recorded, never fatal
        got = {"run": p.run, "error": f"{type(err).__name__}: {err}".splitlines()[0], "wall_s": math.nan,
               "diverged": True, **{m: math.nan for m in metric_columns(spec)}}
    row = {"run": p.run, "seed": p.seed, **p.values}
    row.update({k: v for k, v in got.items() if k != "run"})
    return row


def _references(client: Any, data: Any, sha: str, spec: CampaignSpec, points: Sequence[Point],
                known: dict[str, Any]) -> dict[str, Any]:
    """The metrics of the reference run (fixed setting, no robust term) per step and algorithm."""
    if spec.reference is None:
        return known
    pairs = {}
    for p in points:
        _, step, algorithm = _settings(spec, p.values)
        pairs.setdefault(reference_key(step, algorithm), (step, algorithm))
    missing = {k: v for k, v in pairs.items() if k not in known}
    futures = {k: client.submit(run_campaign_task, data, sha,
                                _task(spec, -1, {**spec.fixed, **spec.reference}, step, alg, False),
                                pure=False, retries=RETRIES)
               for k, (step, alg) in missing.items()}
    out = dict(known)
    for k, f in futures.items():
        got = f.result()
        out[k] = {"step": pairs[k][0], "algorithm": pairs[k][1], "error": got["error"],
                  **{m: got[m] for m in got if m not in ("run", "error", "wall_s", "trajectory")}}
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", help="the campaign spec (TOML; examples in campaigns/)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="local Dask workers, one process each (default: one per core)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786 "
                            "(default: $DASK_SCHEDULER_ADDRESS, else a local cluster)")
    parser.add_argument("--output-dir", default=None, metavar="DIR",
                        help="where runs.parquet, report.md and figures/ go (default campaign-<spec name>)")
    parser.add_argument("--resume", action="store_true",
                        help="finish the campaign in DIR: run only the runs it does not have")
    parser.add_argument("--system", default=None, metavar="SSP",
                        help="run this .ssp instead of the spec's [campaign] system")


def run(args: argparse.Namespace) -> int:
    spec = load(args.spec, args.system)
    out = Path(args.output_dir) if args.output_dir else Path(f"campaign-{Path(args.spec).stem}")
    outcome = run_campaign(spec, out, args.workers, args.scheduler, args.resume)
    return 130 if outcome.interrupted else 0
