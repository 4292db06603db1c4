"""Build the FMUs, the SSP system and the container FMU (``python build_fmus.py``).

Each FMU is built from its component in ``components/`` (the variable table and the model
hooks) and an entry module that the build writes (:func:`entry_script`): the component behind
the FMI 2.0 front end (PythonFMU 0.7.0, :mod:`quadfmu.models.slave`) or the FMI 3.0 one
(pythonfmu3 0.3.4, :mod:`quadfmu.models.slave3`). The resources bundle the entry module
and the build's package ``quadfmu_<build>/`` (:func:`build_id`): the shipped part of the
package (``quadfmu/__init__.py`` and the whole ``quadfmu/models/`` folder) and the components
(``components/``), nothing else; both are named after a digest of that code, so that FMUs of
two builds run side by side in one process (docs/interop.md, "Builds side by side").
:mod:`quadfmu.fmi.making.description` then finishes each model description, puts the native loader of
:mod:`quadfmu.fmi.making.loader` in front of PythonFMU's (or pythonfmu3's) Linux binary, so that the
FMU loads in C hosts too, and gives it a GUID (FMI 3.0: an instantiation token) derived from
the FMU's content, so building the same sources twice gives byte-identical files.
"""

from __future__ import annotations

import hashlib
import importlib
import shutil
import tempfile
import uuid
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from quadfmu.fmi.making.bytecode import byte_code
from quadfmu.fmi.making.description import FLAGS, fix_model_description
from quadfmu.fmi.making.installed import installed_modules, installed_package
from quadfmu.fmi.making.loader import fmi_loader, wrap
from quadfmu.fmi.making.ssp import write_ssp
from quadfmu.fmi.making.standalone import add_runtime, fmu_bundle
from quadfmu.fmi.shared.archive import write_zip
from quadfmu.fmi.shared.binaries import LINUX64, PLATFORMS
from quadfmu.fmi.shared.components import (
    COMPONENT_DIR,
    COMPONENTS_SUBPACKAGE,
    ROOT,
    BuildError,
    load_component,
)
from quadfmu.fmi.shared.systems import ALL_FMUS, SYSTEMS, SystemDef
from quadfmu.models.scenario import STEP, STOP_TIME

PACKAGE_DIR = Path(__file__).resolve().parents[2]
SHIPPED = "models"
"""The subpackage of quadfmu that runs inside the FMUs; the build copies it whole."""


@dataclass(frozen=True)
class BuildResult:
    fmus: dict[str, Path]
    """Component name -> built FMU."""
    ssp: Path
    """The stand's SSP."""
    container: Path | None
    """The stand's container FMU."""
    systems: dict[str, tuple[Path, Path | None]] = field(default_factory=dict)
    """System name -> (its SSP, its container FMU or None)."""
    fmus3: dict[str, Path] = field(default_factory=dict)
    """Component name -> its FMI 3.0 FMU (empty when they were not built)."""
    systems3: dict[str, Path] = field(default_factory=dict)
    """System name -> its SSP over the FMI 3.0 FMUs."""
    containers3: dict[str, Path] = field(default_factory=dict)
    """System name -> its FMI 3.0 container FMU of the FMI 3.0 FMUs (``fmus/fmi3/``)."""
    system_fmus: dict[str, dict[str, Path]] = field(default_factory=dict)
    """System name -> component name -> the FMU its SSP and container carry: the one built
    for the system (``fmus/<system>/``, :func:`own_fmus`) or the stand's."""
    system_fmus3: dict[str, dict[str, Path]] = field(default_factory=dict)
    """The same for the FMI 3.0 systems (``fmus/fmi3/<system>/``)."""


def shipped_files() -> list[Path]:
    """What the FMUs bundle, relative to the package's parent: the package's ``__init__.py``
    (the version) and every ``.py`` file of the shipped subpackage."""
    folder = PACKAGE_DIR / SHIPPED
    files = [PACKAGE_DIR / "__init__.py"] + sorted(folder.rglob("*.py"))
    return [f.relative_to(PACKAGE_DIR.parent) for f in files]


