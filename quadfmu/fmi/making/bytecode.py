"""Byte code inside the FMUs: each Python file of an FMU's ``resources/`` with its compiled form
beside it, ``__pycache__/<name>.<tag>.pyc`` for the building interpreter (``cpython-311``).

Every host unpacks an FMU into a new folder (FMPy, fmusim, Ecos, libcosim; our master too), so
without it each run compiles the FMU's Python from source: most of the time an FMU's first
instantiate spends in Python, and about a fifth of a short ``quadfmu simulate``
(docs/performance.md, "The command's start"). With it, an interpreter of the building version
reads the byte code; any other version (the FMUs run on CPython 3.8-3.13) ignores files that
are not of its tag and compiles from source as before.

The files are hash-based and checked (PEP 552): the interpreter compares a hash of the source
beside it with the one recorded, so an unpacked source edited by hand is compiled again, and
no file time is involved (unpacking sets none that could be trusted). They are compiled in a
fresh interpreter (no ``site``, no ``PYTHON*`` variable but a fixed hash seed, which ``-I``
would ignore) so that the bytes depend on the sources and the interpreter only, not on what
the building process had imported nor on the hash seed (3.11's marshal output does not
depend on it; older versions' order of constant sets may): two builds of the same sources
stay byte-identical (``tests/fmu/test_build.py``)."""

from __future__ import annotations

import hashlib
import marshal
import os
import subprocess
import sys

from quadfmu.fmi.shared.binaries import RUNTIME
from quadfmu.fmi.shared.components import BuildError

_COMPILE = r"""
import importlib.util, marshal, sys
sources = marshal.loads(sys.stdin.buffer.read())
out = {}
for name, source in sources.items():
    code = compile(source, name, "exec", dont_inherit=True, optimize=0)
    # PEP 552: magic, flags (hash-based, checked), the source's hash, the code object
    out[name] = (importlib.util.MAGIC_NUMBER + (3).to_bytes(4, "little")
                 + importlib.util.source_hash(source) + marshal.dumps(code))
sys.stdout.buffer.write(marshal.dumps((sys.implementation.cache_tag, out)))
"""

_done: dict[tuple[str, str], tuple[str, bytes]] = {}
"""(member, SHA-256 of its source) -> (the pyc's member name, its bytes): the FMUs of one build
share their package, compiled once per process."""


def compiled_name(member: str, tag: str) -> str:
    """``resources/pkg/mod.py`` -> ``resources/pkg/__pycache__/mod.<tag>.pyc``."""
    folder, _, file = member.rpartition("/")
    return f"{folder}/__pycache__/{file[:-3]}.{tag}.pyc"


def compiles(member: str) -> bool:
    """True for the members given byte code: the Python files of ``resources/``, except the
    bundled interpreter's (its standard library is a zip of its own)."""
    return member.startswith("resources/") and member.endswith(".py") and not member.startswith(RUNTIME + "/")


def byte_code(entries: dict[str, bytes]) -> dict[str, bytes]:
    """The compiled files for the Python sources among ``entries`` (member -> bytes), as new
    members: ``{pyc member: bytes}``. A source that does not compile is a :class:`BuildError`
    naming it."""
    sources = {m: data for m, data in entries.items() if compiles(m)}
    keys = {m: (m, hashlib.sha256(data).hexdigest()) for m, data in sources.items()}
    todo = {m: data for m, data in sources.items() if keys[m] not in _done}
    if todo:
        env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
        env["PYTHONHASHSEED"] = "0"
        proc = subprocess.run([sys.executable, "-S", "-s", "-c", _COMPILE], input=marshal.dumps(todo),
                              capture_output=True, env=env, timeout=300)
        if proc.returncode != 0:
            last = proc.stderr.decode(errors="replace").strip().splitlines()[-3:]
            raise BuildError("cannot compile the FMU's Python to byte code: " + " / ".join(last))
        tag, compiled = marshal.loads(proc.stdout)
        for m, pyc in compiled.items():
            _done[keys[m]] = (compiled_name(m, tag), pyc)
    return dict(_done[keys[m]] for m in sources)
