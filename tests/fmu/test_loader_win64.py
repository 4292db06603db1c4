"""The win64 loader in the FMUs (quadfmu/fmi/loader.py, compile_loader_win64): what the build
puts in binaries/win64, that the DLL is reproducible (no build path, no timestamp) and exports
only the FMI functions, and that a build without mingw-w64 says so in one line and ships
PythonFMU's DLL as before. The same for the FMI 3.0 FMUs (compile_loader3_win64, in front of
pythonfmu3's DLL in binaries/x86_64-windows): the same exports as pythonfmu3's DLL, the same
one line without mingw-w64. That the DLLs load and behave under Wine is
tests/interop/test_wine.py."""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from quadfmu.fmi.loader import (
    CONTAINER_RUNTIME_WIN64,
    MINGW,
    PLATFORM3_WIN64,
    REAL_BINARY_WIN64,
    compile_loader3_win64,
    compile_loader_win64,
    container_loader3_win64,
    container_loader_win64,
    native_loader3_win64,
    native_loader_win64,
)
from quadfmu.fmi.packaging import ALL_FMUS, FMUS

ROOT = Path(__file__).resolve().parents[2]
FMI2_CS = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate", "fmi2FreeInstance",
    "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
    "fmi2Reset", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal",
    "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
    "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
    "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus",
}
needs_mingw = pytest.mark.skipif(shutil.which(MINGW) is None, reason=f"no mingw-w64 ({MINGW} on PATH)")