def component_files() -> list[Path]:
    """The components of the build (``components/*.py``), by name."""
    return sorted(COMPONENT_DIR.glob("*.py"))


def build_id() -> str:
    """The name of this build's code: 16 hex digits of the SHA-256 of every file the FMUs
    bundle of the project (:func:`shipped_files` and :func:`component_files`, names and bytes).

    Every FMU of one build bundles these files, byte for byte, as the package
    ``quadfmu_<build_id>`` (FMI 3.0: ``quadfmu_fmi3_<build_id>``, :func:`package_name`), and its
    entry module is named after the build too (:func:`entry_module`): a process that loads FMUs
    of two builds gets two packages under two names, each FMU running its own build's code, and
    the FMUs of one build (and FMI version) share one."""
    digest = hashlib.sha256()
    files = [(rel.as_posix(), PACKAGE_DIR.parent / rel) for rel in shipped_files()]
    files += [(f"{COMPONENTS_SUBPACKAGE}/{f.name}", f) for f in component_files()]
    for name, path in files:
        data = path.read_bytes()
        digest.update(f"{name}\0{len(data)}\0".encode() + data)
    return digest.hexdigest()[:16]


ENTRY_SUFFIX = {"2.0": "", "3.0": "_fmi3"}
"""The entry module of an FMU is ``<Model><suffix>_<build>.py`` (:func:`entry_module`):
PythonFMU's binaries import it by the name in ``resources/slavemodule.txt``, and a process that
runs both versions of a model, or two builds of it, must not get one for another from
``sys.modules``."""
_FRONT_ENDS = {"2.0": ("models.slave", "CoreSlave"),
               "3.0": ("models.slave3", "CoreSlave3, _front.Fmi3Slave")}


def package_name(fmi: str = "2.0", build: str | None = None) -> str:
    """The name the FMI ``fmi`` FMUs of build ``build`` (default: this tree's, :func:`build_id`)
    import their bundled code by: ``quadfmu/__init__.py``, ``quadfmu/models/`` and the
    components. One per FMI version: each version's front end imports its own PythonFMU
    runtime, and is imported only by that version's FMUs, so an FMI 2.0 FMU whose folder a host
    deleted must not be where an FMI 3.0 FMU of the build looks for ``models/slave3.py``."""
    if fmi not in _FRONT_ENDS:
        raise BuildError(f"unknown FMI version {fmi!r}; known: {', '.join(_FRONT_ENDS)}")
    return f"{PACKAGE_DIR.name}{ENTRY_SUFFIX[fmi]}_{build or build_id()}"


_COMPONENTS_INIT = (
    '"""The components of this build (written by quadfmu\'s build), all imported with the package,\n'
    'as the models are (quadfmu/models/__init__.py): an FMU of this build whose folder a host\n'
    'deleted leaves none of them to be looked for there by a later FMU of the same build."""\n\n')


def _stage_package(dest: Path, fmi: str) -> Path:
    """The package every FMI ``fmi`` FMU of this build bundles, in ``dest/<package_name(fmi)>``:
    the shipped files (no studies, no host code, no caches) and the components, with an
    ``__init__`` that imports them all."""
    pkg = dest / package_name(fmi)
    for rel in shipped_files():
        target = pkg / rel.relative_to(PACKAGE_DIR.name)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(PACKAGE_DIR.parent / rel, target)
    comps = pkg / COMPONENTS_SUBPACKAGE
    comps.mkdir()
    for f in component_files():
        shutil.copy2(f, comps / f.name)
    names = ", ".join(f.stem for f in component_files())
    (comps / "__init__.py").write_text(f"{_COMPONENTS_INIT}from . import {names}  # noqa: F401\n")
    return pkg


def entry_module(model: str, fmi: str = "2.0", build: str | None = None,
                 system: str | None = None) -> str:
    """The name of the entry module of ``model``'s FMU for FMI ``fmi`` of build ``build``;
    ``system``: of the FMU built for that system (:func:`system_starts`)."""
    if fmi not in _FRONT_ENDS:
        raise BuildError(f"unknown FMI version {fmi!r}; known: {', '.join(_FRONT_ENDS)}")
    return f"{model}{ENTRY_SUFFIX[fmi]}{'_' + system if system else ''}_{build or build_id()}"


