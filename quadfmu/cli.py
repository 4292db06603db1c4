"""Command line: ``quadfmu simulate``, ``quadfmu report``, ``quadfmu validate``."""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from quadfmu.fmi.shared.systems import SYSTEMS

# quadfmu.exits (and the models behind it) is imported in main(), where a Ctrl-C during the
# imports is caught too: the command says "interrupted" (130), never a traceback

DEFAULT_SSP = Path("ssp") / "quadrotor.ssp"
DEFAULT_FLIGHT_SSP = Path("ssp") / "quadrotor_flight.ssp"
SYSTEM_SSPS = {name: sysdef.ssp for name, sysdef in SYSTEMS.items()}
"""System name -> file stem of its SSP."""
SSP_SYSTEMS = {stem: name for name, stem in SYSTEM_SSPS.items()}
SYSTEM_NAMES = tuple(SYSTEM_SSPS)
FMI3_DIR = "fmi3"
"""The FMI 3.0 systems: ssp/fmi3/quadrotor.ssp, ssp/fmi3/quadrotor_flight.ssp (quadfmu.fmi.making.build)."""

COMMANDS = {
    "simulate": ("run the closed loop (default scenario: the seed's experiment)", None),
    "report": ("reproduce the seed's evaluation and go past it (Markdown, HTML, PNG, JSON)",
               "quadfmu.studies.report.command"),
    "validate": ("check a third-party plant FMU against the contract and our plant",
                 "quadfmu.studies.validate"),
    "campaign": ("many runs on Dask from a TOML spec: a parquet table and a summary",
                 "quadfmu.studies.campaign.command"),
}
"""Each subcommand: its line in ``quadfmu --help`` and the module holding its ``add_arguments``
and ``run`` (simulate's are here). Only the module of the command named on the command line is
imported: ``quadfmu --help`` and ``quadfmu simulate`` import neither the campaign (Dask, the
samplers, pyarrow) nor the report nor the validation (tests/unit/test_cli_imports.py)."""


class ProgressBar:
    """A one-line progress bar on stderr, shown only for runs that last a few seconds."""

    def __init__(self, label: str, stream=None, delay: float = 2.0) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.start = time.perf_counter()
        self.delay = delay
        self.shown = False

    def __call__(self, done: int, total: int) -> None:
        elapsed = time.perf_counter() - self.start
        if elapsed < self.delay and done < total:
            return
        if done >= total and not self.shown:
            return
        self.shown = True
        width = 30
        filled = int(width * done / max(total, 1))
        self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] "
                          f"{100.0 * done / max(total, 1):5.1f}% {elapsed:6.1f} s")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()


def default_output(system: str, ssp: str | None) -> str:
    """The results file a run writes without ``--output``: ``results.csv`` for the stand (the
    main command's), ``results-flight.csv`` for the flight system, ``results-<stem>.csv`` for
    any other SSP, so that running another system never replaces the stand's results."""
    if ssp is None or Path(ssp).stem == DEFAULT_SSP.stem:
        return "results.csv" if system == "stand" else f"results-{system}.csv"
    stem = Path(ssp).stem
    return "results-flight.csv" if stem == DEFAULT_FLIGHT_SSP.stem else f"results-{stem}.csv"


def _experiment_text(argv: Sequence[str], what: str) -> str:
    """``--help``'s default stop time or step: that of the SSP named on the command line when
    there is one (its DefaultExperiment), else those of the two shipped systems."""
    from quadfmu.models.scenario import FLIGHT_STOP_TIME, STEP, STOP_TIME

    named = [a for a in argv if a.endswith(".ssp") and not a.startswith("-")]
    if named and asks_help(argv):  # read only for the text it is shown in, not for a run
        try:
            from quadfmu.fmi.running.ssp import experiment_of

            start, stop, step = experiment_of(named[0])
            value = stop if what == "stop" else step
            if value is not None:
                return f"{value:g} s for {named[0]}"
        except Exception:  # noqa: BLE001 - a bad SSP is reported by the run, not by --help
            pass
    if what == "step":
        return f"{STEP:g} s for both shipped systems"
    return (f"{STOP_TIME:g} s for {DEFAULT_SSP} and --system stand, {FLIGHT_STOP_TIME:g} s for "
            f"{DEFAULT_FLIGHT_SSP} and --system flight")


