"""``fmus/QuadrotorSystem.fmu``: the closed loop as one FMPy container FMU.

With it, ``fmpy simulate fmus/QuadrotorSystem.fmu --output-interval 0.001`` flies the
default scenario with nothing but FMPy. Note that ``fmpy simulate`` steps a co-simulation
FMU at the output interval, not at ``--step-size``. The container steps its three FMUs at
its fixed internal step of 1 ms and exchanges their signals between steps. That is a
Jacobi-type exchange, so it matches ``quadfmu simulate --algorithm jacobi``.

FMPy 0.3.32's container has three bugs that are worked around here:

* ``write_configuration`` writes the FMI 2 type name ``Real`` into the connections, which
  its runtime rejects. The connection variables are retyped ``Float64``.
* The runtime reads container variable k at index k-1, so ``time`` must be the first
  variable.
* ``parallelDoStep=True`` aborts the process; it stays False.

Its initialization exchanges every connection once, in the configuration's order, and never
again before the first step (``Container::exitInitializationMode`` in
``native/container-fmu/container-fmu/src/lib.rs``: one ``updateConnections``, then each inner
``exitInitializationMode``). The master instead propagates outputs to inputs until nothing
changes. So the container's connections are written in data-flow order
(:func:`initialization_order`): with it, the one pass reaches the master's values.
"""

from __future__ import annotations

import hashlib
import shutil
import tempfile
import uuid
import zipfile
from pathlib import Path

from quadfmu.fmi.making.description import fix_model_description
from quadfmu.fmi.making.loader import BUILD_TARGETS, wrap
from quadfmu.fmi.shared.archive import write_zip
from quadfmu.fmi.shared.components import BuildError, load_component
from quadfmu.fmi.shared.systems import SYSTEMS, SystemDef
from quadfmu.models.adapter import Var
from quadfmu.models.scenario import STEP

_FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}

_ATTITUDE = (
    ("plant", "phi", "rad", "Roll angle"),
    ("plant", "theta", "rad", "Pitch angle"),
    ("plant", "psi", "rad", "Yaw angle"),
)
"""The plant's Euler angles, which every container exposes."""
_ROTOR_COMMANDS = (
    ("controller", "Omega1", "rad/s", "Rotor 1 (front) speed command"),
    ("controller", "Omega2", "rad/s", "Rotor 2 (left) speed command"),
    ("controller", "Omega3", "rad/s", "Rotor 3 (rear) speed command"),
    ("controller", "Omega4", "rad/s", "Rotor 4 (right) speed command"),
)
"""The controller's rotor-speed commands, which every container exposes."""

EXPOSED_OUTPUTS = (
    *_ATTITUDE,
    ("plant", "phi_dot", "rad/s", "Roll angle rate"),
    ("plant", "theta_dot", "rad/s", "Pitch angle rate"),
    ("plant", "psi_dot", "rad/s", "Yaw angle rate"),
    ("controller", "phi_ref", "rad", "Roll reference"),
    ("controller", "theta_ref", "rad", "Pitch reference"),
    ("controller", "psi_ref", "rad", "Yaw reference"),
    *_ROTOR_COMMANDS,
    ("controller", "u_theta", "rad/s2", "Robust term, pitch"),
    ("controller", "z_norm", "1", "||z|| of the robust term"),
    ("wind", "tau_wind_y", "N.m", "Disturbance torque about y_B"),
)
"""(component, variable, unit, description) of the container's outputs, named comp.variable."""

EXPOSED_PARAMETERS = (
    ("controller", "robust_mode", "", "0: none; 1: switching law (eq. 33); 2: boundary layer (eq. 38)"),
    ("controller", "rho", "rad/s2", "Robust gain rho"),
    ("controller", "epsilon", "1", "Boundary-layer thickness"),
)
"""Parameters of the components that the container exposes as its own, named comp.variable."""
SENSED_EXPOSED_OUTPUTS = (
    ("sensors", "theta_meas", "rad", "Estimated pitch angle (what the controller reads)"),
    ("sensors", "theta_dot_meas", "rad/s", "Measured pitch angle rate (what the controller reads)"),
    ("sensors", "att_error", "rad", "Largest error of the estimated Euler angles"),
)
"""What the containers of the sensed systems expose beside the outputs of the stand or flight."""

