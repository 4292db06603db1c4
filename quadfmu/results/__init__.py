"""Recorded signals of a run and their files.

* :mod:`.table`: :class:`Result`, the signals in memory (standard library only);
* :mod:`.recorder`: :class:`Recorder`, the observer that the engines feed, streaming to files
  (standard library only);
* :mod:`.files`: the CSV and Parquet writers, atomic output, :func:`read` (numpy, pyarrow;
  imported only when a file is written or read).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from quadfmu.results.errors import ResultsFileError, ResultsWriteError
from quadfmu.results.recorder import Recorder
from quadfmu.results.table import Result, max_abs_difference

if TYPE_CHECKING:
    from collections.abc import Iterable

__all__ = ["Recorder", "Result", "ResultsFileError", "ResultsWriteError", "max_abs_difference", "read",
           "write"]


def read(path: str | Path, columns: Iterable[str] | None = None) -> Result:
    """Read a results file written by quadfmu (.csv or .parquet) as a :class:`Result`;
    ``columns`` reads only those (and ``time``). See :func:`quadfmu.results.files.read_columns`
    for what ``meta`` holds."""
    from quadfmu.results.files import read_columns

    return Result.from_columns(*read_columns(path, columns))


def write(result: Result, path: str | Path) -> Path:
    """Write ``result`` to ``path`` (.csv or .parquet, by the extension), atomically; see
    :func:`quadfmu.results.files.write_result`."""
    from quadfmu.results.files import write_result

    return write_result(result, path)
