"""Build the FMUs, the SSP system and the container FMU (``python build_fmus.py``).

PythonFMU builds each FMU from its adapter in ``components/``, with the runtime part of
``quadfmu`` bundled in its resources. Each model description is then finished:

* ``unit`` on every Real, from the adapter's table, and the ``UnitDefinitions`` for them;
* ``ModelStructure``: outputs with no direct feedthrough (``dependencies=""``) and
  ``InitialUnknowns``. PythonFMU writes no ``InitialUnknowns``, so ``fmpy validate`` fails
  without them;
* a ``DefaultExperiment`` (0 to 10 s, step 1 ms);
* a GUID derived from the FMU's content, and fixed zip timestamps. Building the same
  sources twice therefore gives byte-identical files.

The SSP (``ssp/quadrotor.ssp``) holds ``SystemStructure.ssd``, the three FMUs and one
``.ssv`` parameter set per component. It is written in the dialect that FMPy's SSP 1.0
schemas accept and libcosim also reads: literal ``ssd:``/``ssc:``/``ssv:`` prefixes, an
``ssc:Real`` on every connector, and the OSP fixed-step annotation.
"""

from __future__ import annotations

import hashlib
import importlib.util
import io
import math
import shutil
import sys
import tempfile
import uuid
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from lxml import etree

from quadfmu.errors import QuadFmuError
from quadfmu.scenario import STEP, STOP_TIME

ROOT = Path(__file__).resolve().parents[1]
COMPONENT_DIR = ROOT / "components"
RUNTIME_MODULES = ("__init__", "errors", "params", "plant", "controller", "trajectory", "wind",
                   "fmu")
"""The modules of quadfmu that run inside the FMUs (standard library and PythonFMU only)."""

FMUS = {"plant": "QuadrotorPlant", "controller": "RobustIDC", "wind": "Wind"}
"""Component name in the system -> FMU model name (and adapter file in components/)."""

FLAGS = {
    "canGetAndSetFMUstate": True,
    "canSerializeFMUstate": True,
    "canHandleVariableCommunicationStepSize": True,
    "canInterpolateInputs": False,
    "canBeInstantiatedOnlyOncePerProcess": False,
    "needsExecutionTool": True,  # a Python 3 interpreter, honestly
}

CONNECTIONS = (
    tuple(("controller", f"Omega{i}", "plant", f"Omega{i}") for i in range(1, 5))
    + tuple(("wind", n, "plant", n) for n in ("wind_x", "wind_y", "wind_z", "tau_wind_x",
                                                "tau_wind_y", "tau_wind_z"))
    + tuple(("plant", n, "controller", n) for n in ("phi", "theta", "psi", "phi_dot",
                                                      "theta_dot", "psi_dot"))
)
"""The closed loop of docs/interface.md: (start element, connector, end element, connector)."""

UNIT_BASE = {
    "s": {"s": 1}, "m": {"m": 1}, "kg": {"kg": 1}, "rad": {"rad": 1}, "Hz": {"s": -1},
    "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2}, "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2}, "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2}, "kg.m2": {"kg": 1, "m": 2},
    "N.s/m": {"kg": 1, "s": -1}, "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N.s2/rad2": {"kg": 1, "m": 1, "rad": -2}, "N.m.s2/rad2": {"kg": 1, "m": 2, "rad": -2},
    "1": {},
}
"""SI base-unit exponents of the units the tables use (FMI BaseUnit attributes)."""

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
_FIXED_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


class BuildError(QuadFmuError):
    """A build step failed; the message names the component or file."""


@dataclass(frozen=True)
class BuildResult:
    fmus: dict[str, Path]
    """Component name -> built FMU."""
    ssp: Path
    container: Path | None


def load_component(model: str) -> ModuleType:
    """Import ``components/<model>.py`` (for its variable table)."""
    path = COMPONENT_DIR / f"{model}.py"
    if not path.is_file():
        raise BuildError(f"component source {path} does not exist")
    name = f"_quadfmu_component_{model}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    sys.modules[name] = module
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def _stage_runtime(dest: Path) -> Path:
    """Copy the runtime modules of quadfmu into dest/quadfmu (no analysis code, no caches)."""
    pkg = dest / "quadfmu"
    pkg.mkdir(parents=True)
    src = Path(__file__).resolve().parent
    for mod in RUNTIME_MODULES:
        shutil.copy2(src / f"{mod}.py", pkg / f"{mod}.py")
    return pkg