FLIGHT_EXPOSED_OUTPUTS = (
    ("plant", "x", "m", "Position, north"),
    ("plant", "y", "m", "Position, east"),
    ("plant", "z", "m", "Position, down"),
    *_ATTITUDE,
    ("position", "x_ref", "m", "Reference position, north"),
    ("position", "y_ref", "m", "Reference position, east"),
    ("position", "z_ref", "m", "Reference position, down"),
    ("position", "phi_cmd", "rad", "Roll reference"),
    ("position", "theta_cmd", "rad", "Pitch reference"),
    ("position", "thrust_cmd", "N", "Commanded total thrust"),
    *_ROTOR_COMMANDS,
    ("wind", "wind_x", "m/s", "Wind velocity, north"),
    ("wind", "wind_y", "m/s", "Wind velocity, east"),
    ("wind", "wind_z", "m/s", "Wind velocity, down"),
)
"""The flight container's outputs."""


STATE_OUTPUTS_AT_START = frozenset({"QuadrotorPlant"})
"""Models whose outputs in initialization mode are their initial state alone, whatever their
inputs (``QuadrotorPlant._initial_outputs`` returns ``core.outputs()``): where
:func:`initialization_order` breaks the loop. Every other model computes its initial outputs
from its inputs."""


def initialization_order(sysdef: SystemDef) -> tuple[tuple[str, str, str, str], ...]:
    """The system's connections in the order FMPy's container exchanges them once at
    initialization, so that this one pass gives what the master's propagation converges to.

    A component's connections come after those that feed it: the components are sorted
    topologically (ties in the system's component order) over the connections, leaving out
    those into a model of :data:`STATE_OUTPUTS_AT_START`, and the connections follow their
    source's place, in the system's order within one source. In the sensed stand that is plant,
    wind, sensors, controller: the controller's rotor commands reach the plant after the
    sensors' first readings have reached the controller (in the system's order they went first,
    and the plant flew its first step on its start values). A loop that no such model breaks
    is a :class:`BuildError`."""
    names = list(sysdef.components)
    feeds = {n: set() for n in names}
    for a, _, b, _ in sysdef.connections:
        if a != b and sysdef.components[b] not in STATE_OUTPUTS_AT_START:
            feeds[b].add(a)
    placed: list[str] = []
    while len(placed) < len(names):
        ready = [n for n in names if n not in placed and feeds[n] <= set(placed)]
        if not ready:
            loop = ", ".join(n for n in names if n not in placed)
            raise BuildError(f"container: the connections among {loop} form a loop that no "
                             "component with state-only initial outputs breaks; FMPy's container "
                             "exchanges once at initialization and cannot resolve it")
        placed.append(ready[0])
    rank = {n: i for i, n in enumerate(placed)}
    return tuple(sorted(sysdef.connections, key=lambda c: rank[c[0]]))


