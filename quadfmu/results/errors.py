"""The errors of results files (a module of their own, so that the recorder, the table and the
writers can all name them without importing one another)."""

from __future__ import annotations

from quadfmu.models.errors import QuadFmuError


class ResultsWriteError(QuadFmuError):
    """A results file could not be written; the message names it."""


class ResultsFileError(QuadFmuError):
    """A results file is missing, not one of ours, or malformed; the message names it."""