def system_starts(component: str, sysdef: SystemDef) -> dict[str, object]:
    """What ``sysdef`` sets on ``component`` (:attr:`SystemDef.parameters`), typed as the
    component's table: the start values of the component's FMU built for that system."""
    rows = {row.name: row for row in load_component(ALL_FMUS[component]).VARIABLES}
    out = {}
    for key, value in sysdef.parameters.items():
        comp, _, name = key.partition(".")
        if comp == component:
            if name not in rows or rows[name].causality != "parameter":
                raise BuildError(f"system {sysdef.name} sets {key}, which is not a parameter")
            out[name] = type(rows[name].start)(value)
    return out


def own_fmus(sysdef: SystemDef) -> tuple[str, ...]:
    """The components of ``sysdef`` that get an FMU of their own, built for it: those whose
    parameters it sets, and all of them when its stop time is not the components' default (each
    FMU declares its system's DefaultExperiment). The others are the stand's FMUs.

    So every system runs right from its FMUs' own values, in a tool that applies no parameter
    set (FMPy's ``simulate_ssp`` reads none; Ecos applies one only when named): the flight's
    plant is off the stand by default (docs/interop.md, "Systems in other SSP tools")."""
    if sysdef.stop_time != STOP_TIME:
        return tuple(sysdef.components)
    return tuple(c for c in sysdef.components if system_starts(c, sysdef))


def entry_script(model: str, fmi: str = "2.0", build: str | None = None,
                 system: str | None = None, starts: dict[str, object] | None = None) -> str:
    """The entry module of ``model``'s FMU for FMI version ``fmi``: one class, the component
    behind the front end, both from the build's package (:func:`package_name`), and no other
    class at module level (PythonFMU 0.7.0's binary picks the class by scanning the module's
    classes for Fmi2Slave; pythonfmu3's by a line ``class X(...Fmi3Slave...):``; the native
    loader imports the module that ``resources/slavemodule.txt`` names and takes the class that
    derives deepest from the front end's base). ``system`` and ``starts``: the FMU of ``model``
    built for that system, whose class carries its values (``STARTS``,
    :class:`quadfmu.models.adapter.CoreAdapter`)."""
    if fmi not in _FRONT_ENDS:
        raise BuildError(f"unknown FMI version {fmi!r}; known: {', '.join(_FRONT_ENDS)}")
    module, bases = _FRONT_ENDS[fmi]
    package = package_name(fmi, build)
    pin = ("_front.pin_entry_module(globals())  # PythonFMU 0.7.0 releases this dict once per "
           "fmi2Instantiate\n\n\n" if fmi == "2.0" else "\n\n")
    return (f'"""{model} as an FMI {fmi} co-simulation FMU: the component of components/{model}.py '
            f'behind\nthe FMI {fmi} front end quadfmu.{module}, both of the build {package} '
            f'(written by\nquadfmu\'s build)."""\n\n'
            f"import {package}.{COMPONENTS_SUBPACKAGE}.{model} as _component\n"
            f"import {package}.{module} as _front\n"
            f"\n{pin}"
            f"class {model}(_component.{model}, _front.{bases}):\n"
            f'    """{model} (FMI {fmi}{", for the system " + system if system else ""})."""\n'
            + (f"\n    STARTS = {dict(sorted((starts or {}).items()))!r}\n" if system else ""))


def _stage(tmp_path: Path, model: str, fmi: str, system: str | None = None,
           starts: dict[str, object] | None = None) -> tuple[Path, Path]:
    """The entry script and the build's package of one FMU, side by side in ``tmp_path``
    (PythonFMU's builder imports the script, which imports the package)."""
    pkg = _stage_package(tmp_path, fmi)
    script = tmp_path / f"{entry_module(model, fmi, system=system)}.py"
    script.write_text(entry_script(model, fmi, system=system, starts=starts))
    return script, pkg


