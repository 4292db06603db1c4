"""The build: valid, complete model descriptions, the SSP in both dialects, reproducible bytes."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.ssp.ssd import read_ssd
from fmpy.validation import validate_fmu
from lxml import etree

from quadfmu.fmi.making.build import build_id, component_files, package_name, shipped_files
from quadfmu.fmi.making.bytecode import compiled_name
from quadfmu.fmi.shared.loops import CONNECTIONS
from quadfmu.models.controller import RobustIDC
from quadfmu.models.params import ControllerParams, PlantParams
from quadfmu.models.sensors import SensorParams
from quadfmu.models.wind import default_scenario_wind

ROOT = Path(__file__).resolve().parents[2]

DEFAULTS = {"plant": PlantParams(), "controller": ControllerParams(), "wind": default_scenario_wind(),
            "sensors": SensorParams()}


def test_every_fmu_passes_fmpy_validate(built):
    boxes = [box for _, box in built.systems.values() if box is not None]
    for path in list(built.fmus.values()) + [built.container] + boxes:
        assert validate_fmu(str(path)) == [], path.name
    out = subprocess.run([str(Path(sys.executable).parent / "fmpy"), "validate",
                          str(built.fmus["plant"])], capture_output=True, text=True)
    assert "No problems found" in out.stdout


@pytest.mark.parametrize("component", ["plant", "controller", "wind", "sensors"])
def test_model_description_is_complete(built, component):
    md = read_model_description(str(built.fmus[component]))
    assert md.fmiVersion == "2.0" and md.coSimulation is not None
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert cs.canHandleVariableCommunicationStepSize
    exp = md.defaultExperiment
    assert (float(exp.startTime), float(exp.stopTime), float(exp.stepSize)) == (0.0, 10.0, 0.001)
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit and v.unit in units, v.name
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert {u.variable.name for u in md.initialUnknowns} >= {v.name for v in outputs}
    assert all(u.dependencies == [] for u in md.outputs)  # no direct feedthrough
    # every parameter of the core is a parameter of the FMU, with the core's default
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    core = DEFAULTS[component]
    assert set(params) == {f.name for f in dataclasses.fields(core)}
    for f in dataclasses.fields(core):
        value = getattr(core, f.name)
        v = params[f.name]
        expected_type = {bool: "Boolean", int: "Integer", float: "Real"}[type(value)]
        assert v.type == expected_type, f.name
        start = {"Boolean": lambda s: s in ("true", "1", True), "Integer": int,
                 "Real": float}[v.type](v.start)
        assert start == value, f.name


def test_controller_exposes_its_analysis_signals_and_sliding_coefficients(built):
    md = read_model_description(str(built.fmus["controller"]))
    names = {v.name: v for v in md.modelVariables}
    for n in ("phi_ref", "theta_ref", "psi_ref", "theta_ref_dot", "e_theta", "e_theta_dot",
              "tau_theta", "u_theta", "z_norm", "Omega1"):
        assert names[n].causality == "output", n
    for n in ("a_phi", "a_theta", "a_psi", "b_phi", "b_theta", "b_psi"):
        assert names[n].causality == "calculatedParameter", n
    assert names["robust_mode"].type == "Integer"
    assert names["exact_compensation"].type == "Boolean"
    assert {"rho", "epsilon"} <= set(names)


def test_fmus_bundle_only_the_runtime_part_of_the_package(built):
    with zipfile.ZipFile(built.fmus["plant"]) as zf:
        names = zf.namelist()
    package = f"resources/{package_name()}/"
    bundled = sorted(n[len(package):] for n in names if n.startswith(package) and ".pyc" not in n)
    shipped = [p.relative_to("quadfmu").as_posix() for p in shipped_files()]
    components = [f"components/{f.name}" for f in component_files()] + ["components/__init__.py"]
    assert bundled == sorted(shipped + components)
    assert bundled and all(n.startswith(("models/", "__init__.py", "components/")) for n in bundled)
    compiled = sorted(n for n in names if n.startswith(package) and ".pyc" in n)
    assert compiled == sorted(compiled_name(package + n, sys.implementation.cache_tag) for n in bundled)
    assert f"resources/QuadrotorPlant_{build_id()}.py" in names
    assert any(n.startswith("binaries/linux64/") for n in names)


_IMPORT_ENTRY = """
import importlib, sys
sys.path.insert(0, sys.argv[1])
importlib.import_module(open(sys.argv[1] + "/slavemodule.txt").read().strip())
plant = [m for name, m in sys.modules.items() if name.endswith(".models.plant")][0]
print(getattr(plant, "EDITED", False))
"""


def _loaded_code(resources: str) -> list[str]:
    """Where the FMU's modules' code came from (``python -v``), the entry module imported as
    PythonFMU's binary imports it, with byte code neither written nor found elsewhere."""
    proc = subprocess.run([sys.executable, "-v", "-c", _IMPORT_ENTRY, resources], capture_output=True,
                          text=True, check=True, env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"})
    return [proc.stdout.strip()] + [line for line in proc.stderr.splitlines()
                                    if line.startswith("# code object from ") and resources in line]


def test_an_unpacked_fmu_imports_its_python_from_the_byte_code_it_ships(built, tmp_path):
    """Every host unpacks an FMU afresh: the entry module and the package come from the checked
    byte code inside it, which a source edited after unpacking does not outlive."""
    with zipfile.ZipFile(built.fmus["controller"]) as zf:
        zf.extractall(tmp_path)
    resources = str(tmp_path / "resources")
    edited, *read = _loaded_code(resources)
    assert edited == "False"
    assert len(read) >= 20 and all(line.endswith(".pyc'") for line in read), read
    plant = tmp_path / "resources" / package_name() / "models" / "plant.py"
    plant.write_text(plant.read_text() + "\nEDITED = True\n")
    edited, *read = _loaded_code(resources)
    assert edited == "True"
    assert [line for line in read if not line.endswith(".pyc'")] == [f"# code object from {plant}"]


def test_build_is_idempotent_and_reproducible(built, rebuilt):
    """A second build of the same sources, in another folder and process, gives the same bytes.
    The second build is the README main command's ``build_fmus.py``, which the docs tests run
    anyway (tests/conftest.py: ``rebuilt``), so the suite does not pay for a third build."""
    fmus, ssps = rebuilt
    for comp, path in built.fmus.items():
        assert path.read_bytes() == (fmus / path.name).read_bytes(), comp
    assert built.ssp.read_bytes() == (ssps / built.ssp.name).read_bytes()
    assert built.container.read_bytes() == (fmus / built.container.name).read_bytes()
    for name, (ssp, box) in built.systems.items():
        assert ssp.read_bytes() == (ssps / ssp.name).read_bytes(), name
        assert box.read_bytes() == (fmus / box.name).read_bytes(), name


def test_ssp_validates_and_is_in_the_libcosim_dialect(built):
    ssd = read_ssd(str(built.ssp), validate=True)  # FMPy's bundled SSP 1.0 schemas
    assert [e.name for e in ssd.system.elements] == ["plant", "controller", "wind"]
    got = {(c.startElement, c.startConnector, c.endElement, c.endConnector)
           for c in ssd.system.connections}
    assert got == set(CONNECTIONS) and len(got) == 16
    connected = {(c[2], c[3]) for c in CONNECTIONS}
    for el in ssd.system.elements:
        params = el.parameterBindings[0].parameterValues[0].parameters
        # every parameter, and the inputs the stand leaves unconnected (the controller's commands)
        free = {c.name for c in el.connectors if c.kind == "input" and (el.name, c.name) not in connected}
        assert {p.name for p in params} == {f.name for f in dataclasses.fields(DEFAULTS[el.name])} | free
        assert bool(free) == (el.name == "controller")
    with zipfile.ZipFile(built.ssp) as zf:
        raw = zf.read("SystemStructure.ssd")
        assert {"resources/QuadrotorPlant.fmu", "resources/RobustIDC.fmu",
                "resources/Wind.fmu", "resources/plant.ssv"} <= set(zf.namelist())
    text = raw.decode()
    assert text.count("<ssd:SystemStructureDescription") == 1  # literal prefixes
    root = etree.fromstring(raw)
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
          "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
    connectors = root.findall(".//ssd:Connector", ns)
    assert connectors and all(c.find("ssc:Real", ns) is not None for c in connectors)
    algo = root.find(".//osp:FixedStepAlgorithm", ns)
    assert float(algo.get("baseStepSize")) == 0.001


def test_committed_system_description_matches_the_build(built):
    # ssp/quadrotor/ holds the SSD and .ssv text for review; it must be what the build writes
    with zipfile.ZipFile(built.ssp) as zf:
        for name in ("SystemStructure.ssd", "resources/plant.ssv", "resources/controller.ssv",
                     "resources/wind.ssv"):
            committed = ROOT / "ssp" / "quadrotor" / name
            assert committed.read_bytes() == zf.read(name), f"{committed} is stale: run build_fmus.py"


def test_calculated_sliding_coefficients_come_from_the_parameters(built):
    from fmpy import simulate_fmu

    res = simulate_fmu(str(built.fmus["controller"]), stop_time=0.002, output_interval=0.001,
                       start_values={"omega_theta": 5.0, "zeta_theta": 0.8},
                       output=["a_theta", "b_theta", "a_phi"])
    law = RobustIDC(ControllerParams(omega_theta=5.0, zeta_theta=0.8)).sliding_coefficients()
    assert res["a_theta"][-1] == pytest.approx(law["a_theta"], rel=1e-12)
    assert res["b_theta"][-1] == pytest.approx(law["b_theta"], rel=1e-12)
    assert res["a_phi"][-1] == pytest.approx(1 / 98, rel=1e-12)


def test_the_containers_embed_their_inner_fmus_whole(built):
    """Every file of each inner FMU is in the container, the standalone interpreter's
    ``python3X.zip`` included (the build once dropped every ``.zip`` with FMPy's stray
    ``Container.zip``, leaving the inner FMUs' bundled Python without its standard library)."""
    for sysdef_name, (_, box) in built.systems.items():
        with zipfile.ZipFile(box) as zf:
            names = set(zf.namelist())
        assert "Container.zip" not in names
        for fmu in built.system_fmus[sysdef_name].values():
            with zipfile.ZipFile(fmu) as zf:
                inner = zf.namelist()
            model = fmu.stem
            if not any(n.startswith(f"resources/{model}/") for n in names):
                continue  # not in this system
            missing = [n for n in inner if f"resources/{model}/{n}" not in names]
            assert missing == [], (sysdef_name, model, missing[:3])


def test_the_containers_exchange_in_data_flow_order_at_initialization(built):
    """FMPy's container exchanges each connection once at initialization, in the order of its
    container.json: no connection into a component may come after one out of it (the plant,
    whose initial outputs are its state, excepted), or the one pass misses the master's values."""
    import json

    from quadfmu.fmi.making.container import STATE_OUTPUTS_AT_START
    from quadfmu.fmi.shared.systems import SYSTEMS

    for name, (_, box) in built.systems.items():
        with zipfile.ZipFile(box) as zf:
            config = json.loads(zf.read("resources/container.json"))
        comps = [c["name"] for c in config["components"]]
        pairs = [(comps[c["srcComponent"]], comps[c["dstComponent"]]) for c in config["connections"]]
        assert len(pairs) == len(SYSTEMS[name].connections), name
        late = [(pairs[i], pairs[j]) for i in range(len(pairs)) for j in range(i + 1, len(pairs))
                if pairs[j][1] == pairs[i][0]
                and SYSTEMS[name].components[pairs[i][0]] not in STATE_OUTPUTS_AT_START]
        assert late == [], name
        sources = list(dict.fromkeys(a for a, _ in pairs))
        if name == "stand_sensed":
            assert sources == ["plant", "wind", "sensors", "controller"]


def test_a_loop_the_container_cannot_initialize_is_refused():
    from quadfmu.fmi.making.container import initialization_order
    from quadfmu.fmi.shared.components import BuildError
    from quadfmu.fmi.shared.systems import SYSTEMS

    stand = SYSTEMS["stand_sensed"]
    looped = stand.replace(components={**stand.components, "plant": "SomeOtherPlant"})
    with pytest.raises(BuildError, match="plant, controller, sensors form a loop"):
        initialization_order(looped)
    assert sorted(initialization_order(stand)) == sorted(stand.connections)


def test_a_build_after_fmus_ran_in_process_uses_the_installed_pythonfmu(built3, tmp_path):
    """An FMU run in process leaves its bundled copy of pythonfmu (pythonfmu3) in sys.modules
    when the host had not imported it: that copy has no binaries and no FMI 3.0 headers. A
    build in the same process still uses the installed packages (the same bytes as the shared
    build), finds the headers, and leaves the FMUs' copies where they were."""
    code = f"""
import sys
from pathlib import Path
from fmpy import simulate_fmu
from quadfmu.fmi.making.build import build_fmu
from quadfmu.fmi.making.loader import fmi3_headers
simulate_fmu({str(built3.fmus['wind'])!r}, stop_time=0.002, step_size=0.001)
simulate_fmu({str(built3.fmus3['wind'])!r}, stop_time=0.002, step_size=0.001)
shadows = {{n: sys.modules[n] for n in ("pythonfmu", "pythonfmu3")}}
assert all("/resources/" in m.__file__ for m in shadows.values()), [m.__file__ for m in shadows.values()]
out = Path({str(tmp_path)!r})
print(build_fmu("wind", out / "2").read_bytes() == Path({str(built3.fmus['wind'])!r}).read_bytes())
wind3 = build_fmu("wind", out / "3", fmi="3.0")
print(wind3.read_bytes() == Path({str(built3.fmus3['wind'])!r}).read_bytes())
print(fmi3_headers() is not None)
print(all(sys.modules[n] is m for n, m in shadows.items()))
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.split() == ["True"] * 4, proc.stdout
