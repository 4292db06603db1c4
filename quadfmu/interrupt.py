"""Stopping a run cleanly on Ctrl-C (SIGINT) or SIGTERM.

While :func:`stop_on_signals` is active (the engines hold it for the duration of a run, the
``quadfmu simulate`` command for its whole work), the first SIGINT or SIGTERM only sets
:data:`STOP`. The stepping loops look at it at every communication point (one list index: no
measurable cost) and stop with :class:`Interrupted`; the usual clean-up then runs (the FMUs are
freed, temporary folders removed, partial results written). So the interrupt never lands
inside an FMU call, where PythonFMU would turn the KeyboardInterrupt into an FMU error.

A second signal of the same kind raises :class:`Interrupted` at once, wherever the program is
(for a run stuck inside one long call); a third gets the previous handler's behaviour.
Outside the main thread (Dask workers, for instance) signals cannot be handled and nothing is
installed.

A run that hangs inside one FMU call (a plant whose ``fmi2DoStep`` never returns) cannot be
stopped by an exception of its own thread, nor can Python run a signal handler while that
thread is in C. :func:`watched` puts a watchdog thread beside such a run: it learns of every
SIGINT/SIGTERM at once through the signal wakeup pipe (written by the C-level handler even
while the run's thread is inside a native call), and it looks at where the run is (its
frames) a few times a second to enforce a wall-time limit per step (per FMU call) and per
run. A limit that expires sets the run's flag, which the loop raises at its next
communication point (a call that returns late); in the ``quadfmu`` command a run that is
still inside the call after :data:`GRACE` seconds, or still running that long after a
signal, is ended by the watchdog: the run's partial results are finished by the callbacks
the engine registered (:data:`HARD_STOPS`), one line says what stopped it, and the process
exits with the code of the ending (1 for a limit, 130 / 143 for a signal).
"""

from __future__ import annotations

import os
import select
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

