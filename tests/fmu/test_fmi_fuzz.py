"""Random FMI 2.0 calls and arguments cannot crash a host (issue 17).

Each FMU is driven in its own process by ``fmi_fuzz_driver.py``: random calls in random
states with random arguments (NaN and infinite times and steps, NULL, freed and made-up
component and state pointers, unknown value references, damaged serialized states, a second
fmi2FreeInstance), seeded so that a failure replays with its seed. The process must exit 0,
every refused call must leave the values as they were, and a valid run afterwards on a fresh
instance must equal the same run made before the first random call, bit for bit.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

DRIVER = Path(__file__).with_name("fmi_fuzz_driver.py")


def fuzz(fmu: Path, seed: int, calls: int, tmp_path: Path) -> dict:
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    proc = subprocess.run([sys.executable, str(DRIVER), str(fmu), str(seed), str(calls)], env=env,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, (f"the host process died (exit {proc.returncode}) replaying seed {seed} on "
                                  f"{fmu.name}:\n{proc.stderr[-2000:]}")
    line = next(x for x in proc.stdout.splitlines() if x.startswith("RESULT "))
    return json.loads(line[len("RESULT "):])


FMI2_EXPORTS = 34
"""fmi2GetTypesPlatform ... fmi2GetStringStatus: every function an FMI 2.0 FMU exports."""


def check(result: dict, fmu: Path, seed: int) -> None:
    assert result["refused"] > result["calls"] // 4, "the random calls should hit many refusals"
    assert len(result["called"]) == FMI2_EXPORTS, result["called"]  # every exported function
    assert result["changed"] == [], (fmu.name, seed, result["changed"][:5])
    assert result["final"] == result["reference"], (fmu.name, seed)


@pytest.mark.parametrize("component", ["plant", "controller", "wind", "position"])
def test_random_fmi_calls_leave_the_host_alive_and_the_fmu_sound(built, tmp_path, component):
    fmu = built.fmus.get(component)
    if fmu is None:
        pytest.skip(f"no {component} FMU in this build")
    check(fuzz(fmu, 17, 400, tmp_path), fmu, 17)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
@pytest.mark.parametrize("component", ["plant", "controller", "wind", "position"])
def test_thousands_of_random_fmi_calls_per_seed(built, tmp_path, component):
    fmu = built.fmus.get(component)
    if fmu is None:
        pytest.skip(f"no {component} FMU in this build")
    for seed in range(1, 6):
        check(fuzz(fmu, seed, 5000, tmp_path), fmu, seed)
