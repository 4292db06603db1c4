"""The native loader that lets the FMUs load in any FMI host on Linux, not only in Python ones.

PythonFMU 0.7.0's Linux binary uses libpython's symbols without declaring libpython as a
dependency (PythonFMU issue #202), so it loads only into a process that already has Python
(FMPy, libcosimpy). A C host (FMI Library, fmusim, OMSimulator, a C++ master) fails with
``undefined symbol: _Py_NoneStruct``. The build therefore compiles ``native/pyfmu_loader.c``
once, with the building interpreter's values, and puts the result in every FMU as
``binaries/linux64/<modelIdentifier>.so`` in place of PythonFMU's binary, which is neither
shipped nor loaded: the loader serves every FMI call over the Python slave itself
(``native/pyslave.c``). On the first ``fmi2Instantiate`` it (``native/pystart.c``) uses the
host's Python if the process has one, else the interpreter bundled in a standalone FMU
(:mod:`quadfmu.fmi.standalone`), else the building interpreter, else any
``libpython3.{13..8}`` it finds, and starts it (docs/interop.md; docs/pythonfmu-202.md).
What the FMU was built with is read from
``resources/python-runtime/python.cfg``, so no path of this machine is compiled in. The
container FMUs get the loader's container variant (``QFMU_CONTAINER``) in front of FMPy's
container runtime: it checks that every inner FMU can start before the runtime, which aborts
the host on a failed inner FMU, sees the call.

Where the loader cannot be built (no C compiler, not x86-64 Linux, the compile fails) the
build still succeeds with PythonFMU's binary as it is, and :func:`native_loader` carries the
one-line note the build prints. Everything here is deterministic: one compiler and one
interpreter give the same bytes, so the FMUs stay byte-reproducible.
"""

from __future__ import annotations

import functools
import os
import platform
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree

NATIVE = Path(__file__).resolve().parent / "native"
SOURCE = NATIVE / "pyfmu_loader.c"
"""The FMI 2.0 front end (the exports and the forwarding)."""
SOURCES = (SOURCE, NATIVE / "pystart.c", NATIVE / "qfmu_platform.c", NATIVE / "pyslave.c", NATIVE / "probe.c",
           NATIVE / "cache.c")
"""What the loader is compiled from: the front end, finding and starting Python (FMI-free),
the operating-system calls, the Python slave served (FMI-free), the containers' probe of
their inner FMUs and the standalone FMUs' interpreter cache; with their headers and the core
the front ends share (``registry.h``, ``description.h``) and the binaries' names
(``binaries.h``)."""
HEADERS = (NATIVE / "pystart.h", NATIVE / "qfmu_platform.h", NATIVE / "description.h", NATIVE / "registry.h",
           NATIVE / "pyslave.h", NATIVE / "probe.h", NATIVE / "binaries.h",
           NATIVE / "cache.h")


def _binary_names() -> dict[str, str]:
    """The binaries' names as ``native/binaries.h`` defines them (non-Windows branch first, then
    Windows), so that C and Python name them in one place: ``{"QFMU_CONTAINER_RUNTIME": ...,
    "QFMU_CONTAINER_RUNTIME_WIN64": ...}``."""
    import re

    text = (NATIVE / "binaries.h").read_text()
    win, _, posix = text.partition("#else")
    names: dict[str, str] = {}
    for part, suffix in ((posix, ""), (win, "_WIN64")):
        for key, value in re.findall(r'#define (QFMU_\w+) "([^"]+)"', part):
            names.setdefault(key + suffix, value)
    return names


REAL_BINARY = "libpythonfmu-export.so"
"""The file name of PythonFMU 0.7.0's Linux binary: not shipped in the FMUs; the reference the
tests compare the loader's calls with (:func:`pythonfmu_binary`)."""

DOCS = "docs/interop.md"
_EXPORTS = ("fmi2Instantiate", "fmi2DoStep", "finalizePythonInterpreter")


