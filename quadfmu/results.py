"""Recorded signals of a run: a time column and ``<component>.<variable>`` columns."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from quadfmu.models.errors import QuadFmuError


class Result:
    """Rows of floats under named columns; the first column is ``time``.

    Rows are kept as tuples while a run appends them (cheap), and turned into a numpy
    array only on request."""

    def __init__(self, names: Sequence[str], rows: list[tuple[float, ...]] | None = None,
                 meta: dict[str, Any] | None = None) -> None:
        if not names or names[0] != "time":
            raise QuadFmuError(f"the first column must be 'time', got {list(names)[:1]}")
        if len(set(names)) != len(names):
            dupes = sorted({n for n in names if list(names).count(n) > 1})
            raise QuadFmuError(f"duplicate result columns: {', '.join(dupes)}")
        self.names = tuple(names)
        self.rows = rows if rows is not None else []
        self.meta = dict(meta or {})
        self._index = {n: i for i, n in enumerate(self.names)}

    def __len__(self) -> int:
        return len(self.rows)

    def column(self, name: str) -> list[float]:
        """The values of one column, in time order."""
        try:
            i = self._index[name]
        except KeyError:
            raise QuadFmuError(
                f"no column {name!r} in the results; columns: {', '.join(self.names)}") from None
        return [row[i] for row in self.rows]

    def array(self, name: str | None = None) -> Any:
        """numpy array of one column, or of all (rows x columns) when ``name`` is None."""
        import numpy as np

        if name is None:
            return np.array(self.rows, dtype=float).reshape(len(self.rows), len(self.names))
        return np.array(self.column(name), dtype=float)

    @property
    def time(self) -> list[float]:
        return [row[0] for row in self.rows]

    def select(self, names: Iterable[str]) -> Result:
        """A result with ``time`` and the given columns only."""
        wanted = ["time"] + [n for n in names if n != "time"]
        idx = []
        for n in wanted:
            if n not in self._index:
                raise QuadFmuError(
                    f"no column {n!r} in the results; columns: {', '.join(self.names)}")
            idx.append(self._index[n])
        return Result(wanted, [tuple(row[i] for i in idx) for row in self.rows], self.meta)

    def write_csv(self, path: str | Path) -> Path:
        """Write the columns as CSV with 17 significant digits (exact round trip)."""
        path = Path(path)
        if path.parent and not path.parent.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(self.names)
            for row in self.rows:
                writer.writerow([repr(float(v)) for v in row])
        return path

    @classmethod
    def read_csv(cls, path: str | Path) -> Result:
        """Read a CSV written by :meth:`write_csv`."""
        path = Path(path)
        if not path.is_file():
            raise QuadFmuError(f"results file {path} does not exist")
        with path.open(newline="") as fh:
            reader = csv.reader(fh)
            try:
                names = next(reader)
            except StopIteration:
                raise QuadFmuError(f"results file {path} is empty") from None
            rows = []
            for line_no, row in enumerate(reader, start=2):
                if len(row) != len(names):
                    raise QuadFmuError(
                        f"{path}:{line_no}: {len(row)} values for {len(names)} columns")
                rows.append(tuple(float(v) for v in row))
        return cls(names, rows)


def max_abs_difference(a: Result, b: Result, names: Iterable[str] | None = None) -> dict[str, float]:
    """Largest |a - b| per common column (``names`` to restrict them); both runs must have
    the same time grid. NaN in either makes that column's difference NaN."""
    if len(a) != len(b):
        raise QuadFmuError(f"results differ in length: {len(a)} and {len(b)} rows")
    cols = [n for n in (names if names is not None else a.names) if n in b._index]
    out = {}
    for n in cols:
        worst = 0.0
        for x, y in zip(a.column(n), b.column(n)):
            diff = abs(x - y)
            if math.isnan(diff):
                worst = math.nan
                break
            worst = max(worst, diff)
        out[n] = worst
    return out
