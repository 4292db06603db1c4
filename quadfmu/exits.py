"""Exit codes of the ``quadfmu`` command, and how an error becomes one line on stderr.

=====  =====================================================================================
code   meaning
=====  =====================================================================================
0      done (``validate``: every case passed)
1      the run failed: an FMU failed or diverged (what was computed is still written),
       ``validate`` found a case that fails, or an internal error
2      bad input or usage: a file, component, variable or value is refused before the run
       (argparse usage errors too); ``validate`` refused the plant FMU
3      ``validate``: INCOMPLETE, no case failed but some case could not run on the plant
       (it lacks a setting the case needs, such as ``on_stand``); never PASSED
130    interrupted by Ctrl-C (SIGINT)
143    stopped by SIGTERM
=====  =====================================================================================

Without ``--debug`` no traceback is shown: a refused input or a failed run is one line
naming the file, component, variable or value at fault and what would be valid (a failed
run adds the FMU's last messages); an unexpected exception is one line too, with the hint to
run again with ``--debug``, which prints the traceback.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Callable

from quadfmu.models.errors import QuadFmuError, SimulationError

OK, FAILED, BAD_INPUT, INCOMPLETE, SIGINT, SIGTERM = 0, 1, 2, 3, 130, 143

_DISK_ERRNOS = frozenset({28, 122, 30, 27})
"""ENOSPC, EDQUOT, EROFS, EFBIG: a write refused by the disk."""


def exit_code(err: BaseException) -> int:
    """The exit code of an error that ended a command."""
    if isinstance(err, KeyboardInterrupt):
        return getattr(err, "exit_code", SIGINT)  # quadfmu.interrupt.Interrupted: 130 or 143
    if isinstance(err, SimulationError):
        return FAILED
    if isinstance(err, QuadFmuError):
        return BAD_INPUT
    if isinstance(err, OSError) and getattr(err, "filename", None):
        return BAD_INPUT
    return FAILED


def describe(err: BaseException) -> str:
    """The message of an error, for one line after ``quadfmu CMD: error:``."""
    if isinstance(err, QuadFmuError):
        return str(err)
    if isinstance(err, OSError) and getattr(err, "filename", None):
        return f"{err.filename}: {err.strerror or err}"
    if isinstance(err, OSError) and err.errno in _DISK_ERRNOS:  # a write without its path: where it may be
        import tempfile

        return (f"{err.strerror or err} (while writing; temporary files go to {tempfile.gettempdir()}, "
                "the outputs where the command was told)")
    if isinstance(err, KeyboardInterrupt):
        return "interrupted"
    text = str(err).splitlines()[0] if str(err) else ""
    return (f"internal error {type(err).__name__}{': ' + text if text else ''} "
            "(run again with --debug for the traceback)")


def _ignore_more_interrupts() -> None:
    """The command is ending on an interrupt: one more Ctrl-C must not kill it mid-message
    (exit -2 instead of 130)."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def guarded(command: str, run: Callable[[], int], debug: bool = False) -> int:
    """Run one command; turn what it raises into a message and an exit code."""
    try:
        return run()
    except SystemExit:
        raise
    except BaseException as err:  # noqa: BLE001 - every error ends as a message and a code
        if debug:
            traceback.print_exc()
        if isinstance(err, KeyboardInterrupt):
            _ignore_more_interrupts()
            said = str(err) if str(err).startswith("interrupted") else "interrupted"
            print(f"quadfmu {command}: {said}", file=sys.stderr)
        else:
            print(f"quadfmu {command}: error: {describe(err)}", file=sys.stderr)
        return exit_code(err)


def warn(command: str, text: str) -> None:
    """A warning on stderr: the run goes on."""
    print(f"quadfmu {command}: warning: {text}", file=sys.stderr)