@dataclass(frozen=True)
class Loader:
    """The compiled loader (``binary``), or why there is none (``note``, one line)."""

    binary: bytes | None
    note: str | None
    command: tuple[str, ...] = ()
    python: dict[str, str] = field(default_factory=dict)


def python_config() -> dict[str, str]:
    """The one value the loader is compiled with: the X.Y of the headers it uses (PyConfig is
    used for that version only). Where the building interpreter is goes in python.cfg
    (:mod:`quadfmu.fmi.standalone`), not in the binary."""
    return {"QFMU_PYTHON_VERSION": f"{sys.version_info[0]}.{sys.version_info[1]}"}


def find_compiler() -> tuple[list[str] | None, str]:
    """``$CC`` if set (it may carry arguments, e.g. ``ccache gcc``), else cc, gcc or clang on
    PATH. Returns (command, description of what was looked for)."""
    cc = os.environ.get("CC", "").strip()
    if cc:
        words = shlex.split(cc)
        exe = shutil.which(words[0])
        return ([exe, *words[1:]] if exe else None), f"CC={cc}"
    for name in ("cc", "gcc", "clang"):
        exe = shutil.which(name)
        if exe:
            return [exe], name
    return None, "cc, gcc or clang on PATH"


def _c_string(value: str) -> str:
    return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _need(config: dict[str, str]) -> str:
    from quadfmu.fmi.standalone import python_record

    lib = python_record()["libpython"] or "libpython3.X.so.1.0"
    return (f"the FMUs will then load only in a Python-based host (FMPy, libcosimpy) or with "
            f"LD_PRELOAD={lib} PYTHONHOME={sys.base_prefix} (see {DOCS})")


def compile_loader(config: dict[str, str] | None = None, headers: bool = True,
                   container: bool = False, front: Path = SOURCE,
                   exports: tuple[str, ...] = _EXPORTS, include_dirs: tuple[Path, ...] = ()) -> Loader:
    """Compile the loader for ``config`` (default: the running interpreter's values);
    ``container``: the variant in front of FMPy's container runtime (``QFMU_CONTAINER``).

    ``config`` and ``headers`` exist for the tests of the loader's fallbacks; the build uses
    the defaults. ``front`` is the FMI front end compiled with the Python start part (the FMI
    3.0 one: :func:`native_loader3`), ``exports`` what the result must export, ``include_dirs``
    where its headers are. Never raises for a missing or failing compiler: the result says why."""
    config = dict(python_config() if config is None else config)
    if not sys.platform.startswith("linux") or platform.machine() not in ("x86_64", "AMD64"):
        return Loader(None, f"note: the C loader is built on x86-64 Linux only (this is {sys.platform} "
                            f"{platform.machine()}): {_need(config)}", python=config)
    cc, looked_for = find_compiler()
    if cc is None:
        return Loader(None, f"note: no C compiler ({looked_for}) to build the FMUs' native loader: "
                            f"{_need(config)}", python=config)
    include = sysconfig.get_paths().get("include") or ""
    with tempfile.TemporaryDirectory(prefix="quadfmu_loader_") as tmp:
        # compiled from a fixed relative name in a fresh folder: nothing of the paths of this
        # build ends up in the bytes
        sources = (front, *SOURCES[1:])
        for src in (*sources, *HEADERS):
            shutil.copyfile(src, Path(tmp) / src.name)
        cmd = [*cc, "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-std=c99", "-Wall", "-Wextra", "-s"]
        if headers and os.path.isfile(os.path.join(include, "Python.h")):
            # the include folder is an absolute path of this machine, but only the headers'
            # declarations reach the binary (no debug information: -s)
            cmd += ["-DQFMU_HAVE_PYTHON_H", f"-I{include}"]
            cmd += [f"-D{key}={_c_string(value)}" for key, value in sorted(config.items())]
        cmd += [f"-I{d}" for d in include_dirs]
        if container:
            cmd += ["-DQFMU_CONTAINER"]  # checks the inner FMUs, then forwards to FMPy's runtime
        else:
            cmd += ["-DQFMU_ERROR_STATUSES"]  # our slaves' refusals and errors are fmi2Error (see the source)
        cmd += ["-Wl,--no-undefined", "-o", "loader.so", *(src.name for src in sources),
                "-ldl", "-lpthread"]
        try:
            proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, timeout=300)
        except OSError as err:
            return Loader(None, f"note: the C compiler {cc[0]} could not run ({err}): {_need(config)}",
                          tuple(cmd), config)
        out = Path(tmp) / "loader.so"
        if proc.returncode != 0 or not out.is_file():
            first = next((line for line in proc.stderr.splitlines() if "error" in line),
                         proc.stderr.strip().splitlines()[0] if proc.stderr.strip() else "no output")
            return Loader(None, f"note: compiling the native loader failed ({first.strip()}): "
                                f"{_need(config)}", tuple(cmd), config)
        binary = out.read_bytes()
    missing = [name for name in exports if name.encode() not in binary]
    if missing:
        return Loader(None, f"note: the compiled native loader lacks {', '.join(missing)}: {_need(config)}",
                      tuple(cmd), config)
    return Loader(binary, None, tuple(cmd), config)


