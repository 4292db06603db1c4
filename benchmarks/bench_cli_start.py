"""How soon the command line answers, old code and new side by side (issue 30).

    .venv/bin/python benchmarks/bench_cli_start.py [--repeat N] [--base COMMIT] [--record]

The code of ``--base`` (default: the last commit before issue 30's lazy command line) and the
working tree's (``git stash create``: its tracked files as they are now) are unpacked with
``git archive`` (``bench_system.unpack``); each tree builds its own stand (``build_fmus.py
--no-container``). Then, as whole processes started the way the ``quadfmu`` console script
starts (``from quadfmu.cli import main``), the two trees in turn, the order alternating,
``--repeat`` times each:

* ``quadfmu --help``;
* ``quadfmu simulate`` of the stand for 1 ms (one step), CSV written: the command's own cost,
  the run itself being nothing.

Twice: first with no byte code of the project (``PYTHONDONTWRITEBYTECODE=1``, as the shells of
this project's machines set it: every start compiles each module it imports from source), then
with the trees compiled (``compileall``, as after ``pip install``). The FMUs' own Python files
(PythonFMU's and the components', unpacked into a new folder by every run) are read from the
byte code the FMUs carry where the tree's build puts it there (quadfmu.fmi.making.bytecode),
else compiled by every run, in both modes. Between the pairs, ``python -c "import fmpy.fmi2,
fmpy.ssp.ssd"`` as a whole process: the floor of any run through the FMPy master. The best
wall time and the best CPU time (user and system, of the child) are kept apart: on a busy
machine the CPU times are the steadier figures; the targets are read on the wall times of
compiled trees.

Prints each figure, the new/old ratios, the modules of numpy, Dask, SALib, pyarrow and
matplotlib that each tree's ``--help`` imports, the new 1 ms run's imports (each where first
imported, and their own times summed by part: numpy, FMPy, the FMUs' Python, ...: what the run's
start is made of), the machine's load before and after, and the issue's targets: ``--help``
at most 0.15 s, the 1 ms run at most half of the old code's.
``--record`` records the figures in docs/figures.json (``cli.*``: the compiled trees' wall
times and ratios, the CPU ratios; with the date, the machine and its load) and rewrites the
texts that quote them (docs/performance.md, "The command's start").
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_system import unpack  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BASE = "cf038aa"
"""The last commit before issue 30's lazy command line."""
HELP_TARGET = 0.15
"""s, ``quadfmu --help`` as a whole process."""
SIMULATE_TARGET = 0.5
"""new/old, the 1 ms ``quadfmu simulate`` as a whole process."""
HEAVY = ("numpy", "dask", "distributed", "SALib", "pyarrow", "matplotlib", "pandas", "scipy")
CONSOLE_SCRIPT = "import sys; from quadfmu.cli import main; sys.exit(main())"
"""What the ``quadfmu`` console script runs (its ``sys.argv[1:]`` the command line)."""
FMPY_ONLY = "from quadfmu.cli import one_blas_thread; one_blas_thread(); import fmpy.fmi2, fmpy.ssp.ssd"
"""What any run through the FMPy master imports before it does anything, as the command does
it (OpenBLAS asked for one thread first): FMPy's FMI 2.0 calls and its SSD reader
(``fmpy/__init__.py`` brings numpy, attrs and lxml): the floor of a 1 ms ``quadfmu simulate``
as long as the master is FMPy's."""
HEAVY_OF_HELP = ("import contextlib, io, sys\n"
                 "from quadfmu.cli import main\n"
                 "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
                 "    main(['--help'])\n"
                 f"print(' '.join(sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r}))))")


MODES = ("no byte code", "compiled")


def environment(tree: Path, mode: str = MODES[0]) -> dict[str, str]:
    """The children's environment: ``tree`` first on the path; in ``no byte code`` none is
    written (nor, as the trees are unpacked without any, read)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(tree)
    if mode == MODES[0]:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def working_tree() -> str:
    """A commit of the working tree's tracked files as they are now (HEAD when unchanged)."""
    made = subprocess.run(["git", "-C", str(ROOT), "stash", "create"], check=True, capture_output=True,
                          text=True).stdout.strip()
    return made or "HEAD"


def prepare(tree: Path, out: Path) -> Path:
    """Build ``tree``'s stand into ``out``, writing no byte code into ``tree``; its SSP."""
    env = environment(tree)
    where = subprocess.run([sys.executable, "-c", "import quadfmu; print(quadfmu.__file__)"], env=env,
                           cwd=out, check=True, capture_output=True, text=True).stdout.strip()
    if not Path(where).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(f"{tree}: its children import quadfmu from {where}")
    subprocess.run([sys.executable, str(tree / "build_fmus.py"), "--no-container", "--fmu-dir",
                    str(out / "fmus"), "--ssp-dir", str(out / "ssp")], env=env, cwd=tree, check=True,
                   capture_output=True)
    return out / "ssp" / "quadrotor.ssp"