def _for_system(component: str, stop_time: float, sysdef: SystemDef | None):
    """(model, table with the system's start values, stop time, system name, starts)."""
    model = ALL_FMUS[component]
    table = load_component(model).VARIABLES
    if sysdef is None:
        return model, table, stop_time, None, None
    starts = system_starts(component, sysdef)
    table = tuple(row._replace(start=starts[row.name]) if row.name in starts else row
                  for row in table)
    return model, table, sysdef.stop_time, sysdef.name, starts


@dataclass(frozen=True)
class Builder:
    """What builds the FMUs of one FMI version, and how its raw FMU is finished."""

    fmi: str
    package: str
    """The builder's package (its ``FmuBuilder``), pinned at ``version``."""
    version: str
    name: str
    """The builder as messages name it."""
    flags: dict[str, bool]
    """The co-simulation flags handed to ``FmuBuilder.build_FMU`` (none for pythonfmu3: the
    model-description finisher sets them again, whole, because pythonfmu3 writes
    canHandleVariableCommunicationStepSize from another option's value)."""
    dropped: tuple[str, ...] = ()
    """Entries of the raw FMU left out (pythonfmu3's ``sources/`` would tell an importer to
    compile C++ sources that do not build without it)."""


BUILDERS = {"2.0": Builder("2.0", "pythonfmu", "0.7.0", "PythonFMU", FLAGS),
            "3.0": Builder("3.0", "pythonfmu3", "0.3.4", "pythonfmu3", {}, ("sources/",))}
"""FMI version -> its builder."""


def build_fmu(component: str, out_dir: Path, stop_time: float = STOP_TIME,
              step: float = STEP, standalone: bool = True, sysdef: SystemDef | None = None,
              fmi: str = "2.0") -> Path:
    """Build and finish one FMI ``fmi`` co-simulation FMU (``component`` is plant, controller,
    wind, position or sensors) with PythonFMU (FMI 2.0) or pythonfmu3 (FMI 3.0, :data:`BUILDERS`);
    ``standalone``: with the building interpreter bundled (:mod:`quadfmu.fmi.making.standalone`)
    when it can be; ``sysdef``: the FMU for that system, with its values and stop time
    (:func:`own_fmus`)."""
    if fmi not in BUILDERS:
        raise BuildError(f"unknown FMI version {fmi!r}; known: {', '.join(BUILDERS)}")
    builder = BUILDERS[fmi]
    if installed_package(builder.package) is None:
        raise BuildError(f"FMI {fmi} FMUs need {builder.package} (pip install {builder.package}=="
                         f"{builder.version}): it is not installed")
    if component not in ALL_FMUS:
        raise BuildError(f"unknown component {component!r}; known: {', '.join(ALL_FMUS)}")
    model, table, stop_time, system, starts = _for_system(component, stop_time, sysdef)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="quadfmu_build_") as tmp:
        tmp_path = Path(tmp)
        script, pkg = _stage(tmp_path, model, fmi, system, starts)
        # the installed builder, not an FMU's bundled copy (no binaries) that a run in this
        # process left in sys.modules, with the script and the package of this build
        try:
            with installed_modules((builder.package,), (script.stem, pkg.name)):
                fmu_builder = importlib.import_module(builder.package).FmuBuilder
                raw = fmu_builder.build_FMU(script, dest=tmp_path / "out", project_files=[pkg],
                                            **builder.flags)
        except Exception as err:  # PythonFMU and pythonfmu3 raise plain exceptions
            raise BuildError(f"{builder.name} could not build {model}: {err}") from err
        target = out_dir / f"{model}.fmu"
        finish_fmu(Path(raw), target, table, stop_time, step, standalone=standalone, fmi=fmi)
    return target


