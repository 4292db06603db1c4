"""FMI 2.0 calls that crashed hosts inside PythonFMU's C++ are answered, and the host lives (issue 26).

``fmi2_hostile_driver.py`` makes them through the FMU's binary, in its own process: the FMU
unpacked in a folder whose name has a non-ASCII character, ``%``, ``#`` and ``?``; ten refused
fmi2GetString/fmi2SetString; a NULL instanceName and fmuResourceLocation; FMI 3.0's reserved
start-time value reference set in FMI 2.0; fmi2FreeInstance while another thread steps the
instance. With PythonFMU's binary behind the loader each of these took the host down (SIGSEGV
or abort); the loader serves every call itself now.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

DRIVER = Path(__file__).with_name("fmi2_hostile_driver.py")


@pytest.mark.parametrize("component", ["plant", "wind"])
def test_calls_that_crashed_pythonfmu_are_answered_and_the_host_lives(built, tmp_path, component):
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    proc = subprocess.run([sys.executable, str(DRIVER), str(built.fmus[component])], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"the host died (exit {proc.returncode}):\n{proc.stderr[-2000:]}"
    got = json.loads(next(x for x in proc.stdout.splitlines() if x.startswith("RESULT "))[len("RESULT "):])
    assert "%23" in got["uri"] and "%3F" in got["uri"] and "%25" in got["uri"] and "%C3%A9" in got["uri"]
    ran = got["run in the odd folder"]
    assert len(ran) > 0 and got["outputs after the refusals"] == ran
    assert got["get String"] == got["set String"] == 3
    assert got["set FMI 3.0's start-time reference"] == 3
    assert got["instantiate with NULL instanceName"] == "NULL"
    assert got["instantiate with NULL fmuResourceLocation"] == "NULL"
    assert "instanceName is NULL" in got["message for NULL instanceName"]
    assert "fmuResourceLocation is NULL" in got["message for NULL fmuResourceLocation"]
    assert got["steps before the free, then the refusal"] == [True, 3]
    assert list(tmp_path.iterdir()) == []