@functools.lru_cache(maxsize=1)
def native_loader() -> Loader:
    """The loader for this interpreter, compiled once per process."""
    return compile_loader()


@functools.lru_cache(maxsize=1)
def container_loader() -> Loader:
    """The container variant of the loader, compiled once per process."""
    return compile_loader(container=True)


CONTAINER_RUNTIME = _binary_names()["QFMU_CONTAINER_RUNTIME"]
"""Where FMPy's container runtime goes, beside the container variant of the loader (binaries.h)."""
CONTAINER_INNER = "resources/container-inner.cfg"


def _wrap_container_at(entries: dict[str, bytes], models: list[str], loader: Loader, folder: str,
                       runtime: str, suffix: str) -> bool:
    """The container variant ``loader`` in front of FMPy's ``binaries/<folder>/container_fmu<suffix>``
    (moved beside it as ``runtime``), with the list of inner FMUs it checks first; False when
    the loader could not be built or the runtime is not there."""
    name = f"binaries/{folder}/container_fmu{suffix}"
    if loader.binary is None or name not in entries:
        return False
    entries[f"binaries/{folder}/{runtime}"] = entries[name]
    entries[name] = loader.binary
    entries[CONTAINER_INNER] = "".join(f"model={m}\n" for m in models).encode()
    return True


def _wrap_at(entries: dict[str, bytes], loader: Loader, folder: str, suffix: str, built_by: str) -> bool:
    """``loader`` in place of the binary ``binaries/<folder>/<modelIdentifier><suffix>`` that
    ``built_by`` put there (which is dropped: the loader serves every call itself); False when
    the loader could not be built."""
    if loader.binary is None:
        return False
    cosim = ElementTree.fromstring(entries["modelDescription.xml"]).find("CoSimulation")
    identifier = cosim.get("modelIdentifier", "") if cosim is not None else ""
    name = f"binaries/{folder}/{identifier}{suffix}"
    if not identifier or name not in entries:
        raise ValueError(f"not an FMU as {built_by} builds them: no {name} to replace")
    entries[name] = loader.binary
    return True


def pythonfmu_binary(fmi3: bool = False) -> Path | None:
    """The installed PythonFMU's (or pythonfmu3's) Linux binary: what the tests compare the
    loader's calls with, call by call; None when the package is not installed."""
    from quadfmu.fmi.packaging import installed_package

    package = installed_package("pythonfmu3" if fmi3 else "pythonfmu")
    path = package / "resources" / "binaries" / (PLATFORM3 if fmi3 else "linux64") / REAL_BINARY \
        if package is not None else None
    return path if path is not None and path.is_file() else None


