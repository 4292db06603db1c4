"""Several of our FMUs, one after another, in one plain Python host.

``fmpy.simulate_fmu`` unpacks each FMU into a temporary folder and deletes it when the run
ends; PythonFMU imports the bundled ``quadfmu`` package from there and Python keeps it in
``sys.modules``. A later FMU that needed a module not yet loaded then looked for it in the
deleted folder, and ``fmi2Instantiate`` failed (``cannot import name 'controller' from
'quadfmu.models'``); the container FMU aborted the host with a panic of FMPy's runtime. The
run is a subprocess: this test process guards FMPy's unloading (tests/conftest.py), a user's
script does not.
"""

from __future__ import annotations

import subprocess
import sys

SCRIPT = """
import sys
from fmpy import simulate_fmu
for path in sys.argv[1:]:
    result = simulate_fmu(path, stop_time=0.2, output_interval=0.001)
    print(path.rsplit("/", 1)[-1], len(result))
"""


def test_fmpy_runs_every_fmu_one_after_another_in_one_process(built, tmp_path):
    order = [built.fmus["wind"], built.fmus["wind"], built.fmus["controller"], built.fmus["position"],
             built.fmus["plant"], built.container, built.systems["flight"][1]]
    proc = subprocess.run([sys.executable, "-c", SCRIPT, *map(str, order)], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.splitlines()
    assert len(lines) == len(order) and all(line.endswith(" 201") for line in lines), proc.stdout
