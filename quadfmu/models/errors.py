"""The project's exceptions: few, named, and each message names what is at fault."""

from __future__ import annotations


class QuadFmuError(Exception):
    """Base class of every error raised on purpose by :mod:`quadfmu`."""


class ParameterError(QuadFmuError, ValueError):
    """A parameter has a value outside its domain, or a name nobody knows."""


class InputError(QuadFmuError, ValueError):
    """An input signal is not finite or lies outside its physical domain."""


class SimulationError(QuadFmuError, RuntimeError):
    """A run could not go on (an FMU returned an error, the state diverged...).

    ``result`` holds what was recorded up to the failing step, so nothing computed is lost."""

    def __init__(self, message: str, result: object = None) -> None:
        super().__init__(message)
        self.result = result