def _add_runtime(entries: dict[str, bytes], bundle) -> None:
    """The runtime record python.cfg and, given a bundle with files, the bundled interpreter."""
    from quadfmu.fmi.standalone import CONFIG, RUNTIME, python_record, runtime_config

    entries[CONFIG] = runtime_config(python_record(), bundle)
    if bundle is not None:
        for rel, data in bundle.files.items():
            entries[f"{RUNTIME}/{rel}"] = data


def wrap_container(entries: dict[str, bytes], models: list[str]) -> bool:
    """Put the container variant of the loader in front of FMPy's container runtime in a
    container FMU's ``entries``, in place, with the list of inner FMUs it checks first.
    Returns whether it did: not when the loader could not be built."""
    return _wrap_container_at(entries, models, container_loader(), "linux64", CONTAINER_RUNTIME, ".so")


def wrap_binary(entries: dict[str, bytes], loader: Loader, bundle=None) -> bool:
    """Put the loader in front of PythonFMU's Linux binary in a PythonFMU-built FMU's
    ``entries`` (zip name -> bytes), in place, with the runtime record python.cfg and, given a
    :class:`quadfmu.fmi.standalone.Bundle` with files, the bundled interpreter. Returns whether
    it did: not when the loader could not be built. ``binaries/win64`` is left alone
    (docs/interop.md, Windows)."""
    if not _wrap_at(entries, loader, "linux64", ".so", "PythonFMU 0.7.0"):
        return False
    _add_runtime(entries, bundle)
    return True


# -- FMI 3.0 ---------------------------------------------------------------------------------
SOURCE3 = NATIVE / "pyfmu_loader3.c"
"""The FMI 3.0 front end: the same Python start part (``pystart.c``), the fmi3 exports."""
PLATFORM3 = "x86_64-linux"
"""FMI 3.0's name for the platform the loader is built for."""
_EXPORTS3 = ("fmi3InstantiateCoSimulation", "fmi3DoStep", "fmi3EnterInitializationMode",
             "fmi3SerializeFMUState", "qfmuProbe")


def fmi3_headers() -> Path | None:
    """The FMI 3.0 standard headers that the installed pythonfmu3 ships (types only are used),
    or None. The installed package's, not the imported module's: an FMI 3.0 FMU run in this
    process may have left its bundled copy of pythonfmu3, which has no headers, in sys.modules
    (:func:`quadfmu.fmi.packaging.installed_package`)."""
    from quadfmu.fmi.packaging import installed_package

    package = installed_package("pythonfmu3")
    if package is None:
        return None
    folder = package / "pythonfmu-export" / "src" / "fmi"
    return folder if (folder / "fmi3FunctionTypes.h").is_file() else None


@functools.lru_cache(maxsize=1)
def native_loader3() -> Loader:
    """The FMI 3.0 loader for this interpreter, compiled once per process."""
    headers = fmi3_headers()
    if headers is None:
        return Loader(None, "note: no FMI 3.0 headers (pythonfmu3 is not installed) to build the FMI 3.0 "
                            f"loader: {_need(python_config())}", python=python_config())
    return compile_loader(front=SOURCE3, exports=_EXPORTS3, include_dirs=(headers,))


@functools.lru_cache(maxsize=1)
def container_loader3() -> Loader:
    """The container variant of the FMI 3.0 loader (``QFMU_CONTAINER``), compiled once per process."""
    headers = fmi3_headers()
    if headers is None:
        return Loader(None, "note: no FMI 3.0 headers (pythonfmu3 is not installed) to build the FMI 3.0 "
                            "container loader: an inner FMU that cannot start aborts the host",
                      python=python_config())
    return compile_loader(container=True, front=SOURCE3, exports=_EXPORTS3, include_dirs=(headers,))


