"""The systems table: the systems of the project by name, with their SSP, container FMU,
components and loop, and the SSP namespaces both the writer (:mod:`quadfmu.fmi.making.ssp`) and
the reader (:mod:`quadfmu.fmi.running.ssp`) use.

Standard library only, so the command line reads the system names from here at no cost: the
connections, stop time and parameter values of a system come from the models
(:mod:`quadfmu.fmi.shared.loops`), imported when first asked for.
"""

from __future__ import annotations

FMUS = {"plant": "QuadrotorPlant", "controller": "RobustIDC", "wind": "Wind"}
"""Component name in the system -> FMU model name (and adapter file in components/)."""
ALL_FMUS = {**FMUS, "position": "PositionController", "sensors": "Sensors"}
"""Every component FMU the build makes."""


class SystemDef:
    """One system the build writes: its SSP, its container FMU and its parameter sets.

    A plain class, not a dataclass: ``dataclasses`` (with ``inspect``) would be most of what
    ``import quadfmu.cli`` costs; :meth:`replace` is ``dataclasses.replace``."""

    __slots__ = ("name", "ssp", "container", "title", "description", "components", "loop", "settings",
                 "_parameters")

    def __init__(self, name: str, ssp: str, container: str, title: str, description: str,
                 components: dict[str, str], loop: str, settings: tuple[str, ...] = ()):
        self.name = name
        """``stand``, ``flight``, ...: the name ``--system`` takes."""
        self.ssp = ssp
        """File stem of ``ssp/<ssp>.ssp`` (and of its text folder ``ssp/<ssp>/``)."""
        self.container = container
        """Model name of the container FMU ``fmus/<container>.fmu``."""
        self.title = title
        """Name of the SSD system."""
        self.description = description
        self.components = components
        """Component name -> FMU model name, in the SSD's (and the result columns') order."""
        self.loop = loop
        """Its closed loop, a key of :data:`quadfmu.fmi.shared.loops.LOOPS`: the connections and
        the stop time."""
        self.settings = settings
        """Keys of :data:`quadfmu.fmi.shared.loops.SETTINGS`, in order: the values it sets."""
        self._parameters: dict[str, object] | None = None

    def replace(self, **changes) -> SystemDef:
        """A copy with ``changes`` (the constructor's arguments by name)."""
        fields = {k: getattr(self, k) for k in self.__slots__ if not k.startswith("_")}
        unknown = set(changes) - set(fields)
        if unknown:
            raise TypeError(f"SystemDef has no field(s) {sorted(unknown)}")
        return SystemDef(**{**fields, **changes})

    def __repr__(self) -> str:
        return f"SystemDef({self.name!r})"

    @property
    def connections(self) -> tuple[tuple[str, str, str, str], ...]:
        """(start element, connector, end element, connector) of every connection."""
        from quadfmu.fmi.shared.loops import LOOPS

        return LOOPS[self.loop][0]

    @property
    def stop_time(self) -> float:
        from quadfmu.fmi.shared.loops import LOOPS

        return LOOPS[self.loop][1]

    @property
    def parameters(self) -> dict[str, object]:
        """``comp.name`` -> value written into the .ssv sets over the tables' defaults."""
        if self._parameters is None:
            from quadfmu.fmi.shared.loops import SETTINGS

            self._parameters = {name: value for key in self.settings for name, value in SETTINGS[key].items()}
        return self._parameters


def _components(*components: str) -> dict[str, str]:
    """Component name -> FMU model name of ``components``, in that order (the SSD's)."""
    return {c: ALL_FMUS[c] for c in components}


_STAND = ("plant", "controller", "wind")
_FLIGHT = (*_STAND, "position")

SYSTEMS = {system.name: system for system in (
    SystemDef("stand", "quadrotor", "QuadrotorSystem", "QuadrotorAttitudeControl",
              "Robust IDC attitude loop: wind -> plant <-> controller",
              _components(*_STAND), "stand"),
    SystemDef("flight", "quadrotor_flight", "QuadrotorFlight", "QuadrotorFreeFlight",
              "Free flight: position loop -> robust IDC -> plant (off the stand), wind",
              _components(*_FLIGHT), "flight", ("flight",)),
    SystemDef("stand_sensed", "quadrotor_sensed", "QuadrotorSensedSystem", "QuadrotorSensedAttitudeControl",
              "Robust IDC attitude loop with motors and sensors: "
              "wind -> plant -> sensors -> controller -> plant",
              _components(*_STAND, "sensors"), "stand_sensed", ("motors",)),
    SystemDef("flight_sensed", "quadrotor_flight_sensed", "QuadrotorFlightSensed",
              "QuadrotorSensedFreeFlight",
              "Free flight with motors and sensors: "
              "position loop -> robust IDC -> plant (off the stand) -> sensors -> robust IDC, wind",
              _components(*_FLIGHT, "sensors"), "flight_sensed", ("flight", "motors")),
    SystemDef("stand_observer", "quadrotor_observer", "QuadrotorObserverSystem",
              "QuadrotorObserverAttitudeControl",
              "The sensed stand with the observer-based robust IDC and the sensors as their datasheet "
              "gives them: wind -> plant -> sensors -> controller -> plant",
              _components(*_STAND, "sensors"), "stand_sensed", ("motors", "observer")),
    SystemDef("flight_observer", "quadrotor_flight_observer", "QuadrotorFlightObserver",
              "QuadrotorObserverFreeFlight",
              "Free flight with motors, the sensors as their datasheet gives them and the observer-based "
              "robust IDC: position loop -> robust IDC -> plant -> sensors -> robust IDC, wind",
              _components(*_FLIGHT, "sensors"), "flight_sensed", ("flight", "motors", "observer")),
)}
"""The systems of the project, by name."""

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"


def qname(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"
