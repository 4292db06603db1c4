"""The native loader that serves every FMI call itself, against today's code side by side.

    python benchmarks/bench_native_loader.py [--base COMMIT] [--cycles N] [--repeat N]

The code of ``--base`` (default: the commit before the loader served every call, issue 26) is
unpacked with ``git archive`` into a temporary folder (:func:`benchlib.unpack`); each tree
builds its own FMUs (no standalone interpreter, no containers) with the running interpreter,
and is measured in fresh processes, the trees in turn (the order alternating), ``--repeat``
times (the best kept):

* memory per instantiate/free cycle in a C host (``benchmarks/cycle_host.c``: 100 warm-up
  cycles, then ``--cycles``; the growth of the resident set over them, and over their second
  half alone: what every cycle keeps, apart from what is taken once after the warm-up), the
  Wind FMU in FMI 2.0 and FMI 3.0 (target: at most 0.5 kB a cycle; PythonFMU's binary kept
  5.2 kB, pythonfmu3's 0.95 kB), and the first instantiation's time in that host (Python found and started);
* the master's per-step cost on the stand (``simulate_system``, 2 s at 1 ms, Gauss-Seidel)
  and the first ``fmi2Instantiate`` in a Python host (FMPy), new against old;
* foreign threads (issue 27): the plant, the controller and the wind stepped from the C host
  ``tests/interop/c_host/thread_host.c`` on its main thread, from three threads of its own at
  once and from one other thread: the mean cost of a step against the single-thread run
  (target: within 10 %), and the Python thread states the loaders made.

Prints the figures and the ratios; nothing here is a test. ``--record`` keeps them in
docs/figures.json as ``loader.*`` (benchmarks/figures.py), which docs/interop.md quotes.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import child_json, unpack  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BASE = "cf038aa"
"""The last commit before the loader served every call (issue 26)."""
CLEAN = {"PATH": "/usr/bin:/bin"}

_BUILD = """
import json, sys
from pathlib import Path
try:  # the layout since issue 30, else the flat one of the old trees
    from quadfmu.fmi.making.build import build_all, build_fmu
    build_fmu3 = lambda model, out: build_fmu(model, out, fmi="3.0")  # noqa: E731
except ModuleNotFoundError:
    from quadfmu.fmi.build import build_all, build_fmu3
out = Path(sys.argv[1])
res = build_all(out / "fmus", out / "ssp", container=False, log=lambda *a: None, standalone=False)
wind3 = build_fmu3("wind", out / "fmus3")
print(json.dumps({"fmus": {k: str(v) for k, v in res.fmus.items()}, "ssp": str(res.ssp),
                  "wind3": str(wind3)}))
"""

_MASTER = """
import json, sys, time
t0 = time.perf_counter()
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
md = read_model_description(sys.argv[2])
folder = extract(sys.argv[2])
s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="x")
s.instantiate()
first = time.perf_counter() - t0
s.freeInstance()
# an old tree's FMU bundles a package named plain quadfmu (the new ones quadfmu_<build>), which
# its Python put first: forget it, so that the host's code below is this tree's
for name in [m for m in sys.modules if m == "quadfmu" or m.startswith("quadfmu.")]:
    del sys.modules[name]
sys.path[:] = [p for p in sys.path if not p.startswith(str(folder))]
try:  # the layout since issue 30, else the flat one of the old trees
    from quadfmu.fmi.running.master import simulate_system
except ModuleNotFoundError:
    from quadfmu.fmi.master import simulate_system