def wrap_container3(entries: dict[str, bytes], models: list[str]) -> bool:
    """:func:`wrap_container` for an FMI 3.0 container: the container variant of the FMI 3.0
    loader in front of FMPy's ``binaries/x86_64-linux/container_fmu.so`` (moved beside it as
    :data:`CONTAINER_RUNTIME`), which checks every inner FMU's ``binaries/x86_64-linux`` first
    (the same ``resources/container-inner.cfg``). Returns whether it did: not when the loader
    could not be built."""
    return _wrap_container_at(entries, models, container_loader3(), PLATFORM3, CONTAINER_RUNTIME, ".so")


def wrap_binary3(entries: dict[str, bytes], loader: Loader, bundle=None) -> bool:
    """Put the FMI 3.0 loader in front of pythonfmu3's Linux binary in a pythonfmu3-built FMU's
    ``entries``, in place of pythonfmu3's binary (``binaries/x86_64-linux/<modelIdentifier>.so``,
    not shipped), with the same runtime record and bundled
    interpreter as :func:`wrap_binary` writes. Returns whether it did: not when the loader
    could not be built. ``binaries/x86_64-windows``: :func:`wrap_binary3_win64`."""
    if not _wrap_at(entries, loader, PLATFORM3, ".so", "pythonfmu3 0.3.4"):
        return False
    _add_runtime(entries, bundle)
    return True


# ---- win64 ----------------------------------------------------------------------------------

MINGW = "x86_64-w64-mingw32-gcc"
"""The cross compiler the win64 loader is built with (Debian/Ubuntu: gcc-mingw-w64-x86-64)."""
REAL_BINARY_WIN64 = "pythonfmu-export.dll"
"""The name PythonFMU's win64 DLL gives itself (not shipped: the loader serves every call)."""
WIN64_SOURCES = (*SOURCES, NATIVE / "qfmu_platform_win32.c")
"""The same sources as on Linux; ``qfmu_platform.c`` includes the win32 calls under _WIN32."""


def _win64_need() -> str:
    return ("binaries/win64 keeps PythonFMU's DLL as it is (FMI 3.0: binaries/x86_64-windows, "
            "pythonfmu3's): it finds Python only through a python3.dll on PATH or in the host's folder "
            f"(see {DOCS}, Windows)")


_NO_MINGW = f"note: no mingw-w64 ({MINGW} on PATH) to build the FMUs' win64 loader: "
"""The start of the one line a build without mingw-w64 prints (the same for FMI 2.0 and 3.0)."""


def compile_loaders_win64() -> dict[bool, Loader]:
    """Compile the loader for win64 with mingw-w64 (``x86_64-w64-mingw32-gcc`` on PATH): the FMUs'
    (key False) and the container variant (key True, in front of FMPy's win64 container runtime,
    as on Linux). ``pystart.c`` and ``qfmu_platform.c`` are compiled once for both.

    The same sources as the Linux loader, with the win32 calls of ``qfmu_platform_win32.c``:
    Python found in the process, on PATH, through the py launcher's default and the registry's
    PythonCore entries (any CPython 3.8+: PythonFMU's win64 DLL uses only python3.dll); the same
    status mapping. Nothing of the build machine is compiled in: no Python values (they would
    be Linux paths), no timestamp (``--no-insert-timestamp``), sources from a fixed relative
    name. Never raises: without mingw, or when the compile fails, ``binary`` is None and
    ``note`` says so in one line."""
    # our slaves' refusals and errors are fmi2Error (see the source); the container variant
    # checks the inner FMUs, then forwards to FMPy's runtime unchanged
    return _compile_win64({False: (SOURCE, "-DQFMU_ERROR_STATUSES", _EXPORTS, ()),
                           True: (SOURCE, "-DQFMU_CONTAINER", _EXPORTS, ())})