def entries(path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as zf:
        return {n: zf.read(n) for n in zf.namelist()}


def is_pythonfmu_dll(data: bytes) -> bool:
    return data[:2] == b"MZ" and b"python3.dll" in data and b"PyGILState_Ensure" in data


def pe_timestamps(data: bytes) -> tuple[int, int]:
    """The COFF header's TimeDateStamp and the export directory's, of a PE32+ DLL."""
    pe = struct.unpack_from("<I", data, 0x3C)[0]
    assert data[pe:pe + 4] == b"PE\0\0"
    coff_stamp = struct.unpack_from("<I", data, pe + 8)[0]
    n_sections, opt_size = (struct.unpack_from("<H", data, pe + k)[0] for k in (6, 20))
    opt = pe + 24
    assert struct.unpack_from("<H", data, opt)[0] == 0x20B  # PE32+ (64-bit)
    export_rva = struct.unpack_from("<I", data, opt + 112)[0]
    sections = opt + opt_size
    for i in range(n_sections):
        s = sections + 40 * i
        vsize, vaddr, _, raw = struct.unpack_from("<IIII", data, s + 8)
        if vaddr <= export_rva < vaddr + vsize:
            return coff_stamp, struct.unpack_from("<I", data, raw + export_rva - vaddr + 4)[0]
    raise AssertionError("no export directory")


def pe_imports_and_exports(data: bytes, tmp_path: Path) -> tuple[list[str], set[str]]:
    """The DLLs a PE file imports and the names it exports, as objdump reads them."""
    objdump = shutil.which("x86_64-w64-mingw32-objdump")
    if objdump is None:
        pytest.skip("no x86_64-w64-mingw32-objdump (binutils-mingw-w64)")
    dll = tmp_path / "dump.dll"
    dll.write_bytes(data)
    dump = subprocess.run([objdump, "-p", str(dll)], capture_output=True, text=True, check=True).stdout
    dll.unlink()
    imports = sorted(line.split(":", 1)[1].strip() for line in dump.splitlines() if "DLL Name:" in line)
    table = dump.split("[Ordinal/Name Pointer] Table", 1)[1].split("\n\n", 1)[0]
    exported = {line.split("]")[-1].strip() for line in table.splitlines() if line.strip().startswith("[")}
    return imports, exported


@needs_mingw
@pytest.mark.parametrize("comp", list(ALL_FMUS))
def test_every_fmu_has_the_win64_loader_in_place_of_pythonfmus_dll(built, comp, tmp_path):
    loader = native_loader_win64()
    assert loader.binary is not None and loader.note is None, loader.note
    files = entries(built.fmus[comp])
    model = ALL_FMUS[comp]
    assert files[f"binaries/win64/{model}.dll"] == loader.binary
    # no Python import in the loader (its direct calls look theirs up at run time, pyslave.c)
    assert not any("python" in d.lower() for d in pe_imports_and_exports(loader.binary, tmp_path)[0])
    # PythonFMU's DLL is not shipped: the loader serves every call (pyslave.c)
    assert sorted(n for n in files if n.startswith("binaries/win64/")) == [f"binaries/win64/{model}.dll"]


@needs_mingw
def test_the_container_embeds_the_inner_fmus_win64_loaders_behind_its_own(built):
    box = entries(built.container)
    # its own: the container variant in front of FMPy's runtime (tests/interop/test_wine.py)
    assert box["binaries/win64/container_fmu.dll"] == container_loader_win64().binary
    runtime = box[f"binaries/win64/{CONTAINER_RUNTIME_WIN64}"]
    assert runtime[:2] == b"MZ" and b"bcryptprimitives.dll" in runtime  # FMPy's (Rust) runtime
    assert container_loader_win64().binary != native_loader_win64().binary
    for comp, model in FMUS.items():
        inner = entries(built.fmus[comp])
        name = f"binaries/win64/{model}.dll"
        assert box[f"resources/{model}/{name}"] == inner[name], (model, name)
        assert f"resources/{model}/binaries/win64/{REAL_BINARY_WIN64}" not in box


@needs_mingw
def test_the_win64_loader_is_reproducible_and_exports_only_the_fmi_functions(tmp_path):
    again = compile_loader_win64()
    binary = native_loader_win64().binary
    assert again.binary == binary
    assert pe_timestamps(binary) == (0, 0)  # -Wl,--no-insert-timestamp
    for path in {str(ROOT), "/work/", "/root/", "/tmp/", sys.base_prefix}:
        assert path.encode() not in binary, path
    objdump = shutil.which("x86_64-w64-mingw32-objdump")
    if objdump is None:
        pytest.skip("no x86_64-w64-mingw32-objdump (binutils-mingw-w64)")
    dll = tmp_path / "loader.dll"
    dll.write_bytes(binary)
    dump = subprocess.run([objdump, "-p", str(dll)], capture_output=True, text=True, check=True).stdout
    imports = sorted(line.split(":", 1)[1].strip() for line in dump.splitlines() if "DLL Name:" in line)
    assert imports == ["ADVAPI32.dll", "KERNEL32.dll", "msvcrt.dll"]  # system DLLs only: no libgcc DLL
    table = dump.split("[Ordinal/Name Pointer] Table", 1)[1].split("\n\n", 1)[0]
    exported = {line.split("]")[-1].strip() for line in table.splitlines() if line.strip().startswith("[")}
    # qfmuProbe: for a container; qfmuDirectCalls: for a host that keeps the GIL (quadfmu's master)
    assert exported == FMI2_CS | {"finalizePythonInterpreter", "qfmuProbe", "qfmuDirectCalls",
                                  "qfmuThreadStates"}


def test_without_mingw_the_build_says_so_in_one_line_and_ships_pythonfmus_dll(built, tmp_path):
    # a PATH with the Linux C toolchain but no mingw-w64: the Linux loader is built as usual
    tools = tmp_path / "bin"
    tools.mkdir()
    cc = shutil.which("cc") or shutil.which("gcc")
    for name in ("cc", "gcc", "as", "ld", "ld.bfd"):
        found = shutil.which(name)
        if found:
            (tools / name).symlink_to(found)
    env = {k: v for k, v in os.environ.items() if k != "CC"}
    env["PATH"] = str(tools)
    code = ("import sys; from quadfmu.fmi.build import build_all; "
            "build_all(sys.argv[1], sys.argv[2], container=False, standalone=False)")  # the quick build
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "fmus"), str(tmp_path / "ssp")],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    notes = [line for line in proc.stdout.splitlines() if line.startswith("note:")]
    win64 = [line for line in notes if "win64" in line]
    assert len(win64) == 1, proc.stdout
    assert f"no mingw-w64 ({MINGW} on PATH)" in win64[0]
    assert "PythonFMU's DLL" in win64[0] and "python3.dll" in win64[0] and "docs/interop.md" in win64[0]
    if cc:
        assert notes == win64, proc.stdout  # the Linux loader was built: its note is not there
    for model in ALL_FMUS.values():
        files = entries(tmp_path / "fmus" / f"{model}.fmu")
        assert f"binaries/win64/{REAL_BINARY_WIN64}" not in files
        dll = files[f"binaries/win64/{model}.dll"]
        assert is_pythonfmu_dll(dll)  # PythonFMU's, as before the win64 loader existed


def test_no_fmu_carries_a_macos_binary(built):
    """What a macOS user gets (docs/interop.md, macOS): no darwin64 binary in any FMU, neither
    a component nor a container, so no tool is told that the FMUs run there."""
    from quadfmu.fmi.packaging import SYSTEMS

    boxes = [box for _, box in built.systems.values() if box is not None]
    assert boxes and len(boxes) == len(SYSTEMS)  # every system has its container
    for fmu in [*built.fmus.values(), *boxes]:
        platforms = {name.split("/")[1] for name in entries(fmu) if name.startswith("binaries/")}
        assert platforms == {"linux64", "win64"}, (fmu.name, platforms)


# ---- FMI 3.0 ----------------------------------------------------------------------------------

