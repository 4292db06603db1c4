"""The FMUs' win64 DLLs under Wine (docs/interop.md, Windows): what can be checked of Windows on
a Linux machine with no Windows Python.

A small win64 host (c_host/fmi2_host_win.c, compiled with zig's cc, as the loader is) LoadLibrary's each FMU's
binaries/win64 DLL, checks that it exports every FMI 2.0 co-simulation function, and calls
fmi2Instantiate with a logger. With no Python the answer must be NULL after one fmi2Error that
says what was looked for, and the host exits normally (Wine's exit status is the host's, never
a signal). A stand-in Python DLL (c_host/fake_python_win.c), put where Windows keeps Pythons
(PATH, the py launcher's default, the registry's PythonCore entries), shows the search order,
the reasons the loader gives for each candidate, and that it starts the one it chooses with its
home. The FMI 3.0 FMUs' binaries/x86_64-windows DLL the same way, through c_host/fmi3_host_win.c
(all 75 fmi3 functions exported; fmi3InstantiateCoSimulation answers NULL without Python, with
one fmi3Error through the logger). Wine runs in a private prefix made for this module and
removed afterwards."""

from __future__ import annotations

import shutil
import subprocess
import warnings
import zipfile
from pathlib import Path

import pytest

from quadfmu.fmi.making.loader import REAL_BINARY3_WIN64, REAL_BINARY_WIN64, zig_cc
from quadfmu.fmi.shared.binaries import WIN64
from quadfmu.fmi.shared.systems import ALL_FMUS

HERE = Path(__file__).resolve().parent
pytestmark = [
    pytest.mark.slow,  # a Wine prefix takes seconds to make; every wine process ~0.5 s
    pytest.mark.skipif(zig_cc() is None, reason="no ziglang (pip install ziglang): the win64 C toolchain"),
    pytest.mark.skipif(shutil.which("wine") is None, reason="no Wine (Debian: apt-get install wine wine64)"),
]
NOT_FOUND = 5  # fmi2_host_win's exit status when fmi2Instantiate returns NULL


class Wine:
    """One Wine prefix, its C: drive, and commands run in it from a clean environment."""

    def __init__(self, base: Path):
        self.prefix = base / "prefix"
        self.env = {"PATH": "/usr/bin:/bin", "HOME": str(base), "WINEPREFIX": str(self.prefix),
                    "WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml="}  # no Mono/Gecko prompts

    @property
    def c(self) -> Path:
        return self.prefix / "drive_c"

    def run(self, *args: str, env: dict[str, str] | None = None, timeout: float = 120
            ) -> subprocess.CompletedProcess:
        # output to files, not pipes: Wine's helper processes (services.exe, ...) inherit them
        # and would hold a pipe open until the wineserver stops
        out, err = self.prefix.parent / "stdout.txt", self.prefix.parent / "stderr.txt"
        with open(out, "wb") as o, open(err, "wb") as e:
            proc = subprocess.run(["wine", *args], env={**self.env, **(env or {})}, stdin=subprocess.DEVNULL,
                                  stdout=o, stderr=e, timeout=timeout)
        return subprocess.CompletedProcess(proc.args, proc.returncode, out.read_text(errors="replace"),
                                           err.read_text(errors="replace"))

    def reg(self, *args: str) -> None:
        proc = self.run("reg", *args)
        assert proc.returncode == 0, proc.stdout + proc.stderr

    def forget_pythons(self) -> None:
        # one wine process for both (absent keys are fine)
        self.run("cmd", "/c", r"reg delete HKCU\Software\Python /f & reg delete HKLM\Software\Python /f")

    def register(self, root: str, tag: str, folder: str) -> None:
        self.reg("add", rf"{root}\Software\Python\PythonCore\{tag}\InstallPath", "/ve", "/d", folder, "/f")


def windows_path(path: Path) -> str:
    return "Z:" + str(path).replace("/", "\\")


@pytest.fixture(scope="module")
def wine(tmp_path_factory):
    base = tmp_path_factory.mktemp("wine")
    w = Wine(base)
    try:
        yield from _started(w)
    finally:
        subprocess.run(["wineserver", "-k"], env=w.env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL, timeout=60)  # this prefix's server only
        shutil.rmtree(base, ignore_errors=True)  # a prefix is ~700 MB


