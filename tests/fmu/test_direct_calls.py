"""The native loader's direct calls (quadfmu/fmi/native/pyslave.h) answer as PythonFMU does.

fmi2SetReal, fmi2GetReal and fmi2DoStep of quadfmu's FMUs are served by the loader straight
into the Python slave; ``QUADFMU_DIRECT_CALLS=0`` leaves them to PythonFMU's C++ layer. The
same script of calls (``direct_calls_driver.py``: steps, refusals of each served call, the
error state, the status values of the last step, a log category filter, an FMU state, a reset)
must give the same statuses, the same values bit for bit and the same messages either way;
and the master's results must not depend on it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

DRIVER = Path(__file__).with_name("direct_calls_driver.py")
DRIVER3 = Path(__file__).with_name("direct_calls_driver3.py")


def transcript(fmu: Path, tmp_path: Path, direct: bool, driver: Path = DRIVER) -> list:
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    env.pop("QUADFMU_DIRECT_CALLS", None)
    if not direct:
        env["QUADFMU_DIRECT_CALLS"] = "0"
    proc = subprocess.run([sys.executable, str(driver), str(fmu)], env=env, capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, f"the host died (exit {proc.returncode}):\n{proc.stderr[-2000:]}"
    line = next(x for x in proc.stdout.splitlines() if x.startswith("TRANSCRIPT "))
    return json.loads(line[len("TRANSCRIPT "):])


@pytest.mark.parametrize("component", ["plant", "controller", "wind"])
def test_direct_calls_answer_what_pythonfmu_answers(built, tmp_path, component):
    fmu = built.fmus[component]
    served = transcript(fmu, tmp_path, direct=True)
    forwarded = transcript(fmu, tmp_path, direct=False)
    assert [e for e in served if e[0] == "direct"] == [["direct", 1]] * 2  # also after fmi2Reset
    assert [e for e in forwarded if e[0] == "direct"] == [["direct", 0]] * 2
    strip = [e for e in served if e[0] != "direct"]
    assert strip == [e for e in forwarded if e[0] != "direct"]
    # the script did reach what it is about: refusals of each served call, the slave's error
    # state, the fatal messages of exceptions, a filtered log, steps after the reset
    kinds = {(e[0], e[1]) for e in strip if e[0] in ("set", "get", "step")}
    assert {("get", 3), ("step", 3), ("step", 0), ("get", 0)} <= kinds
    fatal = [e for e in strip if e[0] == "log" and e[2] == 4]
    assert any("[getReal] PyObject_CallMethod" in e[4] for e in fatal)
    if component != "wind":  # the wind has no input to set
        assert ("set", 3) in kinds
        assert any("[setReal] PyObject_CallMethod" in e[4] for e in fatal)
        assert any(e[0] == "log" and "is not finite" in e[4] for e in strip)
    assert ["terminated", 1] in strip and ["lastSuccessfulTime", "nan"] in strip
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("component", ["plant", "controller"])
def test_fmi3_direct_calls_answer_what_pythonfmu3_answers(built3, tmp_path, component):
    """The FMI 3.0 front end serves fmi3SetFloat64/GetFloat64/DoStep the same way, with
    pythonfmu3's (cppfmu's) semantics: its step results (status, terminateSimulation), its
    lastSuccessfulTime, its logger's debug flag and category filter."""
    fmu = built3.fmus3[component]
    served = transcript(fmu, tmp_path, direct=True, driver=DRIVER3)
    forwarded = transcript(fmu, tmp_path, direct=False, driver=DRIVER3)
    assert [e for e in served if e[0] == "direct"] == [["direct", 1]] * 2
    assert [e for e in forwarded if e[0] == "direct"] == [["direct", 0]] * 2
    strip = [e for e in served if e[0] != "direct"]
    assert strip == [e for e in forwarded if e[0] != "direct"]
    kinds = {(e[0], e[1]) for e in strip if e[0] in ("set", "get", "step")}
    assert {("set", 3), ("get", 3), ("step", 3), ("step", 0), ("get", 0)} <= kinds
    fatal = [e for e in strip if e[0] == "log" and e[1] == 4]
    assert any("[setFloat64] PyObject_CallMethod" in e[3] for e in fatal)
    assert any("[getFloat64] PyObject_CallMethod" in e[3] for e in fatal)
    assert list(tmp_path.iterdir()) == []


def test_the_master_uses_direct_calls_and_its_results_do_not_depend_on_them(built, monkeypatch):
    from quadfmu.fmi import instance
    from quadfmu.fmi.master import simulate_system

    seen: list[bool] = []
    raw_calls = instance.Component.raw_calls

    def spy(self, clock, h):
        calls = raw_calls(self, clock, h)
        seen.append(self.direct_calls)
        return calls

    monkeypatch.setattr(instance.Component, "raw_calls", spy)
    quiet = {"logger": lambda m: None, "stop_time": 0.5}
    served = simulate_system(built.ssp, **quiet)
    assert seen == [True] * 3
    monkeypatch.setenv("QUADFMU_DIRECT_CALLS", "0")
    forwarded = simulate_system(built.ssp, **quiet)
    assert seen[3:] == [False] * 3
    assert served.names == forwarded.names and len(served) == 501
    assert np.array_equal(served.array(), forwarded.array())