simulate_system(sys.argv[1], stop_time=0.1, logger=lambda m: None)  # warm
t0 = time.perf_counter()
simulate_system(sys.argv[1], stop_time=2.0, logger=lambda m: None)
print(json.dumps({"first_instantiate_s": first, "step_us": (time.perf_counter() - t0) / 2000 * 1e6}))
"""


def compile_host(source: Path, out: Path) -> Path:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        sys.exit("no C compiler")
    subprocess.run([cc, "-O2", "-std=c99", "-o", str(out), str(source), "-ldl", "-lpthread"], check=True)
    return out


def child(tree: Path, code: str, *args: str) -> dict:
    return child_json(["-c", code, *args], tree, tree)


def unzipped(fmu: str, into: Path) -> tuple[Path, object]:
    from fmpy import extract, read_model_description

    folder = Path(extract(fmu, unzipdir=str(into)))
    return folder, read_model_description(str(folder))


def figures(host: Path, version: str, folder: Path, md, cycles: int) -> dict[str, float]:
    token = md.guid
    proc = subprocess.run([str(host), version, str(folder), md.coSimulation.modelIdentifier, token,
                           str(cycles)],
                          env=CLEAN, capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        print(f"cycle_host {version} {folder.name}: exit {proc.returncode}: {proc.stderr[-500:]}")
        return {}
    return {k: float(v) for k, v in (line.split() for line in proc.stdout.splitlines())}


def thread_figures(host: Path, specs: list[str], mode: str, steps: int) -> dict[str, str]:
    proc = subprocess.run([str(host), mode, str(steps), "0.001", *specs], env=CLEAN, capture_output=True,
                          text=True, timeout=1800)
    if proc.returncode != 0:
        return {"error": proc.stderr[-300:]}
    return dict(line.split(" ", 1) if not line.startswith("fmu ") else line.split(": ", 1)
                for line in proc.stdout.splitlines())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default=BASE, help="the old code's commit")
    parser.add_argument("--cycles", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--steps", type=int, default=2000, help="steps per FMU in the thread runs")
    parser.add_argument("--record", action="store_true",
                        help="record the figures in docs/figures.json (loader.*), rewrite the docs")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()}")
    with tempfile.TemporaryDirectory(prefix="quadfmu_bench_loader_") as tmp:
        work = Path(tmp)
        trees = {"old": unpack(args.base, work / "old_tree"), "new": ROOT}
        cycle_host = compile_host(Path(__file__).with_name("cycle_host.c"), work / "cycle_host")
        thread_host = compile_host(ROOT / "tests" / "interop" / "c_host" / "thread_host.c",
                                   work / "thread_host")
        built = {name: child(tree, _BUILD, str(work / f"build_{name}")) for name, tree in trees.items()}
        results: dict[str, dict] = {name: {} for name in trees}
        specs: dict[str, list[str]] = {}
        cycled: dict[str, dict] = {}
        for name, b in built.items():
            cycled[name] = {"fmi2": ("2", unzipped(b["fmus"]["wind"], work / f"w2_{name}")),
                            "fmi3": ("3", unzipped(b["wind3"], work / f"w3_{name}"))}
            specs[name] = []
            for comp in ("plant", "controller", "wind"):
                folder, md = unzipped(b["fmus"][comp], work / f"{comp}_{name}")
                outs = [str(v.valueReference) for v in md.modelVariables if v.causality == "output"
                        and v.type == "Real"]
                specs[name].append(f"{folder},{md.coSimulation.modelIdentifier},{md.guid},{':'.join(outs)}")
        for r in range(args.repeat):  # the trees in turn, the order alternating: a passing load hits both
            for name in (("old", "new") if r % 2 == 0 else ("new", "old")):
                b = built[name]
                for key, (version, (folder, md)) in cycled[name].items():
                    got = figures(cycle_host, version, folder, md, args.cycles)
                    best = results[name].setdefault(key, got)
                    for k, v in got.items():
                        best[k] = min(best.get(k, v), v)
                got = child(trees[name], _MASTER, b["ssp"], b["fmus"]["plant"])
                best = results[name].setdefault("master", got)
                for k, v in got.items():
                    best[k] = min(best[k], v)
                for mode in ("single", "threads", "other"):
                    got = thread_figures(thread_host, specs[name], mode, args.steps)
                    best = results[name].setdefault(mode, got)
                    if "step_ns" in got and "step_ns" in best:
                        best["step_ns"] = str(min(float(best["step_ns"]), float(got["step_ns"])))
                    if any(got.get(f"fmu {k}") != results[name]["single"].get(f"fmu {k}") for k in range(3)):
                        best["bits"] = "DIFFER from the single-thread run"
    print(f"load average after:  {os.getloadavg()}\n")
    print(f"{'':44} {'old':>12} {'new':>12} {'new/old':>8}")

    def row(label: str, old: float | None, new: float | None, unit: str) -> None:
        ratio = f"{new / old:8.2f}" if old and new else ""
        cells = [f"{x:12.3f}" if x is not None else f"{'-':>12}" for x in (old, new)]
        print(f"{label:44} {cells[0]} {cells[1]} {ratio} {unit}")

    for key, label in (("fmi2", "FMI 2.0"), ("fmi3", "FMI 3.0")):
        row(f"memory per instantiate/free, C host, {label}", results["old"][key].get("kb_per_cycle"),
            results["new"][key].get("kb_per_cycle"), f"kB/cycle over {args.cycles} (target <= 0.5)")
        late = args.cycles - args.cycles // 2
        row("  of it kept by every cycle (the second half)", results["old"][key].get("kb_per_cycle_late"),
            results["new"][key].get("kb_per_cycle_late"), f"kB/cycle, the last {late}")
        row(f"first instantiate, C host, {label}", results["old"][key].get("first_ms"),
            results["new"][key].get("first_ms"), "ms")
    row("master, stand, per step", results["old"]["master"]["step_us"], results["new"]["master"]["step_us"],
        "us")
    row("first fmi2Instantiate, FMPy (import incl.)", results["old"]["master"]["first_instantiate_s"],
        results["new"]["master"]["first_instantiate_s"], "s")
    recorded: dict[str, tuple[float, str, str]] = {}

    def keep(name: str, val: float | None, text: str, unit: str) -> None:
        if val is not None and val == val:
            recorded[name] = (round(val, 4), text, unit)

    for name in ("old", "new"):
        single = float(results[name]["single"].get("step_ns", "nan"))
        for key in ("fmi2", "fmi3"):
            kb, ms = results[name][key].get("kb_per_cycle"), results[name][key].get("first_ms")
            keep(f"loader.cycle_kb.{key}.{name}", kb, f"{kb:.2f} kB" if kb is not None else "", "kB a cycle")
            late = results[name][key].get("kb_per_cycle_late")
            keep(f"loader.cycle_kb_late.{key}.{name}", late, f"{late:.2f} kB" if late is not None else "",
                 "kB a cycle, the second half of the cycles")
            keep(f"loader.first_c_ms.{key}.{name}", ms, f"{ms:.0f}" if ms is not None else "", "ms")
        master = results[name]["master"]
        keep(f"loader.master_step_us.{name}", master["step_us"], f"{master['step_us']:.0f} µs", "µs a step")
        keep(f"loader.first_fmpy_s.{name}", master["first_instantiate_s"],
             f"{master['first_instantiate_s']:.2f} s", "s")
        for mode in ("threads", "other"):
            r = results[name][mode]
            cost = float(r.get("step_ns", "nan"))
            keep(f"loader.thread_ratio.{mode}.{name}", cost / single, f"{cost / single:.2f}×",
                 "cost a step against the single-thread host")
            print(f"{name}: {mode:8} step {cost / 1000:8.2f} us, single-thread {single / 1000:8.2f} us, "
                  f"ratio {cost / single:5.2f} (target <= 1.10), thread states made: "
                  f"{r.get('thread_states', 'n/a (old loader: one made and destroyed per call)')}"
                  f"{'; ' + r['bits'] if 'bits' in r else ''}")
    if args.record:
        load = os.getloadavg()
        recorded["loader.load"] = (round(load[0], 2), f"{load[0]:.1f}", "load average (1 min)")
        from figures import record

        record(recorded, "benchmarks/bench_native_loader.py")


if __name__ == "__main__":
    main()