def build_fmu(component: str, out_dir: Path, stop_time: float = STOP_TIME,
              step: float = STEP) -> Path:
    """Build and finish one FMU (``component`` is plant, controller or wind)."""
    from pythonfmu import FmuBuilder

    if component not in FMUS:
        raise BuildError(f"unknown component {component!r}; known: {', '.join(FMUS)}")
    model = FMUS[component]
    table = load_component(model).VARIABLES
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="quadfmu_build_") as tmp:
        tmp_path = Path(tmp)
        pkg = _stage_runtime(tmp_path / "stage")
        script = tmp_path / f"{model}.py"
        shutil.copy2(COMPONENT_DIR / f"{model}.py", script)
        try:
            raw = FmuBuilder.build_FMU(script, dest=tmp_path / "out", project_files=[pkg], **FLAGS)
        except Exception as err:  # PythonFMU raises plain exceptions
            raise BuildError(f"PythonFMU could not build {model}: {err}") from err
        target = out_dir / f"{model}.fmu"
        finish_fmu(Path(raw), target, table, stop_time, step)
    return target


def finish_fmu(raw: Path, target: Path, table: Iterable, stop_time: float, step: float) -> None:
    """Rewrite a PythonFMU-built FMU into ``target`` with a completed model description."""
    with zipfile.ZipFile(raw) as zin:
        entries = {info.filename: zin.read(info.filename) for info in zin.infolist()
                   if not info.is_dir() and "__pycache__" not in info.filename}
    payload = hashlib.sha256()
    for name in sorted(entries):
        if name != "modelDescription.xml":
            payload.update(name.encode() + b"\0" + entries[name])
    md = fix_model_description(entries["modelDescription.xml"], list(table), stop_time, step)
    payload.update(md)
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, payload.hexdigest())) + "}"
    entries["modelDescription.xml"] = md.replace(b"@GUID@", guid.encode())
    write_zip(target, entries)


