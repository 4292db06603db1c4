"""What runs inside the FMUs: the quadrotor, the robust IDC law, the wind and disturbance
generator, their parameters and the default scenario, plus the PythonFMU adapter runtime
(:mod:`quadfmu.models.slave`).

The build copies this folder whole into every FMU. It imports only the Python standard
library and itself (``slave`` also PythonFMU): an FMI tool's embedded interpreter needs no
package (``tests/unit/test_layout.py``).
"""
