"""quadfmu: robust inverse dynamics quadrotor attitude control as FMI 2.0 co-simulation.

The core (``plant``, ``controller``, ``trajectory``, ``wind``, ``engine``) imports only the
Python standard library, so it runs inside PythonFMU FMUs; ``metrics``, ``design``,
``plotting`` and the FMPy master use numpy, scipy and matplotlib.
"""

__version__ = "0.1.0"
