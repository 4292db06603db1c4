"""How soon the command line answers, old code and new side by side (issue 30).

    .venv/bin/python benchmarks/bench_cli_start.py [--repeat N] [--base COMMIT]

The code of ``--base`` (default: the last commit before issue 30's lazy command line) is
unpacked with ``git archive`` (``bench_system.unpack``); each tree builds its own stand
(``build_fmus.py --no-container`` into a folder of its own). Then, as whole processes started
the way the ``quadfmu`` console script starts (``from quadfmu.cli import main``), the two trees
in turn, the order alternating, ``--repeat`` times each, the best wall time of each kept:

* ``quadfmu --help``;
* ``quadfmu simulate`` of the stand for 1 ms (one step), CSV written: the command's own cost,
  the run itself being nothing.

Each tree's Python files are compiled first (``compileall``) and the children run without
``PYTHONDONTWRITEBYTECODE``, as after an installation: otherwise every start would compile the
project from source again, a cost no user pays twice. The FMUs' own Python files (PythonFMU's
and the components', unpacked into a new folder by every run) are compiled by every run in
both trees alike.

Prints each figure, the new/old ratios, the modules of numpy, Dask, SALib, pyarrow and
matplotlib that each tree's ``--help`` imports, the machine's load before and after, and the
issue's targets: ``--help`` at most 0.15 s, the 1 ms run at most half of the old code's.
"""

from __future__ import annotations

import argparse
import math
import os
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
HEAVY_OF_HELP = ("import contextlib, io, sys\n"
                 "from quadfmu.cli import main\n"
                 "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
                 "    main(['--help'])\n"
                 f"print(' '.join(sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r}))))")


def environment(tree: Path) -> dict[str, str]:
    """The children's environment: ``tree`` first on the path, byte code cached."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(tree)
    return env


def prepare(tree: Path, out: Path) -> Path:
    """Compile ``tree``'s Python files, build its stand into ``out``; the stand's SSP."""
    env = environment(tree)
    where = subprocess.run([sys.executable, "-c", "import quadfmu; print(quadfmu.__file__)"], env=env,
                           cwd=out.parent, check=True, capture_output=True, text=True).stdout.strip()
    if not Path(where).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(f"{tree}: its children import quadfmu from {where}")
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(tree / "quadfmu")], env=env, check=True,
                   capture_output=True)
    subprocess.run([sys.executable, str(tree / "build_fmus.py"), "--no-container", "--fmu-dir",
                    str(out / "fmus"), "--ssp-dir", str(out / "ssp")], env=env, cwd=tree, check=True,
                   capture_output=True)
    return out / "ssp" / "quadrotor.ssp"


def whole_process(tree: Path, args: list[str], cwd: Path) -> float:
    """Wall time of the ``quadfmu`` command ``args`` run from ``tree`` as a process of its own."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", CONSOLE_SCRIPT, *args], env=environment(tree), cwd=cwd,
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return time.perf_counter() - t0


def heavy_of_help(tree: Path, cwd: Path) -> str:
    return subprocess.run([sys.executable, "-c", HEAVY_OF_HELP], env=environment(tree), cwd=cwd, check=True,
                          capture_output=True, text=True).stdout.strip() or "none"


def _load(avg) -> str:
    return ", ".join(f"{x:.2f}" for x in avg)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7,
                        help="timings of each command per tree (the best kept)")
    parser.add_argument("--base", default=BASE, help="the old code's commit")
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error(f"--repeat {args.repeat}: at least 1")
    load_before = os.getloadavg()
    work = Path(tempfile.mkdtemp(prefix="quadfmu_bench_cli_"))
    try:
        trees = {"old": unpack(args.base, work / "old"), "new": ROOT}
        ssp, heavy = {}, {}
        for label, tree in trees.items():
            (work / f"{label}-run").mkdir()
            ssp[label] = prepare(tree, work / f"{label}-run")
            heavy[label] = heavy_of_help(tree, work / f"{label}-run")
        commands = {
            "quadfmu --help": lambda label: ["--help"],
            "quadfmu simulate, 1 ms": lambda label: [
                "simulate", str(ssp[label]), "--stop-time", "0.001", "--quiet", "--output",
                str(work / f"{label}-run" / "r.csv")],
        }
        best = {label: dict.fromkeys(commands, math.inf) for label in trees}
        for k in range(args.repeat):
            for name, argv in commands.items():
                for label in (("old", "new") if k % 2 == 0 else ("new", "old")):
                    wall = whole_process(trees[label], argv(label), work / f"{label}-run")
                    best[label][name] = min(best[label][name], wall)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"machine load: before {_load(load_before)}, after {_load(os.getloadavg())}; "
          f"old: {args.base}, new: the working tree; best of {args.repeat}, whole processes")
    for name in commands:
        old, new = best["old"][name], best["new"][name]
        print(f"{name}: old {old:.3f} s, new {new:.3f} s, new/old {new / old:.2f}")
    print(f"heavy modules imported by --help: old: {heavy['old']}; new: {heavy['new']}")
    help_new = best["new"]["quadfmu --help"]
    ratio = best["new"]["quadfmu simulate, 1 ms"] / best["old"]["quadfmu simulate, 1 ms"]
    print(f"target: quadfmu --help <= {HELP_TARGET:g} s: {help_new:.3f} s, "
          f"{'met' if help_new <= HELP_TARGET else 'NOT met'}")
    print(f"target: the 1 ms simulate <= {SIMULATE_TARGET:g} of the old code's: {ratio:.2f}, "
          f"{'met' if ratio <= SIMULATE_TARGET else 'NOT met'}")


if __name__ == "__main__":
    main()
