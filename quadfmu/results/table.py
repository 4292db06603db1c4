"""A run's recorded signals in memory: a ``time`` column and ``<component>.<variable>`` columns.

Standard library only: each column is an ``array('d')``, a C buffer of doubles (8 bytes a
value, no Python object per value), which numpy and pyarrow read without a copy. numpy is
imported only when :meth:`Result.array` is called.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

from quadfmu.models.errors import QuadFmuError


class Result:
    """Floats under named columns; the first column is ``time``.

    ``Result(names, rows)`` builds one from rows (tuples, in column order);
    :meth:`from_columns` from columns. ``meta`` holds what is known of the run (engine,
    algorithm, step, parameters, ``partial`` when the run did not finish...).
    :func:`quadfmu.results.write` and :func:`quadfmu.results.read` write and read files."""

    def __init__(self, names: Sequence[str], rows: Iterable[Sequence[float]] | None = None,
                 meta: dict[str, Any] | None = None) -> None:
        self.names = _check_names(names)
        self._cols = [array("d") for _ in self.names]
        for row in rows if rows is not None else ():
            if len(row) != len(self.names):
                raise QuadFmuError(f"a row of {len(row)} values for {len(self.names)} columns")
            for col, v in zip(self._cols, row):
                col.append(v)
        self.meta = dict(meta or {})
        self._index = {n: i for i, n in enumerate(self.names)}

    @classmethod
    def from_columns(cls, names: Sequence[str], columns: Sequence[Any],
                     meta: dict[str, Any] | None = None) -> Result:
        """A result over ``columns`` (each an ``array('d')``, kept as is, or any sequence of
        floats, copied); all must have the same length."""
        res = cls(names, meta=meta)
        if len(columns) != len(res.names):
            raise QuadFmuError(f"{len(columns)} columns for {len(res.names)} names")
        res._cols = [c if isinstance(c, array) and c.typecode == "d" else array("d", c) for c in columns]
        lengths = {len(c) for c in res._cols}
        if len(lengths) > 1:
            raise QuadFmuError(f"columns of different lengths: {sorted(lengths)}")
        return res

    def __len__(self) -> int:
        return len(self._cols[0])

    def _at(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise QuadFmuError(
                f"no column {name!r} in the results; columns: {', '.join(self.names)}") from None

    def column(self, name: str) -> list[float]:
        """The values of one column, in time order."""
        return self._cols[self._at(name)].tolist()

    def buffer(self, name: str) -> array:
        """One column as the ``array('d')`` the result holds (not a copy: do not modify it)."""
        return self._cols[self._at(name)]

    def array(self, name: str | None = None) -> Any:
        """numpy array (a copy) of one column, or of all (rows x columns) when ``name`` is None."""
        import numpy as np

        if name is None:
            out = np.empty((len(self), len(self.names)))
            for j, col in enumerate(self._cols):
                out[:, j] = np.frombuffer(col, dtype=float) if len(col) else 0.0
            return out
        col = self._cols[self._at(name)]
        return np.frombuffer(col, dtype=float).copy() if len(col) else np.empty(0)

    @classmethod
    def read_csv(cls, path: str | Path) -> Result:
        """A results file (.csv, or .parquet) read back: :func:`quadfmu.results.read`."""
        from quadfmu.results.files import read_columns

        return cls.from_columns(*read_columns(path))

    def write(self, path: str | Path) -> Path:
        """Write to ``path`` (.csv or .parquet), atomically: :func:`quadfmu.results.write`."""
        from quadfmu.results.files import write_result

        return write_result(self, path)

    @property
    def time(self) -> list[float]:
        return self._cols[0].tolist()

    @property
    def rows(self) -> _Rows:
        """The rows as a read-only sequence of tuples, built on access (for a few rows: use
        :meth:`column` or :meth:`array` for many)."""
        return _Rows(self._cols)

    def select(self, names: Iterable[str]) -> Result:
        """A result with ``time`` and the given columns only (sharing their buffers)."""
        wanted = ["time"] + [n for n in names if n != "time"]
        return Result.from_columns(wanted, [self._cols[self._at(n)] for n in wanted], self.meta)


class _Rows(Sequence):
    """Rows of a :class:`Result`, as tuples made on access."""

    def __init__(self, cols: list[array]) -> None:
        self._cols = cols

    def __len__(self) -> int:
        return len(self._cols[0])

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [tuple(c[k] for c in self._cols) for k in range(*i.indices(len(self)))]
        return tuple(c[i] for c in self._cols)

    def __iter__(self) -> Iterator[tuple[float, ...]]:
        return zip(*self._cols)

    def __eq__(self, other: object) -> bool:
        """Equal to rows (of a Result, or a list of tuples) holding the same values."""
        if isinstance(other, _Rows):
            return len(self._cols) == len(other._cols) and all(
                a == b for a, b in zip(self._cols, other._cols))
        if isinstance(other, Sequence) and not isinstance(other, str):
            return len(self) == len(other) and all(a == tuple(b) for a, b in zip(self, other))
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]


def _check_names(names: Sequence[str]) -> tuple[str, ...]:
    names = tuple(names)
    if not names or names[0] != "time":
        raise QuadFmuError(f"the first column must be 'time', got {list(names)[:1]}")
    if len(set(names)) != len(names):
        dupes = sorted({n for n in names if names.count(n) > 1})
        raise QuadFmuError(f"duplicate result columns: {', '.join(dupes)}")
    return names


def max_abs_difference(a: Result, b: Result, names: Iterable[str] | None = None) -> dict[str, float]:
    """Largest |a - b| per common column (``names`` to restrict them); both runs must have
    the same time grid. NaN in either makes that column's difference NaN."""
    if len(a) != len(b):
        raise QuadFmuError(f"results differ in length: {len(a)} and {len(b)} rows")
    cols = [n for n in (names if names is not None else a.names) if n in b._index]
    out = {}
    for n in cols:
        worst = 0.0
        for x, y in zip(a.buffer(n), b.buffer(n)):
            diff = abs(x - y)
            if math.isnan(diff):
                worst = math.nan
                break
            worst = max(worst, diff)
        out[n] = worst
    return out