def whole_process(tree: Path, args: list[str], cwd: Path, mode: str,
                  script: str = CONSOLE_SCRIPT) -> tuple[float, float]:
    """Wall and CPU time of the ``quadfmu`` command ``args`` (or another ``script``) run from
    ``tree`` as a process of its own."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", script, *args], env=environment(tree, mode), cwd=cwd,
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime


IMPORTS = ("numpy", "pyarrow", "fmpy", "quadfmu.models", "importlib.metadata", "quadfmu.fmi.making.loader",
           "quadfmu.fmi.making.standalone", "pythonfmu")
"""What the 1 ms run's imports are shown by: each one's first import, with what it imports."""


PARTS = (("numpy", ("numpy",)), ("FMPy, attrs, lxml", ("fmpy", "attr", "lxml")),
         ("the FMUs' Python", ("quadfmu_", "pythonfmu")), ("quadfmu.models", ("quadfmu.models",)),
         ("quadfmu, the rest", ("quadfmu",)), ("pyarrow", ("pyarrow",)))
"""The parts the 1 ms run's imports are summed into (each module's own time, by the first
of these its name starts with; the FMUs' Python: their copies of the models, ``quadfmu_<digest>``,
and their PythonFMU, read from the FMUs' byte code); the rest is ``standard library, other``."""


def _part(name: str) -> str:
    return next((label for label, prefixes in PARTS if name.startswith(prefixes)), "standard library, other")


def import_times(tree: Path, args: list[str], cwd: Path, repeat: int) -> dict[str, float]:
    """ms, the best of ``repeat`` runs under ``python -X importtime`` (compiled tree): each of
    :data:`IMPORTS` (its cumulative time where it is first imported), ``all`` (the sum over
    the imports at the top) and each of :data:`PARTS` (``part: <label>``, own times summed)."""
    best: dict[str, float] = {}
    for _ in range(repeat):
        done = subprocess.run([sys.executable, "-X", "importtime", "-c", CONSOLE_SCRIPT, *args],
                              env=environment(tree, "compiled"), cwd=cwd, check=True, capture_output=True,
                              text=True)
        got = {"all": 0.0}
        for line in done.stderr.splitlines():
            parts = line.split("|")
            if not line.startswith("import time:") or len(parts) != 3 or not parts[1].strip().isdigit():
                continue
            own, cumulative, name = int(parts[0].split(":")[1]) / 1000.0, int(parts[1]) / 1000.0, parts[2]
            if len(name) - len(name.lstrip()) == 1:
                got["all"] += cumulative
            got.setdefault(name.strip(), cumulative)
            key = f"part: {_part(name.strip())}"
            got[key] = got.get(key, 0.0) + own
        keys = ("all", *IMPORTS, *(f"part: {label}" for label, _ in PARTS), "part: standard library, other")
        for key in keys:
            best[key] = min(best.get(key, math.inf), got.get(key, 0.0))
    return best


def heavy_of_help(tree: Path, cwd: Path) -> str:
    return subprocess.run([sys.executable, "-c", HEAVY_OF_HELP], env=environment(tree), cwd=cwd, check=True,
                          capture_output=True, text=True).stdout.strip() or "none"


