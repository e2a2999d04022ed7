"""Hostile FMU archives for the tests, written byte by byte.

zipfile cannot write one compressed stream under several names, so a zip
bomb of 1 GiB would take seconds of deflate; here the stream of one block of
zeros is computed once and reused by every bomb member.
"""

import struct
import zipfile
import zlib
from pathlib import Path
from typing import Iterable, Tuple

Entry = Tuple[str, int, bytes, int, int]  # name, method (0 stored, 8 deflate), raw data, crc32, size


def write_zip(target: Path, entries: Iterable[Entry]) -> Path:
    """A zip archive of ``entries`` (no zip64: every size below 4 GiB)."""
    entries = list(entries)
    with open(target, "wb") as fh:
        central = []
        for name, method, data, crc, size in entries:
            offset, raw = fh.tell(), name.encode()
            fh.write(struct.pack("<4s5H3L2H", b"PK\x03\x04", 20, 0, method, 0, 0x21, crc, len(data), size,
                                 len(raw), 0) + raw)
            fh.write(data)
            central.append(struct.pack("<4s6H3L5H2L", b"PK\x01\x02", 20, 20, 0, method, 0, 0x21, crc, len(data),
                                       size, len(raw), 0, 0, 0, 0, 0, offset) + raw)
        start = fh.tell()
        fh.write(b"".join(central))
        fh.write(struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, len(entries), len(entries), fh.tell() - start,
                             start, 0))
    return Path(target)


def members_of(fmu: Path):
    """The members of ``fmu`` as stored entries."""
    with zipfile.ZipFile(fmu) as zf:
        for info in zf.infolist():
            data = zf.read(info)
            yield info.filename, 0, data, zlib.crc32(data), len(data)


def zip_bomb(target: Path, base_fmu: Path, members: int, block: int = 64 << 20) -> Path:
    """``base_fmu`` plus ``members`` members of ``block`` zero bytes each
    (17 of 64 MiB: 1.06 GiB uncompressed in a 1.2 MB file)."""
    comp = zlib.compressobj(6, zlib.DEFLATED, -15)
    zeros = bytes(block)
    packed = comp.compress(zeros) + comp.flush()
    crc = zlib.crc32(zeros)
    bomb = [(f"resources/zeros_{i}.bin", 8, packed, crc, block) for i in range(members)]
    return write_zip(target, [*members_of(base_fmu), *bomb])


def with_member(target: Path, base_fmu: Path, name: str, data: bytes = b"x") -> Path:
    """``base_fmu`` plus one stored member called ``name`` (e.g. ``../escape.txt``)."""
    return write_zip(target, [*members_of(base_fmu), (name, 0, data, zlib.crc32(data), len(data))])