def _started(w: Wine):
    proc = w.run("cmd", "/c", "exit", timeout=300)  # makes the prefix
    if not w.c.is_dir():
        pytest.skip(f"wine could not make a prefix: {proc.stderr.strip()[:300]}")
    # one wineserver for the whole module (it would otherwise stop and start between processes)
    subprocess.run(["wineserver", "-p"], env=w.env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, timeout=60)  # it forks and returns
    yield w


@pytest.fixture(scope="module")
def tools(wine, tmp_path_factory):
    """The win64 host, and stand-in Python DLLs of four versions."""
    out = tmp_path_factory.mktemp("wine_tools")

    def cc(*args: str) -> None:
        proc = subprocess.run([*zig_cc(), "-target", WIN64.triple, "-O2", "-std=c99", "-Wall", *args],
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr

    cc("-o", str(out / "fmi2_host_win.exe"), str(HERE / "c_host" / "fmi2_host_win.c"))
    cc("-o", str(out / "fmi3_host_win.exe"), str(HERE / "c_host" / "fmi3_host_win.c"))
    for version in ("3.7.17", "3.9.18", "3.12.1", "3.13.0"):
        cc("-shared", f'-DFAKE_VERSION="{version} (fake)"', "-o", str(out / f"fake{version}.dll"),
           str(HERE / "c_host" / "fake_python_win.c"))
    # as a Python host's own, running already
    cc("-shared", '-DFAKE_VERSION="3.12.1 (fake)"', "-DFAKE_INITIALIZED=1", "-o",
       str(out / "running3.12.1.dll"), str(HERE / "c_host" / "fake_python_win.c"))
    return out


@pytest.fixture(scope="module")
def unzipped(built, tmp_path_factory):
    out = tmp_path_factory.mktemp("wine_fmus")
    for comp, model in ALL_FMUS.items():
        with zipfile.ZipFile(built.fmus[comp]) as zf:
            zf.extractall(out / model)
    return out


def host(wine, tools, unzipped, model="QuadrotorPlant", dll=None, env=None, preload=None):
    binary = unzipped / model / "binaries" / "win64" / (dll or f"{model}.dll")
    first = ["--preload", preload] if preload else []
    return run_host(wine, tools / "fmi2_host_win.exe", *first, windows_path(binary), "{guid}",
                    "file:///" + windows_path(unzipped / model / "resources").replace("\\", "/"), env=env)


def run_host(wine, program: Path, *args: str, env=None) -> subprocess.CompletedProcess:
    """One of the win64 hosts under Wine. Each prints "<name> started" first, before it loads
    any DLL. Without that line Wine never ran the program (seen once on a loaded CI machine: an
    empty output), which is no answer of the loader's: it is tried again, twice at most, with a
    warning. A program that started is never rerun, whatever it printed or however it ended."""
    failed = []
    for _ in range(3):
        proc = wine.run(str(program), *args, env=env)
        assert proc.returncode >= 0, f"killed by signal {-proc.returncode}: {proc.stderr}"
        if proc.stdout.startswith(f"{program.stem} started"):
            if failed:
                warnings.warn(f"Wine did not run {program.name} at first ({'; '.join(failed)})", stacklevel=2)
            return proc
        failed.append(f"exit status {proc.returncode:#x}, output {proc.stdout[:200]!r}, "
                      f"errors {proc.stderr.strip()[-300:]!r}")
    pytest.fail(f"Wine never ran {program.name}, in 3 tries: " + "; ".join(failed))


def install_fake(wine, tools, version: str, folder: str, dll: str, stdlib: bool = True) -> None:
    where = wine.c / folder
    where.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(tools / f"fake{version}.dll", where / dll)
    if stdlib:
        (where / "Lib").mkdir(exist_ok=True)
        (where / "Lib" / "os.py").write_text("# the landmark of a Windows Python's standard library\n")


def error_line(stdout: str) -> str:
    lines = [line for line in stdout.splitlines() if "[fmi2Error][logStatusError]" in line]
    assert len(lines) == 1, stdout
    return lines[0]


@pytest.mark.parametrize("model", list(ALL_FMUS.values()))
def test_the_win64_dll_loads_exports_fmi2_and_answers_null_without_python(wine, tools, unzipped, model):
    wine.forget_pythons()
    proc = host(wine, tools, unzipped, model)
    out = proc.stdout
    assert "exports: all 35 present" in out, out
    assert "fmi2GetVersion: 2.0" in out and "fmi2GetTypesPlatform: default" in out
    line = error_line(out)
    assert "no usable Python found" in line and "64-bit CPython 3.8 or later" in line
    assert "no python3X.dll or python3.dll on PATH" in line and "PythonCore" in line and "py launcher" in line
    assert "fmi2Instantiate returned NULL" in out
    assert proc.returncode == NOT_FOUND, (proc.returncode, out, proc.stderr)


def test_pythonfmus_own_dll_does_not_even_load_without_python(wine, tools, unzipped):
    """What Windows got before the win64 loader: PythonFMU's DLL needs python3.dll at load time."""
    wine.forget_pythons()
    proc = host(wine, tools, unzipped, dll=REAL_BINARY_WIN64)
    assert "LoadLibrary" in proc.stdout and "Windows error 126" in proc.stdout, proc.stdout
    assert proc.returncode == 2


def test_every_candidate_and_why_it_failed_reaches_the_logger_in_search_order(wine, tools, unzipped):
    wine.forget_pythons()
    junk = wine.c / "junk"
    junk.mkdir(exist_ok=True)
    (junk / "python3.dll").write_text("not a DLL\n")
    install_fake(wine, tools, "3.7.17", "old", "python311.dll")
    wine.register("HKCU", "3.11", r"C:\old")
    wine.register("HKLM", "3.10", r"C:\missing")
    wine.register("HKCU", "3.12-32", r"C:\old")  # 32-bit: not a candidate
    proc = host(wine, tools, unzipped, env={"WINEPATH": r"C:\junk", "PY_PYTHON": "3.10"})
    line = error_line(proc.stdout)
    assert "no usable Python found" in line and "the host process (no Python in it)" in line
    path_at = line.index(r"C:\junk\python3.dll, found on PATH (")
    launcher_at = line.index(r"C:\missing\python310.dll, the py launcher's default, from "
                             r"HKLM\Software\Python\PythonCore\3.10\InstallPath (no such file)")
    registry_at = line.index(r"C:\old\python311.dll, from HKCU\Software\Python\PythonCore\3.11\InstallPath "
                             "(it is Python 3.7.17 (fake); CPython 3.8 or later is needed)")
    assert path_at < launcher_at < registry_at, line
    assert "Windows error 193" in line[path_at:launcher_at]  # not a valid DLL
    assert "3.12-32" not in line and line.count("python311.dll") == 1
    assert proc.returncode == NOT_FOUND


def test_a_registered_python_starts_with_its_home_and_a_failed_pythonfmu_dll_is_named(wine, tools, unzipped):
    wine.forget_pythons()
    install_fake(wine, tools, "3.12.1", "Python312", "python312.dll")
    wine.register("HKCU", "3.12", r"C:\Python312")
    proc = host(wine, tools, unzipped)
    out = proc.stdout
    # started as on Linux: PYTHONHOME = its folder while it starts (seen by the UCRT, as a real
    # Python reads it), no signal handlers, the GIL released
    calls = [line for line in out.splitlines() if line.startswith("fake python")]
    assert calls == [r"fake python 3.12.1 (fake): Py_InitializeEx(0), PYTHONHOME C:\Python312, in the UCRT "
                     r"C:\Python312", "fake python: PyEval_SaveThread"], out
    # the loader serves every call itself (no PythonFMU DLL to load): the stand-in is no full
    # CPython, and the one line names what it lacks
    line = error_line(out)
    assert "the Python library in use lacks PyGILState_Ensure (not a CPython 3.8 or later?)" in line, line
    assert "pythonfmu-export.dll" not in line
    # a PYTHONHOME set by the user is the one used, and checked: no standard library there
    proc = host(wine, tools, unzipped, env={"PYTHONHOME": r"C:\elsewhere"})
    assert "Py_InitializeEx" not in proc.stdout
    line = error_line(proc.stdout)
    assert r"C:\Python312\python312.dll, from HKCU" in line
    assert r"its standard library is missing: C:\elsewhere\Lib\os.py not found (PYTHONHOME is set)" in line


def test_the_processs_own_python_is_used_first_and_an_unusable_one_stops_the_search(wine, tools, unzipped):
    """Step 1, as in a Python host: a Python DLL the process has loaded already."""
    wine.forget_pythons()
    install_fake(wine, tools, "3.9.18", "Python39", "python39.dll")
    wine.register("HKCU", "3.9", r"C:\Python39")  # never reached
    # a running Python without python3.dll beside it: used as it is; PythonFMU's DLL finds no python3.dll
    install_fake(wine, tools, "3.12.1", "host312", "python312.dll")
    shutil.copyfile(tools / "running3.12.1.dll", wine.c / "host312" / "python312.dll")
    proc = host(wine, tools, unzipped, preload=r"C:\host312\python312.dll")
    assert "Py_InitializeEx" not in proc.stdout and "3.9.18" not in proc.stdout
    line = error_line(proc.stdout)
    # the running one is used as it is (no python3.dll needed: the loader looks its functions up
    # in the DLL it found); the stand-in then lacks what the loader calls, and the line says so
    assert "the Python library in use lacks PyGILState_Ensure" in line, line
    # a Python in the process that cannot be used stops the search: no second one beside it
    proc = host(wine, tools, unzipped, preload=windows_path(tools / "fake3.7.17.dll"))
    line = error_line(proc.stdout)
    assert "the process has a Python library that cannot be used" in line and "3.7.17" in line
    assert "no other can be loaded beside it" in line and "Python39" not in line
    assert proc.returncode == NOT_FOUND


@pytest.mark.parametrize("system, folder", [("QuadrotorSystem", "plain"), ("QuadrotorFlight", "dossier é")])
def test_a_container_answers_null_with_its_inner_fmus_message_without_python(wine, tools, built, system,
                                                                             folder, tmp_path):
    """FMPy's container runtime would abort the host when an inner FMU cannot start; the
    container's win64 loader checks the inner FMUs first. Also from a folder whose name is not
    ASCII (its list of inner FMUs is read through the wide API)."""
    wine.forget_pythons()
    container = next(box for _, box in built.systems.values() if box is not None and box.stem == system)
    with zipfile.ZipFile(container) as zf:
        zf.extractall(tmp_path / folder / system)
    proc = host(wine, tools, tmp_path / folder, model=system, dll="container_fmu.dll")
    line = error_line(proc.stdout)
    assert "the inner FMU QuadrotorPlant cannot start: no usable Python found" in line, line
    assert proc.returncode == NOT_FOUND, (proc.returncode, proc.stdout, proc.stderr)


def test_path_comes_first_then_the_launchers_default_then_the_newest_registered(wine, tools, unzipped):
    wine.forget_pythons()
    install_fake(wine, tools, "3.13.0", "onpath", "python313.dll")
    install_fake(wine, tools, "3.9.18", "Python39", "python39.dll")
    install_fake(wine, tools, "3.12.1", "Python312", "python312.dll")
    wine.register("HKLM", "3.9", r"C:\Python39")
    wine.register("HKCU", "3.12", r"C:\Python312")

    def chosen(env):
        out = host(wine, tools, unzipped, env=env).stdout
        started = [line for line in out.splitlines() if "Py_InitializeEx" in line]
        assert len(started) == 1, out
        return started[0]

    assert "3.13.0" in chosen({"WINEPATH": r"C:\onpath"})
    assert "3.9.18" in chosen({"PY_PYTHON": "3.9"})
    assert "3.12.1" in chosen({})  # the newest registered
    # the launcher's default from py.ini ([defaults] python=3.9) in %LOCALAPPDATA%
    local = next(wine.c.glob("users/*/AppData/Local"))
    (local / "py.ini").write_text("[defaults]\npython=3.9\n")
    try:
        assert "3.9.18" in chosen({})
        assert "3.12.1" in chosen({"PY_PYTHON": "3.12"})  # the variable wins over py.ini, as in py.exe
    finally:
        (local / "py.ini").unlink()


# ---- FMI 3.0 ----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def unzipped3(built3, tmp_path_factory):
    out = tmp_path_factory.mktemp("wine_fmus3")
    for comp, model in ALL_FMUS.items():
        with zipfile.ZipFile(built3.fmus3[comp]) as zf:
            zf.extractall(out / model)
    return out


def host3(wine, tools, unzipped3, model="QuadrotorPlant", dll=None):
    binary = unzipped3 / model / "binaries" / WIN64.name / (dll or f"{model}.dll")
    return run_host(wine, tools / "fmi3_host_win.exe", windows_path(binary), "{token}",
                    windows_path(unzipped3 / model / "resources") + "\\")


@pytest.mark.parametrize("model", list(ALL_FMUS.values()))
def test_the_fmi3_win64_dll_loads_exports_fmi3_and_answers_null_without_python(wine, tools, unzipped3, model):
    wine.forget_pythons()
    proc = host3(wine, tools, unzipped3, model)
    out = proc.stdout
    assert "exports: all 76 present" in out, out  # the 75 of FMI 3.0 and finalizePythonInterpreter
    assert "fmi3GetVersion: 3.0" in out
    lines = [line for line in out.splitlines() if line.startswith("[fmi3Error][logStatusError]")]
    assert len(lines) == 1, out
    line = lines[0]
    assert "no usable Python found" in line and "64-bit CPython 3.8 or later" in line
    assert "no python3X.dll or python3.dll on PATH" in line and "PythonCore" in line and "py launcher" in line
    assert "fmi3InstantiateCoSimulation returned NULL" in out
    assert proc.returncode == NOT_FOUND, (proc.returncode, out, proc.stderr)


def test_pythonfmu3s_own_dll_does_not_even_load_without_python(wine, tools, unzipped3):
    """What an FMI 3.0 FMU of pythonfmu3 gives Windows without the loader: its DLL needs
    python3.dll at load time."""
    wine.forget_pythons()
    proc = host3(wine, tools, unzipped3, dll=REAL_BINARY3_WIN64)
    assert "LoadLibrary" in proc.stdout and "Windows error 126" in proc.stdout, proc.stdout
    assert proc.returncode == 2


@pytest.mark.parametrize("system", ["QuadrotorSystem", "QuadrotorFlight"])
def test_an_fmi3_container_answers_null_with_its_inner_fmus_message_without_python(
        wine, tools, built3, system, tmp_path):
    """The FMI 3.0 container's win64 loader checks the inner FMUs before FMPy's runtime, which
    would abort the host, sees fmi3InstantiateCoSimulation."""
    wine.forget_pythons()
    box = next(b for b in built3.containers3.values() if b.stem == system)
    with zipfile.ZipFile(box) as zf:
        zf.extractall(tmp_path / system)
    proc = host3(wine, tools, tmp_path, model=system, dll="container_fmu.dll")
    out = proc.stdout
    assert "exports: all 76 present" in out, out
    lines = [line for line in out.splitlines() if line.startswith("[fmi3Error][logStatusError]")]
    assert len(lines) == 1, out
    assert "the inner FMU QuadrotorPlant cannot start: no usable Python found" in lines[0], lines[0]
    assert "fmi3InstantiateCoSimulation returned NULL" in out
    assert proc.returncode == NOT_FOUND, (proc.returncode, out, proc.stderr)


def test_the_fmi3_loader_starts_a_registered_python_and_names_pythonfmu3s_dll(wine, tools, unzipped3):
    """The same search as FMI 2.0's (pystart.c): a registered Python is started with its home;
    the stand-in is no full CPython (the loader, which serves every call, finds no
    PyGILState_Ensure in it), and the message says which."""
    wine.forget_pythons()
    install_fake(wine, tools, "3.12.1", "Python312", "python312.dll")
    wine.register("HKCU", "3.12", r"C:\Python312")
    proc = host3(wine, tools, unzipped3)
    out = proc.stdout
    started = [line for line in out.splitlines() if line.startswith("fake python 3.12.1 (fake): Py_Init")]
    assert len(started) == 1, out
    lines = [line for line in out.splitlines() if line.startswith("[fmi3Error][logStatusError]")]
    assert len(lines) == 1, out
    # the loader serves every call (no pythonfmu3 DLL): the stand-in lacks what it calls
    assert "the Python library in use lacks PyGILState_Ensure" in lines[0], lines[0]
    assert proc.returncode == NOT_FOUND