def _load(avg) -> str:
    return ", ".join(f"{x:.2f}" for x in avg)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7,
                        help="timings of each command per tree and mode (the best kept)")
    parser.add_argument("--base", default=BASE, help="the old code's commit")
    parser.add_argument("--record", action="store_true",
                        help="record the figures in docs/figures.json and rewrite the texts quoting them")
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error(f"--repeat {args.repeat}: at least 1")
    load_before = os.getloadavg()
    work = Path(tempfile.mkdtemp(prefix="quadfmu_bench_cli_"))
    try:
        trees = {"old": unpack(args.base, work / "old"), "new": unpack(working_tree(), work / "new")}
        ssp, heavy, runs = {}, {}, {}
        for label, tree in trees.items():
            runs[label] = work / f"{label}-run"
            runs[label].mkdir()
            ssp[label] = prepare(tree, runs[label])
            heavy[label] = heavy_of_help(tree, runs[label])
        commands = {
            "quadfmu --help": lambda label: ["--help"],
            "quadfmu simulate, 1 ms": lambda label: [
                "simulate", str(ssp[label]), "--stop-time", "0.001", "--quiet", "--output",
                str(runs[label] / "r.csv")],
        }
        best = {(mode, label, name): (math.inf, math.inf) for mode in MODES for label in trees
                for name in commands}
        floor = (math.inf, math.inf)
        for mode in MODES:
            if mode == "compiled":
                for tree in trees.values():
                    subprocess.run([sys.executable, "-m", "compileall", "-q", str(tree / "quadfmu")],
                                   check=True, capture_output=True)
            for k in range(args.repeat):
                for name, argv in commands.items():
                    for label in (("old", "new") if k % 2 == 0 else ("new", "old")):
                        wall, cpu = whole_process(trees[label], argv(label), runs[label], mode)
                        w, c = best[mode, label, name]
                        best[mode, label, name] = (min(w, wall), min(c, cpu))
                if mode == "compiled":  # between the pairs, on the same machine's state
                    wall, cpu = whole_process(trees["new"], [], runs["new"], mode, FMPY_ONLY)
                    floor = (min(floor[0], wall), min(floor[1], cpu))
        imports = import_times(trees["new"], commands["quadfmu simulate, 1 ms"]("new"), runs["new"],
                               args.repeat)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"machine load: before {_load(load_before)}, after {_load(os.getloadavg())}; "
          f"old: {args.base}, new: the working tree; best of {args.repeat}, whole processes")
    for mode in MODES:
        print(f"{mode}:")
        for name in commands:
            (wo, co), (wn, cn) = best[mode, "old", name], best[mode, "new", name]
            print(f"  {name}: wall old {wo:.3f} s, new {wn:.3f} s, new/old {wn / wo:.2f}; "
                  f"CPU old {co:.3f} s, new {cn:.3f} s, new/old {cn / co:.2f}")
    print(f"heavy modules imported by --help: old: {heavy['old']}; new: {heavy['new']}")
    print("the new 1 ms simulate's imports (python -X importtime, compiled, best of the runs, ms; each "
          "where first imported, with what it imports): "
          + ", ".join(f"{k} {v:.0f}" for k, v in imports.items() if not k.startswith("part: ")))
    print("the same imports' own times by part (ms): "
          + ", ".join(f"{k[6:]} {v:.0f}" for k, v in imports.items() if k.startswith("part: ")))
    help_new = best["compiled", "new", "quadfmu --help"][0]
    sim = "quadfmu simulate, 1 ms"
    ratio = best["compiled", "new", sim][0] / best["compiled", "old", sim][0]
    print(f"target: quadfmu --help <= {HELP_TARGET:g} s (compiled): {help_new:.3f} s, "
          f"{'met' if help_new <= HELP_TARGET else 'NOT met'}")
    old_sim = best["compiled", "old", sim]
    print(f"the floor, Python started and FMPy imported (python -c {FMPY_ONLY!r}), nothing run: "
          f"wall {floor[0]:.3f} s, {floor[0] / old_sim[0]:.2f} of the old 1 ms simulate; "
          f"CPU {floor[1]:.3f} s, {floor[1] / old_sim[1]:.2f}")
    print(f"target: the 1 ms simulate <= {SIMULATE_TARGET:g} of the old code's (compiled, wall): "
          f"{ratio:.2f}, {'met' if ratio <= SIMULATE_TARGET else 'NOT met'}")
    if args.record:
        from figures import record

        record(figures_of(best, imports, os.getloadavg(), floor), "benchmarks/bench_cli_start.py")


def figures_of(best: dict, imports: dict[str, float], load,
               floor: tuple[float, float]) -> dict[str, tuple[float, str, str]]:
    """docs/figures.json's ``cli.*`` entries from the best timings (compiled trees), the new
    1 ms run's imports and the floor (:data:`FMPY_ONLY`, wall and CPU)."""
    out = {"cli.load": (load[0], _load(load), "load average")}
    (wo, co) = best["compiled", "old", "quadfmu simulate, 1 ms"]
    out["cli.floor.wall"] = (floor[0], f"{floor[0]:.3f} s", "s")
    out["cli.floor.wall_ratio"] = (floor[0] / wo, f"{floor[0] / wo:.2f}", "floor/old")
    out["cli.floor.cpu_ratio"] = (floor[1] / co, f"{floor[1] / co:.2f}", "floor/old")
    out.update({f"cli.import.{k}": (v, f"{v:.0f} ms", "ms") for k, v in imports.items()
                if not k.startswith("part: ")})
    for key, name in (("help", "quadfmu --help"), ("simulate", "quadfmu simulate, 1 ms")):
        (wo, co), (wn, cn) = best["compiled", "old", name], best["compiled", "new", name]
        out[f"cli.{key}.old"] = (wo, f"{wo:.3f} s", "s")
        out[f"cli.{key}.new"] = (wn, f"{wn:.3f} s", "s")
        out[f"cli.{key}.wall_ratio"] = (wn / wo, f"{wn / wo:.2f}", "new/old")
        out[f"cli.{key}.cpu_ratio"] = (cn / co, f"{cn / co:.2f}", "new/old")
        (wo, co), (wn, cn) = best["no byte code", "old", name], best["no byte code", "new", name]
        out[f"cli.{key}.uncompiled_wall_ratio"] = (wn / wo, f"{wn / wo:.2f}", "new/old")
        out[f"cli.{key}.uncompiled_cpu_ratio"] = (cn / co, f"{cn / co:.2f}", "new/old")
    return out


if __name__ == "__main__":
    main()
