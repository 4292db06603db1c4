"""The Linux floors of the FMUs, computed, not written: every ELF file the built FMUs ship (the
loaders, PythonFMU's and pythonfmu3's binaries, FMPy's container runtime, the bundled
interpreter and its extension modules; a container's inner FMUs too) is read with lief (the
test extra) for the symbol versions it needs (GLIBC_x, GLIBCXX_x, CXXABI_x) and the libraries it
names (DT_NEEDED). docs/interop.md ("Floors") has two tables: what each shipped binary needs,
and which distributions run which FMUs. Both must be what the FMUs say: a binary that changes,
appears or goes (PythonFMU's leaving the FMUs, a new bundle) fails here until the tables are
updated."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import pytest

lief = pytest.importorskip("lief", reason="lief (pip install -e .[test]) reads the ELF files")

DOCS = Path(__file__).resolve().parents[2] / "docs" / "interop.md"
GLIBC_OWN = {"libc.so.6", "libm.so.6", "libdl.so.2", "libpthread.so.0", "librt.so.1", "libutil.so.1",
             "ld-linux-x86-64.so.2"}
"""glibc's own libraries: there with any glibc, their floor is the GLIBC version."""
FAMILIES = ("GLIBC", "GLIBCXX", "CXXABI")


def version(text: str) -> tuple[int, ...]:
    return tuple(int(x) for x in re.findall(r"\d+", text))


def role(name: str) -> str:
    """What a shipped ELF file is, as the docs' table names it: an inner FMU's file (a container's
    resources/<Model>/...) as the FMU's own; the loaders as <model>.so."""
    inner = re.match(r"resources/[^/]+/((?:binaries|resources)/.*)", name)
    if inner and not name.startswith("resources/python-runtime/"):
        name = inner.group(1)
    runtime = re.match(r"resources/python-runtime/lib/(libpython3\.\d+\.so\.1\.0|python3\.\d+/lib-dynload/)",
                       name)
    if runtime:
        part = runtime.group(1)
        return ("resources/python-runtime/lib/python3.X/lib-dynload/*.so" if "lib-dynload" in part
                else "resources/python-runtime/lib/libpython3.X.so.1.0")
    binary = re.match(r"binaries/([^/]+)/(.+)$", name)
    if binary is None:
        return name  # a file the table has no pattern for: its own row
    folder, file = binary.groups()
    # the loader is <modelIdentifier>.so; a library beside it (lib*.so: PythonFMU's, pythonfmu3's,
    # FMPy's container runtime) and the containers' own loader keep their names
    return f"binaries/{folder}/{file if file.startswith(('lib', 'container_fmu.')) else '<model>.so'}"


def needs(data: bytes) -> tuple[dict[str, str], set[str]]:
    """(family -> the highest version of it the file needs, the libraries it names beyond glibc's)."""
    elf = lief.ELF.parse(list(data))
    floors: dict[str, str] = {}
    for requirement in elf.symbols_version_requirement:
        for aux in requirement.get_auxiliary_symbols():
            family = aux.name.rsplit("_", 1)[0]
            if family in FAMILIES and (family not in floors or version(aux.name) > version(floors[family])):
                floors[family] = aux.name
    return floors, set(elf.libraries) - GLIBC_OWN


def merge(into: dict, floors: dict[str, str], libs: set[str]) -> None:
    for family, name in floors.items():
        if family not in into["floors"] or version(name) > version(into["floors"][family]):
            into["floors"][family] = name
    into["libs"] |= libs


def elf_files(fmu: Path, bundle: bool):
    with zipfile.ZipFile(fmu) as zf:
        for name in zf.namelist():
            if not bundle and "python-runtime/" in name:
                continue
            data = zf.read(name)
            if data[:4] == b"\x7fELF":
                yield name, data


def table(marker: str) -> list[list[str]]:
    """The Markdown table after ``<!-- marker -->`` in docs/interop.md, header row first."""
    text = DOCS.read_text()
    assert f"<!-- {marker} -->" in text, f"docs/interop.md has no <!-- {marker} --> table"
    rows = []
    for line in text.split(f"<!-- {marker} -->", 1)[1].lstrip().splitlines():
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if not all(set(c) <= set("-: ") for c in cells):
            rows.append(cells)
    return rows