def compile_loader3_win64() -> Loader:
    """The FMI 3.0 front end (``pyfmu_loader3.c``) compiled for win64 as
    :func:`compile_loaders_win64` compiles the FMI 2.0 one, with the FMI 3.0 headers pythonfmu3
    ships: the DLL in front of pythonfmu3's win64 DLL (``binaries/x86_64-windows``, FMI 3.0's
    name for the platform). Never raises; without mingw-w64 the same one-line note as FMI 2.0."""
    return compile_loaders3_win64()[False]


def compile_loaders3_win64() -> dict[bool, Loader]:
    """:func:`compile_loader3_win64` and the FMI 3.0 container variant (key True, in front of
    FMPy's ``container_fmu.dll`` in ``binaries/x86_64-windows``), compiled together."""
    headers = fmi3_headers()
    if headers is None and shutil.which(MINGW) is not None:
        note = Loader(None, "note: no FMI 3.0 headers (pythonfmu3 is not installed) to build the FMI 3.0 "
                            f"win64 loader: {_win64_need()}")
        return {False: note, True: note}
    include = (headers,) if headers else ()
    return _compile_win64({False: (SOURCE3, "-DQFMU_ERROR_STATUSES", _EXPORTS3, include),
                           True: (SOURCE3, "-DQFMU_CONTAINER", _EXPORTS3, include)})


def _compile_win64(variants: dict) -> dict:
    """Compile ``pystart.c`` and ``qfmu_platform.c`` for win64 once, then link each variant,
    key -> (front end, its -D flag, the names it must export, include folders), into a DLL.
    Returns key -> :class:`Loader`; every key gets the same note when anything fails."""
    exe = shutil.which(MINGW)
    if exe is None:
        note = Loader(None, _NO_MINGW + _win64_need())
        return dict.fromkeys(variants, note)
    flags = [exe, "-O2", "-std=c99", "-Wall", "-Wextra",
             "-D_WIN32_WINNT=0x0601",  # Windows 7 and later: SRW locks, K32EnumProcessModules
             "-D__USE_MINGW_ANSI_STDIO=1"]  # C99 printf (%zu) without msvcrt's gaps
    common = [src.name for src in SOURCES if src != SOURCE]
    objects = [Path(name).with_suffix(".o").name for name in common]
    steps: dict = {None: [*flags, "-c", *common]}
    for n, (key, (front, variant, _, include_dirs)) in enumerate(variants.items()):
        steps[key] = [*flags, "-shared", "-s", variant, *(f"-I{d}" for d in include_dirs), "-static-libgcc",
                      "-Wl,--no-insert-timestamp", "-o", f"loader{n}.dll", front.name, *objects, "-ladvapi32"]
    outputs = {key: f"loader{n}.dll" for n, key in enumerate(variants)}
    result: dict = {}
    with tempfile.TemporaryDirectory(prefix="quadfmu_loader_") as tmp:
        for src in {*WIN64_SOURCES, *HEADERS, *(front for front, *_ in variants.values())}:
            shutil.copyfile(src, Path(tmp) / src.name)
        for key, cmd in steps.items():
            try:
                proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, timeout=300)
            except OSError as err:
                note = Loader(None, f"note: {MINGW} could not run ({err}): {_win64_need()}", tuple(cmd))
                return dict.fromkeys(variants, note)
            out = Path(tmp) / outputs.get(key, "-")
            if proc.returncode != 0 or (key is not None and not out.is_file()):
                first = next((line for line in proc.stderr.splitlines() if "error" in line),
                             proc.stderr.strip().splitlines()[0] if proc.stderr.strip() else "no output")
                note = Loader(None, f"note: compiling the win64 loader failed ({first.strip()}): "
                                    f"{_win64_need()}", tuple(cmd))
                return dict.fromkeys(variants, note)
            if key is None:
                continue
            binary = out.read_bytes()
            exports = variants[key][2]
            missing = [name for name in exports if name.encode() not in binary]
            if binary[:2] != b"MZ" or missing:
                note = Loader(None, f"note: the compiled win64 loader is not a DLL exporting "
                                    f"{', '.join(exports)}: {_win64_need()}", tuple(cmd))
                return dict.fromkeys(variants, note)
            result[key] = Loader(binary, None, (*steps[None], "&&", *cmd))
    return result