def build_container(fmus: dict[str, Path], target: Path, stop_time: float | None = None,
                    step: float = STEP, sysdef: SystemDef = SYSTEMS["stand"], fmi3: bool = False,
                    outputs: tuple[tuple[str, str, str, str], ...] | None = None) -> Path:
    """Write the container FMU of a system (default: the stand) from its built FMUs.

    The system's own parameter settings (the flight plant off the stand, ...) become
    parameters of the container with those start values, as the exposed ones are.

    ``fmi3``: an FMI 3.0 container of the FMI 3.0 FMUs (FMPy 0.3.32's runtime exports both
    versions' functions and loads each inner FMU by its ``fmiMajorVersion``), with FMI 3.0's
    platform folders. The FMI 3.0 loader's container variant is in front of the runtime, as in
    the FMI 2.0 container (x86_64-linux; x86_64-windows with mingw-w64).

    ``outputs``: (component, variable, unit, description) rows to expose in place of the
    system's own (:data:`EXPOSED_OUTPUTS` and the others), e.g. every output of every component
    for a comparison with the master."""
    stop_time = sysdef.stop_time if stop_time is None else stop_time
    flight = sysdef.name != "stand"
    exposed_outputs = FLIGHT_EXPOSED_OUTPUTS if "position" in sysdef.components else EXPOSED_OUTPUTS
    if "sensors" in sysdef.components:
        exposed_outputs = exposed_outputs + SENSED_EXPOSED_OUTPUTS
    if outputs is not None:
        exposed_outputs = tuple(outputs)
    exposed = {f"{comp}.{name}" for comp, name, *_ in EXPOSED_PARAMETERS}
    exposed_parameters = EXPOSED_PARAMETERS + tuple(  # a setting of an exposed one is its start
        (key.partition(".")[0], key.partition(".")[2], None, "System setting")
        for key in sysdef.parameters if key not in exposed)
    import attrs
    from fmpy import read_model_description
    from fmpy.container_fmu.cli import create_container_fmu
    from fmpy.container_fmu.config import Component, Configuration, Connection
    from fmpy.model_description import CoSimulation, DefaultExperiment, ModelDescription, ModelVariable

    components, variables = {}, {}
    starts = {}
    ordered = initialization_order(sysdef)
    digest = hashlib.sha256(repr((exposed_outputs, exposed_parameters, sysdef.parameters,
                                  stop_time, step, ordered)).encode())
    for comp, model in sysdef.components.items():
        path = Path(fmus[comp])
        if not path.is_file():
            raise BuildError(f"container: FMU of {comp} not found at {path}")
        digest.update(path.read_bytes())
        md = read_model_description(str(path))
        components[comp] = Component(name=comp, filename=path, modelDescription=md)
        variables[comp] = {v.name: v for v in md.modelVariables}
        starts[comp] = {row.name: row.start for row in load_component(model).VARIABLES}

    def retyped(v):
        return attrs.evolve(v, type=_FMI3_TYPE.get(v.type, v.type))

    real = "Float64" if fmi3 else "Real"
    time_var = ModelVariable(type=real, variability="continuous", causality="independent",
                             name="time", description="Simulation time")
    table = [Var("time", "independent", "continuous", None, "s", "Simulation time")]
    container_vars = [time_var]
    mappings = {}
    for comp, name, unit, desc in exposed_parameters:
        src = variables[comp][name]
        start = sysdef.parameters.get(f"{comp}.{name}", starts[comp][name])
        start = type(starts[comp][name])(start)
        if unit is None:
            row = next(r for r in load_component(sysdef.components[comp]).VARIABLES if r.name == name)
            unit, desc = row.unit, f"{row.description} (system setting)"
        text = str(start).lower() if isinstance(start, bool) else str(start)
        mv = ModelVariable(type=src.type, variability="tunable", causality="parameter",
                           initial="exact", name=f"{comp}.{name}", start=text,
                           description=desc)
        container_vars.append(mv)
        table.append(Var(mv.name, "parameter", "tunable", start, unit, desc))
        mappings[mv] = [(components[comp], src)]
    for comp, name, unit, desc in exposed_outputs:
        mv = ModelVariable(type=real, variability="continuous", causality="output",
                           initial="calculated", name=f"{comp}.{name}", description=desc)
        container_vars.append(mv)
        table.append(Var(mv.name, "output", "continuous", None, unit, desc))
        mappings[mv] = [(components[comp], variables[comp][name])]
    connections = [Connection(components[a], [retyped(variables[a][ac])],
                              components[b], [retyped(variables[b][bc])])
                   for a, ac, b, bc in ordered]
    # the runtime checks this token against its configuration: derive it from the content
    token = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, digest.hexdigest())) + "}"
    md = ModelDescription(
        fmiVersion="3.0" if fmi3 else "2.0", modelName=sysdef.container,
        description=(f"{sysdef.description} (FMPy container)" if flight else
                     "Closed loop of QuadrotorPlant, RobustIDC and Wind (FMPy container)"),
        instantiationToken=token,
        defaultExperiment=DefaultExperiment(startTime="0", stopTime=repr(float(stop_time)),
                                            stepSize=repr(float(step))),
        coSimulation=CoSimulation(modelIdentifier="container_fmu", fixedInternalStepSize=step,
                                  canHandleVariableCommunicationStepSize=True),
        modelVariables=container_vars)
    config = Configuration(parallelDoStep=False, modelDescription=md,
                           components=list(components.values()), connections=connections,
                           variableMappings=mappings)
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="quadfmu_container_"))
    raw = work.parent / f"{work.name}.fmu"
    try:
        create_container_fmu(config, work, raw)
        with zipfile.ZipFile(raw) as zin:
            entries = {i.filename: zin.read(i.filename) for i in zin.infolist()
                       if not i.is_dir() and i.filename != "Container.zip"}
    finally:
        shutil.rmtree(work, ignore_errors=True)
        raw.unlink(missing_ok=True)
    # only the platforms the container's own loaders (below) are built for: the inner FMUs have
    # macOS too (darwin64 / x86_64-darwin, aarch64-darwin), but no container loader stands there
    fmi = "3.0" if fmi3 else "2.0"
    inner = {row.folder for row in BUILD_TARGETS if row.fmi == fmi and row.container_runtime}
    entries = {n: b for n, b in entries.items()
               if not (n.startswith("binaries/") and n.split("/")[1] not in inner)}
    # the container's own loaders (linux64 and win64; FMI 3.0: x86_64-linux and x86_64-windows):
    # they check the inner FMUs before FMPy's runtime can abort on them
    wrap(entries, fmi, list(sysdef.components.values()))
    entries["modelDescription.xml"] = fix_model_description(
        entries["modelDescription.xml"], table, stop_time, step, guid=token, fmi=fmi, container=fmi3)
    write_zip(target, entries)
    return target
