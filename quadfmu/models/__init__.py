"""What runs inside the FMUs: the quadrotor, the robust IDC law, the wind and disturbance
generator, their parameters and the default scenario, plus the adapter runtime: the adapter
layer (:mod:`quadfmu.models.adapter`) and its two front ends, FMI 2.0 on PythonFMU
(:mod:`quadfmu.models.slave`) and FMI 3.0 on pythonfmu3 (:mod:`quadfmu.models.slave3`).

The build copies this folder whole into every FMU. It imports only the Python standard
library and itself (``slave`` also PythonFMU, ``slave3`` pythonfmu3, each bundled only in the
FMUs of its version): an FMI tool's embedded interpreter needs no package
(``tests/unit/test_layout.py``).
"""

# Every model module is imported with the package, at once. A Python host that runs several of
# our FMUs one after another (fmpy.simulate_fmu, libcosimpy) imports the package from the first
# FMU's resources/, keeps it in sys.modules, and may delete that folder when the FMU is freed;
# a later FMU importing a module not yet loaded (RobustIDC's controller after Wind) would then
# look for it in the deleted folder and fail in fmi2Instantiate. Loaded here, every module is
# in memory before any folder can go. (The front ends, slave.py and slave3.py, import PythonFMU
# or pythonfmu3: each FMU's entry module imports its own, and it is loaded whole the first time.)
from . import (  # noqa: E402, F401
    actuators,
    adapter,
    clock,
    controller,
    errors,
    params,
    plant,
    position,
    scenario,
    sensors,
    trajectory,
    wind,
)