def compile_loader_win64(container: bool = False) -> Loader:
    """One of :func:`compile_loaders_win64`: the FMUs' loader, or the container variant."""
    return compile_loaders_win64()[container]


@functools.lru_cache(maxsize=1)
def _win64_loaders() -> dict[bool, Loader]:
    return compile_loaders_win64()


def native_loader_win64() -> Loader:
    """The win64 loader, compiled once per process."""
    return _win64_loaders()[False]


def container_loader_win64() -> Loader:
    """The container variant of the win64 loader, compiled once per process."""
    return _win64_loaders()[True]


CONTAINER_RUNTIME_WIN64 = _binary_names()["QFMU_CONTAINER_RUNTIME_WIN64"]
"""Where FMPy's win64 container runtime goes, beside the container variant of the win64 loader."""


def wrap_container_win64(entries: dict[str, bytes], models: list[str]) -> bool:
    """:func:`wrap_container` for ``binaries/win64``: the container variant of the win64 loader
    in front of FMPy's ``container_fmu.dll``, which checks every inner FMU first (the same
    ``resources/container-inner.cfg``). Returns whether it did: not without mingw-w64."""
    return _wrap_container_at(entries, models, container_loader_win64(), "win64", CONTAINER_RUNTIME_WIN64,
                              ".dll")


def wrap_binary_win64(entries: dict[str, bytes], loader: Loader) -> bool:
    """Put the win64 loader in place of PythonFMU's win64 DLL in ``entries`` (not shipped), as
    :func:`wrap_binary` does on Linux. Returns whether it did: not when the loader could not be
    built."""
    return _wrap_at(entries, loader, "win64", ".dll", "PythonFMU 0.7.0")

REAL_BINARY3_WIN64 = "pythonfmu3-export.dll"
"""The name pythonfmu3's win64 DLL was shipped under before the loader served every call."""
PLATFORM3_WIN64 = "x86_64-windows"
"""FMI 3.0's name for win64."""


@functools.lru_cache(maxsize=1)
def _win64_loaders3() -> dict[bool, Loader]:
    return compile_loaders3_win64()


def native_loader3_win64() -> Loader:
    """The FMI 3.0 win64 loader, compiled once per process."""
    return _win64_loaders3()[False]


def container_loader3_win64() -> Loader:
    """The container variant of the FMI 3.0 win64 loader, compiled once per process."""
    return _win64_loaders3()[True]


def wrap_container3_win64(entries: dict[str, bytes], models: list[str]) -> bool:
    """:func:`wrap_container3` for ``binaries/x86_64-windows``: the container variant of the FMI
    3.0 win64 loader in front of FMPy's ``container_fmu.dll`` (moved beside it as
    :data:`CONTAINER_RUNTIME_WIN64`). Returns whether it did: not without mingw-w64."""
    return _wrap_container_at(entries, models, container_loader3_win64(), PLATFORM3_WIN64,
                              CONTAINER_RUNTIME_WIN64, ".dll")


def wrap_binary3_win64(entries: dict[str, bytes], loader: Loader) -> bool:
    """Put the FMI 3.0 win64 loader in place of pythonfmu3's win64 DLL in a pythonfmu3-built
    FMU's ``entries`` (``binaries/x86_64-windows/<modelIdentifier>.dll``; pythonfmu3's DLL is not
    shipped). The runtime record :func:`wrap_binary3`
    writes is the same file for both platforms. Returns whether it did: not when the loader
    could not be built."""
    return _wrap_at(entries, loader, PLATFORM3_WIN64, ".dll", "pythonfmu3 0.3.4")
