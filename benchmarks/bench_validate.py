"""What the diagnosis of a failed validation costs: the suite with and without it (issue 30).

    .venv/bin/python benchmarks/bench_validate.py [--repeat N] [--record]

A third-party plant lacking K_m and Jp (tests/interop/thirdparty/, EulerPlant ``no_km_jp``:
8 of the suite's 11 cases fail) is validated against our plant, the full suite, ``--repeat``
times each way in one process, the order alternating: with ``--no-diagnosis``, and with the
diagnosis at its default budget (``DIAGNOSIS_BUDGET``: twice the suite's own time, no rerun
going on past it). The reference's runs are made afresh by every call, as by the command.

Prints, for the best of each: the whole call's wall time, the suite's and the diagnosis's own
times as the report gives them, the ratio of the call with the diagnosis to the call without
(the budget allows 3x) and the diagnosis's verdicts (how many of the 8 failures it explained
within the budget). ``--record`` records them in docs/figures.json (``validate.*``) and rewrites
docs/third-party-plant.md's text that quotes them.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "interop" / "thirdparty"))
sys.path.insert(0, str(Path(__file__).resolve().parent))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2, help="calls each way (default 2)")
    ap.add_argument("--record", action="store_true",
                    help="record the figures in docs/figures.json and the texts quoting them")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error(f"--repeat must be at least 1, got {args.repeat}")
    from benchlib import alternating, load_text
    from build import build_euler_plant

    from quadfmu.fmi.making.build import build_all
    from quadfmu.studies import validate as val

    with tempfile.TemporaryDirectory(prefix="quadfmu_bench_validate_") as tmp:
        base = Path(tmp)
        built = build_all(base / "fmus", base / "ssp", container=False, log=lambda *_: None)
        plant = build_euler_plant(base / "plants", variant="no_km_jp")
        best: dict[str, tuple[float, dict, list[str]]] = {}
        for k in range(args.repeat):
            for label in alternating(k, ("without", "with")):
                started = time.perf_counter()
                report, _ = val.validate(plant, reference=built.fmus["plant"], ssp=built.ssp,
                                         diagnosis=label == "with")
                took = time.perf_counter() - started
                verdicts = [c.diagnosis["verdict"] if c.diagnosis else "-" for c in report.cases
                            if c.status == "fail"]
                print(f"  {label:>7} the diagnosis: {took:6.1f} s  (suite {report.timing['suite_s']:.1f} s, "
                      f"diagnosis {report.timing['diagnosis_s']:.1f} s)  {' '.join(verdicts)}", flush=True)
                if label not in best or took < best[label][0]:
                    best[label] = (took, report.timing, verdicts)
    (without, _, _), (with_, timing, verdicts) = best["without"], best["with"]
    explained = verdicts.count("explained")
    ratio = with_ / without
    avg = os.getloadavg()
    load = load_text(avg)
    print(f"\nfull suite, {len(verdicts)} failed cases; best of {args.repeat}; load {load}")
    print(f"  without the diagnosis {without:.1f} s; with it {with_:.1f} s: {ratio:.2f}x "
          f"(budget {1 + val.DIAGNOSIS_BUDGET:g}x)")
    print(f"  within that call: suite {timing['suite_s']:.1f} s, diagnosis {timing['diagnosis_s']:.1f} s "
          f"({timing['diagnosis_s'] / timing['suite_s']:.2f}x the suite; budget {val.DIAGNOSIS_BUDGET:g}x)")
    print(f"  explained {explained} of {len(verdicts)}: {', '.join(sorted(set(verdicts)))}")
    if args.record:
        from figures import record

        record({"validate.without": (without, f"{without:.1f} s", "s"),
                "validate.with": (with_, f"{with_:.1f} s", "s"),
                "validate.ratio": (ratio, f"{ratio:.2f}x", "with/without"),
                "validate.explained": (explained, f"{explained} of {len(verdicts)}", "cases"),
                "validate.load": (avg[0], load, "load average")},
               "benchmarks/bench_validate.py")
    return 0


if __name__ == "__main__":
    sys.exit(main())
