"""The campaign's results on disk, written as they arrive.

``DIR/runs/part-NNNNNN.parquet`` holds each batch of finished runs, written to a temporary
name and renamed, so a part is whole or absent. At the end (and when interrupted) the parts
are consolidated into ``DIR/runs.parquet`` (one row per run, in run order), again through a
temporary file. Nothing finished is lost: a resumed campaign reads ``runs.parquet`` and every
part, and runs only the rest. ``DIR/campaign.json`` records what the campaign is (the spec's
digest, its reference runs), so a resume refuses a different spec.

Trajectories, when asked, go to ``DIR/trajectories/run=N/part-0.parquet``: a dataset
partitioned by run (``pyarrow.dataset.dataset(DIR / "trajectories", partitioning="hive")``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from quadfmu.models.errors import QuadFmuError
from quadfmu.studies.campaign.metrics import ATTITUDE_METRICS
from quadfmu.studies.campaign.spec import CampaignSpec
from quadfmu.studies.report.command import _json_safe

_ARROW = {"Real": pa.float64(), "Integer": pa.int64(), "Enumeration": pa.int64(),
          "Boolean": pa.bool_(), "String": pa.string()}


class CampaignDirError(QuadFmuError):
    """The output folder holds another campaign, or nothing to resume."""


def schema(spec: CampaignSpec) -> pa.Schema:
    """Columns of runs.parquet: run, seed, the parameters, the metrics, status, error, wall_s."""
    fields = [pa.field("run", pa.int64(), nullable=False), pa.field("seed", pa.int64(), nullable=False)]
    fields += [pa.field(p.name, _ARROW[p.kind]) for p in spec.parameters]
    fields += [pa.field(m, pa.float64()) for m in metric_columns(spec)]
    fields += [pa.field("status", pa.string(), nullable=False), pa.field("error", pa.string()),
               pa.field("wall_s", pa.float64())]
    return pa.schema(fields)


def metric_columns(spec: CampaignSpec) -> list[str]:
    return ([*ATTITUDE_METRICS] if spec.attitude_metrics else []) + [m.name for m in spec.extra_metrics]


def _atomic_write(table: pa.Table, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


class RunStore:
    """The runs of one campaign in ``out`` (see the module docstring)."""

    def __init__(self, out: Path, spec: CampaignSpec, digest: str) -> None:
        self.out = Path(out)
        self.spec = spec
        self.digest = digest
        self.schema = schema(spec)
        self.parts = self.out / "runs"
        self.final = self.out / "runs.parquet"
        self.meta_path = self.out / "campaign.json"
        self.pending: list[dict[str, Any]] = []
        self._next_part = 0

    # -- opening -------------------------------------------------------------------------
    def open(self, resume: bool, meta: Mapping[str, Any]) -> dict[str, Any]:
        """Create the folder, or check it for a resume; returns the stored metadata."""
        if self.meta_path.exists():
            try:
                stored = json.loads(self.meta_path.read_text())
            except (OSError, json.JSONDecodeError) as err:
                raise CampaignDirError(f"{self.meta_path} is unreadable: {err}") from None
            if not resume:
                raise CampaignDirError(
                    f"{self.out} already holds a campaign ({len(self.done())} runs done): give "
                    "--resume to finish it, or another --output-dir")
            if stored.get("digest") != self.digest:
                raise CampaignDirError(
                    f"{self.out} holds a campaign of another spec or system (its digest differs): "
                    f"the spec there is {self.out / 'spec.toml'}; use another --output-dir")
            self._next_part = 1 + max((int(p.stem.split("-")[1]) for p in self.parts.glob("part-*.parquet")),
                                      default=-1)
            return stored
        if resume:
            raise CampaignDirError(f"--resume: {self.out} holds no campaign to resume")
        if self.final.exists() or (self.parts.exists() and any(self.parts.iterdir())):
            raise CampaignDirError(f"{self.out} holds runs but no campaign.json: use another --output-dir")
        self.parts.mkdir(parents=True, exist_ok=True)
        self.write_meta(meta)
        return dict(meta)

    def write_meta(self, meta: Mapping[str, Any]) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        tmp = self.meta_path.with_name(".campaign.json.tmp")
        tmp.write_text(json.dumps(_json_safe(meta), indent=1) + "\n")
        os.replace(tmp, self.meta_path)

    # -- reading -------------------------------------------------------------------------
    def _files(self) -> list[Path]:
        files = sorted(self.parts.glob("part-*.parquet")) if self.parts.exists() else []
        return ([self.final] if self.final.exists() else []) + files

    def table(self) -> pa.Table:
        """Every finished run, one row each, in run order."""
        tables = [pq.read_table(f, schema=self.schema) for f in self._files()]
        if not tables:
            return self.schema.empty_table()
        table = pa.concat_tables(tables)
        runs = table.column("run").to_pylist()
        first: dict[int, int] = {}
        for i, r in enumerate(runs):
            first.setdefault(r, i)
        order = sorted(first, key=int)
        return table.take([first[r] for r in order])

    def done(self) -> set[int]:
        return {int(r) for f in self._files()
                for r in pq.read_table(f, columns=["run"]).column("run").to_pylist()}

    # -- writing -------------------------------------------------------------------------
    def add(self, row: Mapping[str, Any]) -> None:
        self.pending.append(dict(row))
        if len(self.pending) >= self.spec.flush_every:
            self.flush()

    def flush(self) -> None:
        """Write the pending rows as one part file."""
        if not self.pending:
            return
        table = pa.Table.from_pylist([{f.name: r.get(f.name) for f in self.schema} for r in self.pending],
                                     schema=self.schema)
        self.parts.mkdir(parents=True, exist_ok=True)
        _atomic_write(table, self.parts / f"part-{self._next_part:06d}.parquet")
        self._next_part += 1
        self.pending = []

    def consolidate(self) -> pa.Table:
        """Flush, merge everything into runs.parquet, and remove the merged parts."""
        self.flush()
        merged = self._files()
        table = self.table()
        _atomic_write(table, self.final)
        for f in merged:
            if f != self.final:
                f.unlink(missing_ok=True)
        return table

    def write_trajectory(self, run: int, signals: Mapping[str, Any]) -> None:
        folder = self.out / "trajectories" / f"run={run}"
        folder.mkdir(parents=True, exist_ok=True)
        _atomic_write(pa.table({k: pa.array(v) for k, v in signals.items()}), folder / "part-0.parquet")