def _add_simulate(sub: argparse._SubParsersAction, common: argparse.ArgumentParser,
                  argv: Sequence[str] = ()) -> None:
    p = sub.add_parser("simulate", help=COMMANDS["simulate"][0], parents=[common])
    p.add_argument("ssp", nargs="?", default=None,
                   help=f"system description (default: {DEFAULT_SSP}; not used by --engine direct)")
    p.add_argument("--engine", choices=("fmpy", "direct"), default="fmpy",
                   help="fmpy: the FMUs through the FMPy master; direct: the core models, no FMI")
    p.add_argument("--system", choices=SYSTEM_NAMES, default=None,
                   help="the system without an SSP: stand (default; ssp/quadrotor.ssp), flight "
                        "(ssp/quadrotor_flight.ssp), or either with motors and sensors, "
                        "stand_sensed (ssp/quadrotor_sensed.ssp) or flight_sensed "
                        "(ssp/quadrotor_flight_sensed.ssp); picks the direct engine's scenario")
    p.add_argument("--fmi", choices=("2", "3"), default=None,
                   help="the system without an SSP over the FMI 2.0 (default) or FMI 3.0 FMUs "
                        "(ssp/fmi3/); a given SSP runs the FMI version of its own FMUs")
    p.add_argument("--stop-time", type=float, default=None,
                   help=f"end of the run, s (default: the stopTime of the system's DefaultExperiment: "
                        f"{_experiment_text(argv, 'stop')})")
    p.add_argument("--step", type=float, default=None,
                   help=f"communication step, s (default: the system's DefaultExperiment: "
                        f"{_experiment_text(argv, 'step')})")
    p.add_argument("--param", action="append", default=[], metavar="COMP.NAME=VALUE",
                   help="parameter override, e.g. controller.robust_mode=0 (repeatable)")
    p.add_argument("--plant", default=None, metavar="FMU",
                   help="use this plant FMU instead of the system's own (fmpy engine)")
    p.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), default="gauss-seidel",
                   help="co-simulation algorithm of the fmpy engine")
    p.add_argument("--record", default=None, metavar="NAMES",
                   help="comma-separated columns to record, e.g. plant.theta,controller.Omega1")
    p.add_argument("--decimate", type=int, default=1, metavar="N",
                   help="record every N-th communication point")
    p.add_argument("--output", default=None,
                   help="results file, .csv or .parquet (default: results.csv for the stand, "
                        "results-flight.csv for the flight system, results-<SSP name>.csv for another "
                        "SSP); written atomically, NAME.partial.EXT if the run fails or is interrupted")
    p.add_argument("--plot", default=None, metavar="PNG",
                   help="also draw the run into this image (.png, .pdf, .svg...)")
    from quadfmu.interrupt import time_limit

    p.add_argument("--step-timeout", type=time_limit, default=None, metavar="S",
                   help="end the run (exit 1, NAME.partial.EXT kept) when one FMU call takes longer than "
                        "S seconds of wall time, naming the component, the call and the time "
                        "(default: no limit)")
    p.add_argument("--run-timeout", type=time_limit, default=None, metavar="S",
                   help="the same for the whole run (default: no limit)")
    p.add_argument("--log-file", default=None, metavar="FILE",
                   help="write every FMU message to FILE (in memory the run keeps only the first and "
                        "last ones, and counts the others)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.add_argument("--strict", action="store_true",
                   help="refuse, rather than warn about, an FMU input that is neither connected nor set")