def cell_floor(cell: str, family: str) -> str | None:
    return None if cell in ("—", "-", "") else f"{family}_{cell}"


@pytest.fixture(scope="module")
def kinds(built3) -> dict[str, list[Path]]:
    """The kinds of FMU the distribution table's columns name, with their files."""
    boxes2 = [box for _, box in built3.systems.values() if box is not None]
    return {"FMI 2.0 components": list(built3.fmus.values()),
            "FMI 3.0 components": list(built3.fmus3.values()),
            "FMI 2.0 containers": boxes2, "FMI 3.0 containers": list(built3.containers3.values()),
            "standalone FMUs": [*built3.fmus.values(), *built3.fmus3.values()]}


def test_the_docs_table_of_what_each_shipped_binary_needs_is_what_the_binaries_say(kinds):
    measured: dict[str, dict] = {}
    for fmus in kinds.values():
        for fmu in fmus:
            for name, data in elf_files(fmu, bundle=True):
                merge(measured.setdefault(role(name), {"floors": {}, "libs": set()}), *needs(data))
    header, *rows = table("floors: binaries")
    assert header[:5] == ["shipped binary", "GLIBC", "GLIBCXX", "CXXABI", "libraries beyond glibc's"]
    documented = {}
    for cells in rows:
        key = cells[0].strip("`")
        floors = {f: cell_floor(cells[1 + i], f) for i, f in enumerate(FAMILIES)}
        libs = set() if cells[4] in ("—", "") else {x.strip(" `") for x in cells[4].split(",")}
        documented[key] = {"floors": {f: v for f, v in floors.items() if v}, "libs": libs}
    assert sorted(documented) == sorted(measured), "rows of docs/interop.md against the binaries shipped"
    for key in measured:
        assert documented[key] == measured[key], key


def test_the_docs_table_of_what_runs_on_each_distribution_follows_from_the_floors(kinds):
    """Each distribution's glibc, libstdc++ (GLIBCXX), libffi and packaged CPythons are written
    (facts of the distributions); what runs there is computed from the FMUs' files: every
    symbol version and library within the distribution's, and a packaged Python of at least
    the version the column's header names (none for the standalone FMUs)."""
    text = DOCS.read_text()
    common = set(re.findall(r"`(lib[^`]+)`", re.search(r"<!-- floors: common -->(.*)", text).group(1)))
    assert "libstdc++.so.6" in common and "libz.so.1" in common
    needed: dict[str, dict] = {}
    for kind, fmus in kinds.items():
        needed[kind] = {"floors": {}, "libs": set()}
        for fmu in fmus:
            for _, data in elf_files(fmu, bundle=kind == "standalone FMUs"):
                merge(needed[kind], *needs(data))
    header, *rows = table("floors: distributions")
    assert header[:5] == ["distribution", "glibc", "GLIBCXX", "libffi", "packaged CPython"]
    columns = header[5:]
    assert [re.sub(r" \(.*\)$", "", c) for c in columns] == list(kinds)
    assert {r[0] for r in rows} >= {"RHEL 8, Rocky 8", "RHEL 9, Rocky 9", "Ubuntu 20.04", "Ubuntu 22.04",
                                    "Ubuntu 24.04", "Debian 11", "Debian 12", "Debian 13"}
    for cells in rows:
        glibc, glibcxx, ffi = f"GLIBC_{cells[1]}", f"GLIBCXX_{cells[2]}", cells[3].strip("`")
        pythons = [version(p) for p in cells[4].split(",")]
        for column, cell in zip(columns, cells[5:]):
            kind = re.sub(r" \(.*\)$", "", column)
            python = re.search(r"Python ≥ (3\.\d+)", column)
            need = needed[kind]
            missing = [n for n in (need["floors"].get("GLIBC"), need["floors"].get("GLIBCXX"))
                       if n and version(n) > version(glibc if n.startswith("GLIBC_") else glibcxx)]
            missing += sorted(lib for lib in need["libs"] if lib not in common | {ffi})
            if python and not any(p >= version(python.group(1)) for p in pythons):
                missing.append(f"Python {python.group(1)}")
            expected = "yes" if not missing else f"no ({', '.join(missing)})"
            assert cell == expected, (cells[0], column)