def finish_fmu(raw: Path, target: Path, table: Iterable, stop_time: float, step: float,
               standalone: bool = True, fmi: str = "2.0") -> None:
    """Rewrite an FMU as :data:`BUILDERS` build it into ``target``: the native loaders in front of
    the builder's binaries (:func:`~quadfmu.fmi.making.loader.wrap`), the Python record and,
    ``standalone``, the bundled interpreter, the resources' byte code
    (:mod:`~quadfmu.fmi.making.bytecode`), the completed model description, a GUID (FMI 3.0:
    an instantiation token) derived from the content, fixed timestamps."""
    dropped = BUILDERS[fmi].dropped
    with zipfile.ZipFile(raw) as zin:
        entries = {info.filename: zin.read(info.filename) for info in zin.infolist()
                   if not info.is_dir() and "__pycache__" not in info.filename
                   and not info.filename.startswith(dropped)}
    try:  # before the GUID is derived: it covers the loaders
        filled = wrap(entries, fmi)
    except ValueError as err:
        raise BuildError(f"{target.name}: {err}") from err
    if filled:  # the record every loader reads; the interpreter for the Linux one
        bundle = fmu_bundle() if standalone and {LINUX64.fmi2, LINUX64.name} & set(filled) else None
        add_runtime(entries, bundle if bundle is not None and bundle.files else None)
    entries.update(byte_code(entries))  # the resources' Python, compiled once, not by every run
    payload = hashlib.sha256()
    for name in sorted(entries):
        if name != "modelDescription.xml":
            payload.update(name.encode() + b"\0" + entries[name])
    md = fix_model_description(entries["modelDescription.xml"], list(table), stop_time, step, fmi=fmi)
    payload.update(md)
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, payload.hexdigest())) + "}"
    entries["modelDescription.xml"] = md.replace(b"@GUID@", guid.encode())
    write_zip(target, entries)


FMI3_DIR = "fmi3"
"""The FMI 3.0 FMUs go to ``<fmu_dir>/fmi3/`` and their systems to ``<ssp_dir>/fmi3/``: the same
file names as FMI 2.0's (the model identifiers are the same), one folder per version."""


def build_all(fmu_dir: Path = ROOT / "fmus", ssp_dir: Path = ROOT / "ssp",
              container: bool = True, log=print, standalone: bool = True,
              fmi3: bool = False) -> BuildResult:
    """Build the component FMUs, then each system's SSP and (optionally) container FMU; with
    ``fmi3`` (``build_fmus.py --fmi3``), also the FMI 3.0 FMUs, their SSPs and (``container``)
    their FMI 3.0 container FMUs (``fmi3/`` under both folders, :func:`add_fmi3`).

    ``standalone`` (the default): each FMU carries the building interpreter, so that it runs in
    a C host on a Linux machine without Python (docs/interop.md, "Standalone FMUs")."""
    note = fmi_loader("2.0", LINUX64.fmi2).note
    if note:  # one line: what the FMUs need when the loader could not be built
        log(note)
    elif standalone and fmu_bundle().note:  # one line: why there is no bundled interpreter
        log(fmu_bundle().note)
    for line in platform_notes("2.0"):  # one line each: a platform the FMUs will lack
        log(line)
    fmus = {}
    for comp in ALL_FMUS:
        fmus[comp] = build_fmu(comp, Path(fmu_dir), standalone=standalone)
        log(f"built {fmus[comp]}")
    systems: dict[str, tuple[Path, Path | None]] = {}
    carried = {}
    for sysdef in SYSTEMS.values():
        carried[sysdef.name] = own = _system_fmus(fmus, sysdef, Path(fmu_dir), "2.0", standalone, log)
        ssp = write_ssp(own, Path(ssp_dir) / f"{sysdef.ssp}.ssp",
                        source_dir=Path(ssp_dir) / sysdef.ssp, sysdef=sysdef)
        log(f"wrote {ssp}")
        box = None
        if container:
            from quadfmu.fmi.making.container import build_container

            box = build_container(own, Path(fmu_dir) / f"{sysdef.container}.fmu", sysdef=sysdef)
            log(f"built {box}")
        systems[sysdef.name] = (ssp, box)
    stand_ssp, stand_box = systems["stand"]
    result = BuildResult(fmus=fmus, ssp=stand_ssp, container=stand_box, systems=systems,
                         system_fmus=carried)
    if fmi3:
        add_fmi3(result, Path(fmu_dir), Path(ssp_dir), log, standalone, container=container)
    return result