def _simulate(args: argparse.Namespace) -> int:
    from quadfmu.models.scenario import FLIGHT_STOP_TIME, STEP, STOP_TIME, parse_assignments

    overrides = parse_assignments(args.param)
    system = args.system
    if system is None:  # an SSP named after a system picks its scenario too
        system = SSP_SYSTEMS.get(Path(args.ssp).stem, "stand") if args.ssp is not None else "stand"
    stop = args.stop_time if args.stop_time is not None else (
        FLIGHT_STOP_TIME if system.startswith("flight") else STOP_TIME)
    step = args.step if args.step is not None else STEP
    if args.output is None:
        args.output = default_output(system, args.ssp)
    if args.decimate > 1 and step > 0 and args.decimate * step > stop:
        from quadfmu.exits import warn

        warn("simulate", f"--decimate {args.decimate} is beyond the run's {round(stop / step)} steps "
                         f"({stop:g} s at {step:g} s): only the t = 0 row is recorded")
    progress = None if args.quiet else ProgressBar("simulating")
    record = [n.strip() for n in args.record.split(",") if n.strip()] if args.record is not None else None
    if record == []:
        from quadfmu.exits import warn

        warn("simulate", f"--record {args.record!r} names no column: the file will hold only time")
    from quadfmu.simulate import run_simulation

    default_ssp = Path("ssp") / f"{SYSTEM_SSPS[system]}.ssp"
    if args.fmi is not None and args.ssp is not None:
        from quadfmu.models.errors import ParameterError

        raise ParameterError(f"--fmi {args.fmi} picks the default system; {args.ssp} runs the FMI "
                             "version of its own FMUs: give one or the other")
    if args.fmi == "3":
        default_ssp = default_ssp.parent / FMI3_DIR / default_ssp.name
    return run_simulation(args, overrides, stop, step, record, progress, default_ssp, system)


def main(argv: Sequence[str] | None = None) -> int:
    try:
        return _main(argv)
    except KeyboardInterrupt:  # before a command's own handling (its imports): nothing started
        import signal

        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C: the same ending
        print("quadfmu: interrupted", file=sys.stderr)
        return 130


BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")
"""What OpenBLAS reads, first found first, for the number of threads it starts when numpy loads."""


def one_blas_thread() -> None:
    """``quadfmu simulate`` as a process of its own does no linear algebra (the models are plain
    Python; numpy comes with FMPy and writes large results), yet the OpenBLAS that numpy loads
    starts a thread for each processor when it loads, which costs a short run time
    (docs/performance.md, "The command's start"). One thread, unless the user chose a number
    or numpy is loaded already."""
    import os

    if "numpy" not in sys.modules and not any(name in os.environ for name in BLAS_THREADS):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"


def asks_help(argv: Sequence[str]) -> bool:
    """True when ``argv`` asks for a help text (``-h``, ``--help`` or a prefix of it, before any
    ``--``): only then does ``quadfmu simulate`` open the SSP it names to show that system's
    default experiment (a run reads it once, when it starts)."""
    words = list(argv)
    words = words[:words.index("--")] if "--" in words else words
    return any(a == "-h" or (len(a) > 2 and "--help".startswith(a)) for a in words)  # --he: argparse's


def named_command(argv: Sequence[str]) -> str | None:
    """The subcommand on the command line: its first word that is not an option (the top-level
    parser has no option taking a value), or None (``quadfmu --help``, or no command)."""
    return next((a for a in argv if not a.startswith("-")), None)


def _main(argv: Sequence[str] | None = None) -> int:
    words = list(sys.argv[1:] if argv is None else argv)
    chosen = named_command(words)
    parser = argparse.ArgumentParser(
        prog="quadfmu",
        description="Robust inverse dynamics quadrotor attitude control as FMI 2.0 co-simulation")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True)
    runs = {}
    for name, (text, module) in COMMANDS.items():
        if name != chosen:  # listed in --help, its options and imports left out
            sub.add_parser(name, help=text, parents=[common])
        elif module is None:
            _add_simulate(sub, common, words)
            runs[name] = _simulate
        else:  # light at import: the heavy imports happen in run()
            command = importlib.import_module(module)
            command.add_arguments(sub.add_parser(name, help=text, parents=[common]))
            runs[name] = command.run
    args = parser.parse_args(argv)
    if args.command not in runs:
        parser.error(f"unknown command {args.command}")
    from quadfmu.exits import guarded

    # exit codes and messages: quadfmu/exits.py (0 ok, 1 run failed, 2 bad input, 130/143)
    if argv is None:  # the process's own command line (not a call from Python): see quadfmu.interrupt
        from quadfmu.interrupt import COMMAND, ENDING_PROCESS

        ENDING_PROCESS[0] = True
        COMMAND[0] = f"quadfmu {args.command}"
        if args.command == "simulate":
            one_blas_thread()
    return guarded(args.command, lambda: runs[args.command](args), debug=args.debug)


if __name__ == "__main__":
    sys.exit(main())