@needs_mingw
@pytest.mark.parametrize("comp", list(ALL_FMUS))
def test_every_fmi3_fmu_has_the_win64_loader_in_place_of_pythonfmu3s_dll(built3, comp, tmp_path):
    loader = native_loader3_win64()
    assert loader.binary is not None and loader.note is None, loader.note
    files = entries(built3.fmus3[comp])
    model = ALL_FMUS[comp]
    folder = f"binaries/{PLATFORM3_WIN64}"
    assert files[f"{folder}/{model}.dll"] == loader.binary
    assert not any("python" in d.lower() for d in pe_imports_and_exports(loader.binary, tmp_path)[0])
    assert sorted(n for n in files if n.startswith(f"{folder}/")) == [f"{folder}/{model}.dll"]
    assert loader.binary != native_loader_win64().binary  # not the FMI 2.0 loader: its types are fmi3's


@needs_mingw
def test_the_fmi3_win64_loader_is_reproducible_and_exports_what_pythonfmu3s_dll_does(built3, tmp_path):
    again = compile_loader3_win64()
    binary = native_loader3_win64().binary
    assert again.binary == binary
    assert pe_timestamps(binary) == (0, 0)  # -Wl,--no-insert-timestamp
    for path in {str(ROOT), "/work/", "/root/", "/tmp/", sys.base_prefix}:
        assert path.encode() not in binary, path
    imports, exported = pe_imports_and_exports(binary, tmp_path)
    assert imports == ["ADVAPI32.dll", "KERNEL32.dll", "msvcrt.dll"]  # system DLLs only
    from quadfmu.fmi.packaging import installed_package

    real = (installed_package("pythonfmu3") / "resources" / "binaries" / PLATFORM3_WIN64
            / "pythonfmu-export.dll").read_bytes()  # not shipped: what the loader stands in for
    real_imports, real_exported = pe_imports_and_exports(real, tmp_path)
    assert "python3.dll" in real_imports  # why pythonfmu3's DLL alone loads only beside a Python
    fmi3 = {name for name in real_exported if name.startswith("fmi3")}
    assert len(fmi3) == 75  # every function of FMI 3.0 (fmi3FunctionTypes.h)
    # qfmuProbe: for a container; qfmuDirectCalls: for a host that keeps the GIL (quadfmu's master)
    assert exported == fmi3 | {"finalizePythonInterpreter", "qfmuProbe", "qfmuDirectCalls",
                               "qfmuThreadStates"}


@needs_mingw
def test_the_fmi3_containers_have_the_win64_container_loader_in_front_of_fmpys_dll(built3, tmp_path):
    """binaries/x86_64-windows/container_fmu.dll is the FMI 3.0 loader's container variant (it checks
    the inner FMUs first: tests/interop/test_wine.py), FMPy's DLL beside it, both exporting the
    75 fmi3 functions."""
    loader = container_loader3_win64()
    assert loader.binary is not None and loader.note is None, loader.note
    assert loader.binary != native_loader3_win64().binary
    folder = f"binaries/{PLATFORM3_WIN64}"
    for name, box in built3.containers3.items():
        files = entries(box)
        assert files[f"{folder}/container_fmu.dll"] == loader.binary, name
        runtime = files[f"{folder}/{CONTAINER_RUNTIME_WIN64}"]
        assert runtime[:2] == b"MZ" and b"bcryptprimitives.dll" in runtime  # FMPy's (Rust) runtime
        _, ours = pe_imports_and_exports(loader.binary, tmp_path)
        _, theirs = pe_imports_and_exports(runtime, tmp_path)
        fmi3 = {n for n in theirs if n.startswith("fmi3")}
        extra = {"finalizePythonInterpreter", "qfmuProbe", "qfmuDirectCalls", "qfmuThreadStates"}
        assert len(fmi3) == 75 and ours == fmi3 | extra, name


def test_without_mingw_the_fmi3_loader_gives_the_fmi2_note_said_once(tmp_path):
    """No mingw-w64: the FMI 3.0 win64 loader has the FMI 2.0 loader's one line, so build_all3
    prints nothing more (notes3: build_all said it); the FMUs keep pythonfmu3's DLL (wrap_binary3_win64
    does nothing without a loader)."""
    code = ("from quadfmu.fmi.build import notes3; "
            "from quadfmu.fmi.loader import native_loader3_win64 as a, native_loader_win64 as b, "
            "wrap_binary3_win64 as wrap; "
            "entries = {'binaries/x86_64-windows/X.dll': b'theirs'}; "
            "print(a().binary is None, a().note == b().note, [n for n in notes3() if 'win64' in n] == [], "
            "wrap(entries, a()), entries == {'binaries/x86_64-windows/X.dll': b'theirs'}); print(a().note)")
    env = {k: v for k, v in os.environ.items() if k != "CC"}
    env["PATH"] = str(tmp_path)  # nothing on it
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    same, note = proc.stdout.splitlines()
    assert same == "True True True False True"
    assert f"no mingw-w64 ({MINGW} on PATH)" in note and "x86_64-windows" in note and "pythonfmu3's" in note
    assert "python3.dll" in note and "docs/interop.md" in note
