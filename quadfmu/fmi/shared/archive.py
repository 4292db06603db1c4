"""Reading zip archives (.ssp, .fmu) within limits, before anything is extracted.

An archive is checked from its central directory first: the number of members, each
member's declared size, their total and each member's compression ratio. Only then is a
member read, in chunks, and the count of bytes actually produced is held to what the member
declared (zipfile stops there too, and checks the CRC). So a small archive whose member
declares a gigabyte is refused without allocating or writing it, and a damaged archive gives
an :class:`ArchiveError` naming the archive and the member instead of a ``zlib.error`` or a
``BadZipFile`` traceback. Member names that are absolute or climb out of the extraction
folder (``../``) are refused too.
"""

from __future__ import annotations

import io
import shutil
import struct
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from quadfmu.models.errors import QuadFmuError


class ArchiveError(QuadFmuError):
    """An archive is not a zip, is damaged, or exceeds the reading limits."""


@dataclass(frozen=True)
class Limits:
    """What an archive may hold. The project's own .ssp holds 7 members of about 11 MB in all
    (its FMUs are standalone: each carries a Python, docs/interop.md), an FMU about 50 members
    of under 6 MB; these limits leave more than an order of magnitude of room."""

    members: int = 10_000
    member_bytes: int = 256 * 2**20
    """declared (uncompressed) size of one member"""
    total_bytes: int = 512 * 2**20
    """declared size of all members together"""
    ratio: float = 200.0
    """uncompressed / compressed size of one member, checked above ``ratio_floor`` bytes"""
    ratio_floor: int = 2**20


LIMITS = Limits()
CHUNK = 2**20


def _mb(n: int) -> str:
    return f"{n / 2**20:.3g} MB"


def open_archive(path: str | Path, what: str) -> zipfile.ZipFile:
    """Open ``path`` as a zip and check its directory against :data:`LIMITS`.

    ``what`` names the archive in messages ("system description", "FMU")."""
    path = Path(path)
    try:
        zf = zipfile.ZipFile(path)
    except FileNotFoundError:
        raise ArchiveError(f"{what} {path} does not exist") from None
    except IsADirectoryError:
        raise ArchiveError(f"{what} {path} is a folder, not a zip archive") from None
    except (zipfile.BadZipFile, zlib.error, OSError, ValueError, EOFError) as err:
        raise ArchiveError(f"{what} {path} is not a readable zip archive ({err})") from None
    try:
        check_directory(zf, f"{what} {path}")
    except BaseException:
        zf.close()
        raise
    return zf


def check_directory(zf: zipfile.ZipFile, where: str, limits: Limits = LIMITS) -> None:
    """Refuse an archive whose directory exceeds ``limits`` or names unsafe paths."""
    infos = zf.infolist()
    if len(infos) > limits.members:
        raise ArchiveError(f"{where} holds {len(infos)} members, more than the {limits.members} "
                           "this tool reads")
    total = 0
    for info in infos:
        _safe_name(info.filename, where)
        if info.file_size > limits.member_bytes:
            raise ArchiveError(f"{where}: member {info.filename} declares {_mb(info.file_size)}, "
                               f"more than the {_mb(limits.member_bytes)} this tool reads per member")
        if (info.file_size > limits.ratio_floor
                and info.file_size > limits.ratio * max(info.compress_size, 1)):
            raise ArchiveError(f"{where}: member {info.filename} would expand "
                               f"{info.file_size / max(info.compress_size, 1):.0f} times "
                               f"({_mb(info.compress_size)} to {_mb(info.file_size)}), more than "
                               f"the {limits.ratio:g} this tool accepts")
        total += info.file_size
    if total > limits.total_bytes:
        raise ArchiveError(f"{where}: its members declare {_mb(total)} in all, more than the "
                           f"{_mb(limits.total_bytes)} this tool reads")


def _safe_name(name: str, where: str) -> PurePosixPath:
    p = PurePosixPath(name.replace("\\", "/"))
    if p.is_absolute() or ".." in p.parts or (p.parts and ":" in p.parts[0]):
        raise ArchiveError(f"{where}: member {name!r} would be written outside its folder")
    return p


class _WriteError(Exception):
    """An OSError of the sink, carried past the handler that blames the archive."""


def _extract(zf: zipfile.ZipFile, info: zipfile.ZipInfo, target: Path, where: str) -> None:
    """Member ``info`` into the file ``target``; an OSError naming no file (a full disk on a
    write, or on the close that flushes it) names ``target``."""
    try:
        with open(target, "wb") as out:
            _copy(zf, info, out.write, where)
    except OSError as err:
        if getattr(err, "filename", None):
            raise
        raise OSError(err.errno or 0, err.strerror or str(err), str(target)) from None


def _copy(zf: zipfile.ZipFile, info: zipfile.ZipInfo, sink: Callable[[bytes], object], where: str) -> None:
    produced = 0
    try:
        with zf.open(info) as src:
            while True:
                chunk = src.read(CHUNK)
                if not chunk:
                    break
                produced += len(chunk)
                if produced > info.file_size:
                    raise ArchiveError(f"{where}: member {info.filename} holds more than the "
                                       f"{info.file_size} bytes it declares")
                try:
                    sink(chunk)
                except OSError as err:  # the disk's fault (a full TMPDIR), not the archive's
                    raise _WriteError(err) from None
    except ArchiveError:
        raise
    except _WriteError as err:
        raise err.args[0] from None
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, NotImplementedError, RuntimeError) as err:
        raise ArchiveError(f"{where}: member {info.filename} is damaged ({err})") from None