def write_zip(target: Path, entries: dict[str, bytes]) -> None:
    """A zip with sorted entries and fixed timestamps (reproducible bytes), written atomically."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zout:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=_FIXED_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.endswith((".so", ".dll", ".dylib")) else 0o644) << 16
            zout.writestr(info, entries[name])
    tmp = target.with_suffix(target.suffix + ".tmp")
    tmp.write_bytes(buf.getvalue())
    tmp.replace(target)


def fix_model_description(xml: bytes, table: list, stop_time: float, step: float,
                          guid: str | None = None) -> bytes:
    """Units, UnitDefinitions, ModelStructure (Outputs, InitialUnknowns), DefaultExperiment.

    Without ``guid`` the GUID becomes the placeholder ``@GUID@``, to be replaced by one
    derived from the finished content."""
    root = etree.fromstring(xml, etree.XMLParser(remove_blank_text=True))
    root.attrib.pop("generationDateAndTime", None)
    root.set("guid", guid or "@GUID@")
    root.set("generationTool", "quadfmu build_fmus.py on PythonFMU")
    svs = root.find("ModelVariables").findall("ScalarVariable")
    rows = {v.name: v for v in table}
    if [sv.get("name") for sv in svs] != [v.name for v in table]:
        raise BuildError("the model description's variables are not the adapter's table, in order")
    outputs, initial = [], []
    for index, sv in enumerate(svs, start=1):
        row = rows[sv.get("name")]
        sv.set("description", row.description)
        if row.causality in ("parameter", "calculatedParameter"):
            sv.set("variability", row.variability)
        typ = sv[0]
        if typ.tag == "Real" and row.unit:
            typ.set("unit", row.unit)
        if row.causality == "output":
            outputs.append(index)
            initial.append(index)
        elif row.causality == "calculatedParameter":
            initial.append(index)
    used = sorted({sv[0].get("unit") for sv in svs if sv[0].get("unit")})
    unknown = [u for u in used if u not in UNIT_BASE]
    if unknown:
        raise BuildError(f"no SI definition for unit(s) {unknown}; add them to UNIT_BASE")
    for tag in ("UnitDefinitions", "DefaultExperiment"):
        old = root.find(tag)
        if old is not None:
            root.remove(old)
    units = etree.Element("UnitDefinitions")
    for u in used:
        unit = etree.SubElement(units, "Unit", name=u)
        if UNIT_BASE[u]:
            etree.SubElement(unit, "BaseUnit", {k: str(v) for k, v in UNIT_BASE[u].items()})
    experiment = etree.Element("DefaultExperiment", startTime="0.0", stopTime=repr(float(stop_time)),
                               stepSize=repr(float(step)))
    # schema order: CoSimulation, UnitDefinitions, TypeDefinitions, LogCategories,
    # DefaultExperiment, VendorAnnotations, ModelVariables, ModelStructure
    cosim = root.find("CoSimulation")
    cosim.addnext(units)
    anchor = root.find("LogCategories")
    (anchor if anchor is not None else units).addnext(experiment)
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    if outputs:
        out_el = etree.SubElement(structure, "Outputs")
        for i in outputs:
            etree.SubElement(out_el, "Unknown", index=str(i), dependencies="")
    if initial:
        init_el = etree.SubElement(structure, "InitialUnknowns")
        for i in initial:
            etree.SubElement(init_el, "Unknown", index=str(i))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


# -- the SSP ---------------------------------------------------------------------------------
def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


def _ssv_value(value: object) -> tuple[str, dict[str, str]]:
    if isinstance(value, bool):
        return "Boolean", {"value": "true" if value else "false"}
    if isinstance(value, int):
        return "Integer", {"value": str(value)}
    if not math.isfinite(float(value)):  # type: ignore[arg-type]
        raise BuildError(f"parameter value {value!r} is not finite")
    return "Real", {"value": repr(float(value))}  # type: ignore[arg-type]


def parameter_set_xml(component: str, table: Iterable) -> bytes:
    """The ``.ssv`` parameter set of one component: every parameter at its start value."""
    nsmap = {"ssv": SSV_NS, "ssc": SSC_NS}
    root = etree.Element(_q(SSV_NS, "ParameterSet"), nsmap=nsmap, version="1.0",
                         name=f"{component}-defaults")
    params = etree.SubElement(root, _q(SSV_NS, "Parameters"))
    for row in table:
        if row.causality != "parameter":
            continue
        p = etree.SubElement(params, _q(SSV_NS, "Parameter"), name=row.name)
        kind, attrs = _ssv_value(row.start)
        if kind == "Real" and row.unit:
            attrs["unit"] = row.unit
        etree.SubElement(p, _q(SSV_NS, kind), attrs)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def system_structure_xml(tables: dict[str, list], stop_time: float = STOP_TIME,
                         step: float = STEP) -> bytes:
    """``SystemStructure.ssd`` of the closed loop."""
    nsmap = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS, "osp": OSP_NS}
    root = etree.Element(_q(SSD_NS, "SystemStructureDescription"), nsmap=nsmap, version="1.0",
                         name="QuadrotorAttitudeControl",
                         generationTool="quadfmu build_fmus.py")
    system = etree.SubElement(root, _q(SSD_NS, "System"), name="QuadrotorAttitudeControl",
                              description="Robust IDC attitude loop: wind -> plant <-> controller")
    elements = etree.SubElement(system, _q(SSD_NS, "Elements"))
    units_used: set[str] = set()
    for comp, model in FMUS.items():
        el = etree.SubElement(elements, _q(SSD_NS, "Component"), name=comp,
                              type="application/x-fmu-sharedlibrary",
                              source=f"resources/{model}.fmu")
        connectors = etree.SubElement(el, _q(SSD_NS, "Connectors"))
        for row in tables[comp]:
            if row.causality not in ("input", "output"):
                continue
            c = etree.SubElement(connectors, _q(SSD_NS, "Connector"), name=row.name,
                                 kind=row.causality)
            etree.SubElement(c, _q(SSC_NS, "Real"), unit=row.unit)
            units_used.add(row.unit)
        bindings = etree.SubElement(el, _q(SSD_NS, "ParameterBindings"))
        etree.SubElement(bindings, _q(SSD_NS, "ParameterBinding"), source=f"resources/{comp}.ssv")
    connections = etree.SubElement(system, _q(SSD_NS, "Connections"))
    for a, ac, b, bc in CONNECTIONS:
        etree.SubElement(connections, _q(SSD_NS, "Connection"), startElement=a,
                         startConnector=ac, endElement=b, endConnector=bc)
    units = etree.SubElement(root, _q(SSD_NS, "Units"))
    for u in sorted(units_used):
        unit = etree.SubElement(units, _q(SSC_NS, "Unit"), name=u)
        etree.SubElement(unit, _q(SSC_NS, "BaseUnit"), {k: str(v) for k, v in UNIT_BASE[u].items()})
    experiment = etree.SubElement(root, _q(SSD_NS, "DefaultExperiment"), startTime="0.0",
                                  stopTime=repr(float(stop_time)))
    annotations = etree.SubElement(experiment, _q(SSD_NS, "Annotations"))
    annotation = etree.SubElement(annotations, _q(SSC_NS, "Annotation"),
                                  type="com.opensimulationplatform")
    algorithm = etree.SubElement(annotation, _q(OSP_NS, "Algorithm"))
    etree.SubElement(algorithm, _q(OSP_NS, "FixedStepAlgorithm"), baseStepSize=repr(float(step)))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def write_ssp(fmus: dict[str, Path], ssp_path: Path, stop_time: float = STOP_TIME,
              step: float = STEP, source_dir: Path | None = None) -> Path:
    """Write the ``.ssp`` archive; with ``source_dir``, also its text files there (for review)."""
    tables = {comp: list(load_component(model).VARIABLES) for comp, model in FMUS.items()}
    ssd = system_structure_xml(tables, stop_time, step)
    entries = {"SystemStructure.ssd": ssd}
    for comp, model in FMUS.items():
        entries[f"resources/{model}.fmu"] = Path(fmus[comp]).read_bytes()
        entries[f"resources/{comp}.ssv"] = parameter_set_xml(comp, tables[comp])
    ssp_path = Path(ssp_path)
    ssp_path.parent.mkdir(parents=True, exist_ok=True)
    write_zip(ssp_path, entries)
    if source_dir is not None:
        source_dir = Path(source_dir)
        (source_dir / "resources").mkdir(parents=True, exist_ok=True)
        for name, data in entries.items():
            if not name.endswith(".fmu"):
                (source_dir / name).write_bytes(data)
    return ssp_path


def build_all(fmu_dir: Path = ROOT / "fmus", ssp_dir: Path = ROOT / "ssp",
              container: bool = True, log=print) -> BuildResult:
    """Build the three FMUs, the SSP and (optionally) the container FMU."""
    fmus = {}
    for comp in FMUS:
        fmus[comp] = build_fmu(comp, Path(fmu_dir))
        log(f"built {fmus[comp]}")
    ssp = write_ssp(fmus, Path(ssp_dir) / "quadrotor.ssp", source_dir=Path(ssp_dir) / "quadrotor")
    log(f"wrote {ssp}")
    box = None
    if container:
        from quadfmu.container import build_container

        box = build_container(fmus, Path(fmu_dir) / "QuadrotorSystem.fmu")
        log(f"built {box}")
    return BuildResult(fmus=fmus, ssp=ssp, container=box)


# -- docs/interface.md -----------------------------------------------------------------------
INTERFACE_NOTES = """\
## Part 2: this project's FMUs