STOP = [0]
"""The number of the signal that asked the run to stop; 0 while none has."""

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal. ``result`` holds what was recorded up to there.

    A KeyboardInterrupt, so that code which catches Exception lets it through."""

    def __init__(self, signum: int, where: str = "") -> None:
        self.signum = signum
        self.where = where
        self.result: Any = None
        super().__init__(f"interrupted by {signal_name(signum)}{' ' + where if where else ''}")

    @property
    def exit_code(self) -> int:
        """128 + the signal number, as a shell reports a process killed by it: 130, 143."""
        return 128 + self.signum


def signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def check(where: str = "") -> None:
    """Raise :class:`Interrupted` if a signal has asked to stop."""
    if STOP[0]:
        raise Interrupted(STOP[0], where)


_depth = 0
ENDING_PROCESS = [False]
"""True in the ``quadfmu`` command (quadfmu.cli): a run stopped by a signal ends the process,
so the signals are then ignored rather than given back to Python's handlers, whose
KeyboardInterrupt would kill the command mid-ending (exit -2 instead of 130). A library
caller keeps its own handlers."""
COMMAND = ["quadfmu"]
"""The command's name for the line the watchdog prints when it ends the process
(``quadfmu simulate``)."""
_counts: dict[int, int] = {}
_wakeup = [-1]
"""The read end of the signal wakeup pipe while :func:`stop_on_signals` is active; -1 when not."""
_shield = [0]
_pending = [0]


@contextmanager
def shielded() -> Iterator[None]:
    """A clean-up that a second signal must not cut short (FMUs freed, temporary folders
    removed): its immediate :class:`Interrupted` waits until the block ends."""
    _shield[0] += 1
    try:
        yield
    finally:
        _shield[0] -= 1
        if not _shield[0] and _pending[0]:
            signum, _pending[0] = _pending[0], 0
            raise Interrupted(signum, "(again: stopped at once)")


@contextmanager
def stop_on_signals(again: bool = True) -> Iterator[None]:
    """Handle SIGINT and SIGTERM as the module docstring says, for the duration of the block.
    Nested uses share the outermost one; the flag is cleared when the outermost one ends.

    ``again=False`` (the campaign): a second signal only sets the flag too, since an exception
    raised wherever the program is may land inside a library's callback (Dask's garbage
    collector hook swallows it); the loops check the flag instead."""
    global _depth
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if _depth:
        _depth += 1
        try:
            yield
        finally:
            _depth -= 1
        return
    previous = {s: signal.getsignal(s) for s in SIGNALS}
    STOP[0] = 0
    _counts.clear()

    def handler(signum: int, frame: Any) -> None:
        _counts[signum] = _counts.get(signum, 0) + 1
        if not STOP[0]:
            STOP[0] = signum
        if _counts[signum] == 2 and again:
            if _shield[0]:  # inside a clean-up: raised once it is done
                _pending[0] = signum
                return
            raise Interrupted(signum, "(again: stopped at once)")
        if _counts[signum] > 2:
            signal.signal(signum, previous[signum])
            signal.raise_signal(signum)

    for s in SIGNALS:
        signal.signal(s, handler)
    read_end, write_end = os.pipe()
    os.set_blocking(read_end, False)
    os.set_blocking(write_end, False)
    try:
        old_wakeup = signal.set_wakeup_fd(write_end, warn_on_full_buffer=False)
    except ValueError:  # pragma: no cover - only the main thread may set it, and this is it
        old_wakeup = None
    _wakeup[0] = read_end if old_wakeup is not None else -1
    _depth = 1
    try:
        yield
    finally:
        _depth = 0
        _pending[0] = 0
        _wakeup[0] = -1
        if old_wakeup is not None:
            signal.set_wakeup_fd(old_wakeup)
        os.close(read_end)
        os.close(write_end)
        ending = ENDING_PROCESS[0] and STOP[0]
        for s, h in previous.items():
            signal.signal(s, signal.SIG_IGN if ending else h if h is not None else signal.SIG_DFL)
        STOP[0] = 0


# -- runs that hang ----------------------------------------------------------------------------
GRACE = 1.0
"""Seconds a run has, after a limit expired or a signal came, to stop at a communication point
by itself before the watchdog of the ``quadfmu`` command ends it."""
POLL = 0.1
"""Seconds between two looks of the watchdog at the run."""

HARD_STOPS: list[Callable[[BaseException], str | None]] = []
"""What the watchdog calls, last registered first, before it ends the process: each finishes
what its run wrote as partial (and removes its temporary folders), and may return the words
that say what was kept (``wrote r.partial.csv (501 rows, up to the failure)``)."""

Spot = tuple[Any, str]
"""Where a run is: a key that changes whenever it moves on (the step, the call), and the text
that names it (``plant: fmi2DoStep at t = 0.5 s``)."""


@contextmanager
def on_hard_stop(stop: Callable[[BaseException], str | None]) -> Iterator[None]:
    """``stop`` is one of :data:`HARD_STOPS` for the duration of the block."""
    HARD_STOPS.append(stop)
    try:
        yield
    finally:
        HARD_STOPS.remove(stop)


def removing(*folders: Any) -> Any:
    """A block whose temporary ``folders`` the watchdog removes before it ends the process."""
    import shutil

    def stop(err: BaseException) -> None:
        for folder in folders:
            shutil.rmtree(folder, ignore_errors=True)

    return on_hard_stop(stop)


def _hard_stop(err: BaseException, code: int) -> None:
    """End the process from the watchdog: the partial results finished, one line, ``code``."""
    kept = []
    for stop in reversed(list(HARD_STOPS)):
        try:
            said = stop(err)
        except BaseException as late:  # noqa: BLE001 - the process ends whatever a clean-up did
            said = f"could not finish the partial results: {late}"
        if said:
            kept.append(said)
    what = "" if not kept else "; " + "; ".join(kept)
    if isinstance(err, KeyboardInterrupt):
        line = f"{COMMAND[0]}: {err}{what}"
    else:
        line = f"{COMMAND[0]}: error: {err}{what}"
    try:
        sys.stderr.write(line + "\n")
        sys.stderr.flush()
    finally:
        os._exit(code)


@contextmanager
def watched(where: Callable[[Any], Spot | None], step_timeout: float | None = None,
            run_timeout: float | None = None,
            expired_error: Callable[[str, float, str], BaseException] | None = None,
            stop_at: float | None = None) -> Iterator[list[BaseException | None]]:
    """A watchdog beside the block (see the module docstring). ``where(frame)`` says where the
    run is from the innermost frame of the block's thread (None: not in an FMU call).
    ``expired_error(limit_name, seconds, spot_text)`` makes the error of an expired limit.
    Yields the run's flag: ``[None]``, or the error the loop must raise at its next
    communication point. Without limits and outside the main thread it watches nothing.

    ``stop_at`` (a ``time.monotonic()``) is a caller's own end of the run (limit name
    ``stop_at``): past it the flag is set as for ``run_timeout``, but it never ends the
    process; a call that then does not return is still ended by ``step_timeout``."""
    flag: list[BaseException | None] = [None]
    limits = [x for x in (step_timeout, run_timeout) if x is not None]
    for x in limits:
        if not (x > 0 and x == x):
            raise ValueError(f"a time limit must be a number of seconds > 0, got {x!r}")
    if stop_at is not None:
        if not (stop_at == stop_at and abs(stop_at) != float("inf")):
            raise ValueError(f"stop_at must be a finite time.monotonic(), got {stop_at!r}")
        limits.append(stop_at)
    main = threading.current_thread() is threading.main_thread()
    if not limits and not (main and ENDING_PROCESS[0]):
        yield flag
        return
    ident = threading.get_ident()
    done = threading.Event()
    make = expired_error or (lambda name, seconds, text: TimeoutError(
        f"{text}: did not return within {seconds:g} s ({name})"))

    def spot() -> Spot | None:
        frame = sys._current_frames().get(ident)
        try:
            return where(frame) if frame is not None else None
        except Exception:  # noqa: BLE001 - a frame seen mid-change: looked at again next time
            return None
        finally:
            del frame

    wake = _wakeup[0] if main else -1
    # The end of the block wakes a watchdog asleep in select() at once, as done.set() wakes one
    # asleep in done.wait(): a short run does not wait out the rest of a POLL for it.
    ended_r, ended_w = os.pipe() if wake >= 0 else (-1, -1)

    def watch() -> None:
        nonlocal wake
        started = time.monotonic()
        last_key, since = None, started
        ending_at: float | None = None
        ending: tuple[BaseException, int] | None = None
        soft = False  # the flag holds stop_at's error, which a limit may still replace
        while not done.is_set():
            if wake >= 0:
                try:
                    ready = select.select([wake, ended_r], [], [], POLL)[0]
                except (OSError, ValueError):  # the pipe closed: the block is ending
                    wake, ready = -1, []
                if ended_r in ready:
                    return
                if ready:
                    try:
                        got = os.read(wake, 64)
                    except OSError:
                        got = b""
                    signums = [b for b in got if b in SIGNALS]
                    if signums and ending is None and ENDING_PROCESS[0]:
                        here = spot()
                        text = f"inside {here[1]}" if here is not None else "inside a call"
                        late = f"{text}, which had not returned {GRACE:g} s later"
                        ending = (Interrupted(signums[0], late), 128 + signums[0])
                        ending_at = time.monotonic() + GRACE
            elif done.wait(POLL):
                return
            now = time.monotonic()
            here = spot()
            if here is not None and here[0] != last_key:
                last_key, since = here[0], now
            if flag[0] is None or soft:
                err = None
                if run_timeout is not None and now - started > run_timeout:
                    text = here[1] if here is not None else "the run"
                    err = make("--run-timeout", run_timeout, text)
                elif step_timeout is not None and here is not None and now - since > step_timeout:
                    err = make("--step-timeout", step_timeout, here[1])
                if err is not None:
                    flag[0], soft = err, False
                    if main and ENDING_PROCESS[0] and ending is None:
                        ending, ending_at = (err, 1), now + GRACE
                elif flag[0] is None and stop_at is not None and now >= stop_at:
                    text = here[1] if here is not None else "the run"
                    flag[0], soft = make("stop_at", stop_at - started, text), True
            if ending is not None and ending_at is not None and now >= ending_at and not done.is_set():
                _hard_stop(*ending)

    thread = threading.Thread(target=watch, name="quadfmu-watchdog", daemon=True)
    thread.start()
    try:
        yield flag
    finally:
        done.set()
        if ended_w >= 0:
            os.write(ended_w, b"\0")
        thread.join(timeout=1.0)
        if ended_r >= 0:
            os.close(ended_w)
            if not thread.is_alive():  # else it may still select() on it: left to the process's end
                os.close(ended_r)


def time_limit(text: str) -> float:
    """An ``argparse`` type: a wall-time limit in seconds, a finite number > 0."""
    import argparse
    import math

    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"a time limit must be a number of seconds > 0, got {text!r}")
    return value