def read_member(zf: zipfile.ZipFile, name: str, where: str) -> bytes:
    """The bytes of member ``name`` (the directory was checked by :func:`open_archive`)."""
    try:
        info = zf.getinfo(name)
    except KeyError:
        raise ArchiveError(f"{where} has no member {name}") from None
    parts: list[bytes] = []
    _copy(zf, info, parts.append, where)
    return b"".join(parts)


def extract_member(zf: zipfile.ZipFile, name: str, target: Path, where: str) -> Path:
    """Write member ``name`` to the file ``target``, in chunks."""
    try:
        info = zf.getinfo(name)
    except KeyError:
        raise ArchiveError(f"{where} has no member {name}") from None
    _extract(zf, info, target, where)
    return target


def extract_all(zf: zipfile.ZipFile, dest: Path, where: str,
                include: Callable[[str], bool] = lambda name: True) -> Path:
    """Extract the members ``include`` accepts into ``dest`` (removed again on failure if
    this call created it)."""
    dest = Path(dest)
    created = not dest.exists()
    dest.mkdir(parents=True, exist_ok=True)
    made = {dest}  # the folders made so far: one mkdir per folder, not one per member
    try:
        for info in zf.infolist():
            if not include(info.filename):
                continue
            rel = _safe_name(info.filename, where)
            target = dest.joinpath(*rel.parts)
            folder = target if info.is_dir() else target.parent
            if folder not in made:
                folder.mkdir(parents=True, exist_ok=True)
                made.add(folder)
            if not info.is_dir():
                _extract(zf, info, target, where)
    except BaseException:
        if created:
            shutil.rmtree(dest, ignore_errors=True)
        raise
    return dest


class _Window(io.RawIOBase):
    """Bytes ``[start, start + size)`` of a file, as a seekable read-only file of their own."""

    def __init__(self, path: Path, start: int, size: int) -> None:
        self._file = open(path, "rb")  # noqa: SIM115 - closed with the window
        self._start, self._size, self._pos = start, size, 0

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def tell(self) -> int:
        return self._pos

    def seek(self, offset: int, whence: int = 0) -> int:
        base = {0: 0, 1: self._pos, 2: self._size}[whence]
        self._pos = max(0, base + offset)
        return self._pos

    def readinto(self, buffer) -> int:  # type: ignore[no-untyped-def]
        n = max(0, min(len(buffer), self._size - self._pos))
        if n == 0:
            return 0
        self._file.seek(self._start + self._pos)
        got = self._file.readinto(memoryview(buffer)[:n])
        self._pos += got or 0
        return got or 0

    def close(self) -> None:
        self._file.close()
        super().close()


def open_nested(zf: zipfile.ZipFile, name: str, where: str, what: str) -> zipfile.ZipFile:
    """Open member ``name`` of ``zf`` (an FMU in an SSP) as a zip of its own, its directory
    checked as :func:`open_archive` does, without unpacking it to a file: a stored member is
    read in place in the outer file, a compressed one is decompressed into memory (within the
    limits; ``read_member``, which checks its CRC). A stored member's own CRC is not checked,
    which would mean reading all of it: each member unpacked from it has its CRC checked, and
    what is not unpacked is not read."""
    try:
        info = zf.getinfo(name)
    except KeyError:
        raise ArchiveError(f"{where} has no member {name}") from None
    label = f"{what} {name} in {where}"
    source: io.IOBase
    if info.compress_type == zipfile.ZIP_STORED and isinstance(zf.filename, str) and not info.flag_bits & 1:
        with open(zf.filename, "rb") as f:  # the local header's own name and extra lengths
            f.seek(info.header_offset)
            header = f.read(30)
        if len(header) < 30 or header[:4] != b"PK\x03\x04":
            raise ArchiveError(f"{where}: member {name} is damaged (no local header)")
        n_name, n_extra = struct.unpack("<HH", header[26:30])
        source = io.BufferedReader(_Window(Path(zf.filename), info.header_offset + 30 + n_name + n_extra,
                                           info.file_size))
    else:
        source = io.BytesIO(read_member(zf, name, where))
    try:
        inner = zipfile.ZipFile(source)
    except (zipfile.BadZipFile, zlib.error, OSError, ValueError, EOFError) as err:
        source.close()
        raise ArchiveError(f"{label} is not a readable zip archive ({err})") from None
    try:
        check_directory(inner, label)
    except BaseException:
        inner.close()
        source.close()
        raise
    return _closing(inner, source)


def _closing(inner: zipfile.ZipFile, source: io.IOBase) -> zipfile.ZipFile:
    close = inner.close

    def close_both() -> None:
        close()
        source.close()

    inner.close = close_both  # type: ignore[method-assign]
    return inner


FIXED_ZIP_TIME = (1980, 1, 1, 0, 0, 0)
"""The one timestamp of every zip entry the build writes (the earliest a zip can hold)."""


def write_zip(target: Path, entries: dict[str, bytes], stored: tuple[str, ...] = ()) -> None:
    """A zip with sorted entries and fixed timestamps (reproducible bytes), written atomically.
    Entries whose names end with one of ``stored`` are stored, not deflated."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zout:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=FIXED_ZIP_TIME)
            store = bool(stored) and name.endswith(stored)
            info.compress_type = zipfile.ZIP_STORED if store else zipfile.ZIP_DEFLATED
            binary = name.endswith((".so", ".dll", ".dylib")) or ".so." in name.rpartition("/")[2]
            info.external_attr = (0o755 if binary else 0o644) << 16
            zout.writestr(info, entries[name])
    tmp = target.with_suffix(target.suffix + ".tmp")
    tmp.write_bytes(buf.getvalue())
    tmp.replace(target)