### Common to all three
- FMI 2.0 co-simulation, built with PythonFMU 0.7.0. A post-processing step adds units,
  `UnitDefinitions`, `InitialUnknowns` and a `DefaultExperiment` (0 to 10 s, step 1 ms).
  Each FMU passes `fmpy validate` with "No problems found" (`tests/fmu/test_build.py`).
- Capability flags: `canGetAndSetFMUstate`, `canSerializeFMUstate` and
  `canHandleVariableCommunicationStepSize` are true. `needsExecutionTool` is true: the FMU
  needs a Python 3 interpreter with nothing but the standard library (the FMU bundles
  PythonFMU's Python runtime and the core of `quadfmu`).
- **No direct feedthrough.** Every output is declared with `dependencies=""`. Outputs change
  only in `fmi2DoStep`.
- **Sample and hold.** The controller and the wind generator compute, in `doStep(t, h)`,
  the values for the communication point t from their inputs at t. They hold those values
  over [t, t + h]. After `doStep(t, h)` the plant's outputs are its state at t + h.
- **Initialization mode.** Setting a parameter or an input recomputes the outputs at the next
  read. A master can therefore propagate outputs to inputs before the first step.
- **Errors.** A bad parameter value or a non-finite input stops the FMU. It logs an
  fmi2Error message that names the variable, then PythonFMU answers fmi2Fatal. Turn logging
  on (`loggingOn = true`) to see the message: without it PythonFMU drops every message.

### Variables
Generated from the adapters' variable tables in `components/` by `python build_fmus.py`.
"""


def interface_markdown(contract_text: str) -> str:
    """docs/interface.md: the shared contract verbatim, then the tables of our FMUs."""
    title, _, body = contract_text.partition("\n")
    out = [title, "", "This page repeats the project's reference contract (part 1) and says how this "
           "project's FMUs implement it (part 2). `quadfmu.contract` checks the contract in code: "
           "`quadfmu simulate --plant` and `quadfmu validate` refuse an FMU that lacks a required "
           "variable, or has it with the wrong causality, type or unit, naming every mismatch.", "",
           "## Part 1: the contract", body.strip().replace("\n## ", "\n### "), "", INTERFACE_NOTES]
    for comp, model in FMUS.items():
        out.append(f"\n#### {model}.fmu (component `{comp}`)\n")
        out.append("| name | causality | variability | type | start | unit | description |")
        out.append("|---|---|---|---|---|---|---|")
        for v in load_component(model).VARIABLES:
            if v.start is None:
                start = ""
            elif isinstance(v.start, bool):
                start = str(v.start).lower()
            else:
                start = f"{v.start:.6g}" if isinstance(v.start, float) else str(v.start)
            desc = v.description.replace("|", "\\|")
            out.append(f"| `{v.name}` | {v.causality} | {v.variability} | {v.kind} | {start} | "
                       f"{v.unit} | {desc} |")
    return "\n".join(out) + "\n"
