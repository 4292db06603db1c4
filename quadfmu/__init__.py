"""quadfmu: robust inverse dynamics quadrotor attitude control as FMI 2.0 co-simulation.

``quadfmu.models`` runs inside the FMUs (standard library only); ``quadfmu.fmi`` builds and
drives them from the host; ``quadfmu.studies`` holds the analyses on top. The map is at the top
of docs/design.md. This file ships inside the FMUs too: keep it free of imports.
"""

__version__ = "0.1.0"