def add_fmi3(result: BuildResult, fmu_dir: Path, ssp_dir: Path, log=print,
             standalone: bool = True, container: bool = True) -> BuildResult:
    """Build the FMI 3.0 FMUs and systems under ``fmu_dir/fmi3`` and ``ssp_dir/fmi3`` into
    ``result`` (its ``fmus3`` and ``systems3``; with ``container``, each system's FMI 3.0
    container FMU beside the FMUs, ``containers3``)."""
    fmus3, carried = build_all3(fmu_dir / FMI3_DIR, ssp_dir / FMI3_DIR, log, standalone)
    result.fmus3.update(fmus3)
    result.system_fmus3.update(carried)
    result.systems3.update({s.name: ssp_dir / FMI3_DIR / f"{s.ssp}.ssp" for s in SYSTEMS.values()})
    if container:  # FMPy's container runtime, as an FMI 3.0 FMU over the FMI 3.0 FMUs
        from quadfmu.fmi.making.container import build_container

        for sysdef in SYSTEMS.values():
            box = build_container(carried[sysdef.name], fmu_dir / FMI3_DIR / f"{sysdef.container}.fmu",
                                  sysdef=sysdef, fmi3=True)
            log(f"built {box}")
            result.containers3[sysdef.name] = box
    return result


def platform_notes(fmi: str) -> list[str]:
    """One line for each distinct reason a platform other than linux64 got no loader (no
    ziglang, a failed compile): the FMUs then lack that platform (linux64's note: build_all)."""
    notes = [fmi_loader(fmi, folder).note for folder in list(PLATFORMS[fmi])[1:]]
    return list(dict.fromkeys(n for n in notes if n and n != fmi_loader("2.0", LINUX64.fmi2).note))


def notes3() -> list[str]:
    """What :func:`build_all3` prints of its loaders, one line each: only what :func:`build_all`
    has not said already (no ziglang: the same line for both versions)."""
    fmi2 = {fmi_loader("2.0", LINUX64.fmi2).note, *platform_notes("2.0")}
    return [note for note in dict.fromkeys([fmi_loader("3.0", LINUX64.name).note, *platform_notes("3.0")])
            if note and note not in fmi2]


def build_all3(fmu_dir: Path, ssp_dir: Path, log=print,
               standalone: bool = True) -> tuple[dict[str, Path], dict[str, dict[str, Path]]]:
    """The FMI 3.0 component FMUs and an SSP of each system over them (their container FMUs:
    :func:`add_fmi3`). Returns component name -> FMU, and system name -> the FMUs its SSP
    carries (:attr:`BuildResult.system_fmus3`)."""
    for note in notes3():
        log(note)
    fmus = {}
    for comp in ALL_FMUS:
        fmus[comp] = build_fmu(comp, Path(fmu_dir), standalone=standalone, fmi="3.0")
        log(f"built {fmus[comp]}")
    carried = {}
    for sysdef in SYSTEMS.values():
        carried[sysdef.name] = own = _system_fmus(fmus, sysdef, Path(fmu_dir), "3.0", standalone, log)
        ssp = write_ssp(own, Path(ssp_dir) / f"{sysdef.ssp}.ssp", sysdef=sysdef)
        log(f"wrote {ssp}")
    return fmus, carried


def _system_fmus(fmus: dict[str, Path], sysdef: SystemDef, fmu_dir: Path, fmi: str, standalone: bool,
                 log) -> dict[str, Path]:
    """The FMUs of ``sysdef``: built for it (:func:`own_fmus`) into ``fmu_dir/<system>/`` as FMI
    ``fmi`` FMUs, the stand's ``fmus`` for the rest."""
    out = {comp: fmus[comp] for comp in sysdef.components}
    for comp in own_fmus(sysdef):
        out[comp] = build_fmu(comp, fmu_dir / sysdef.name, standalone=standalone, sysdef=sysdef, fmi=fmi)
        log(f"built {out[comp]}")
    return out
