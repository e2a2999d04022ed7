"""Writing files so that a reader never sees half of one.

:func:`atomic_write` writes under a unique temporary name in the target's
folder and renames into place only when the writer finished without an
exception; otherwise the temporary file is removed and the previous file, if
any, is untouched.  Temporary names are unique per call, so two writers of
the same target never share a temporary file.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import IO, Iterator

__all__ = ["atomic_write", "atomic_copy", "write_text", "TEMP_SUFFIX"]

TEMP_SUFFIX = ".part"


@contextlib.contextmanager
def atomic_write(path, mode: str = "w", newline: str | None = "") -> Iterator[IO]:
    """Open a unique temporary file next to ``path`` for writing; on a clean
    exit rename it to ``path``, on an exception delete it.

    ``mode`` is ``"w"`` (text, UTF-8) or ``"wb"``.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMP_SUFFIX, dir=path.parent)
    try:
        if "b" in mode:
            fh = os.fdopen(fd, mode)
        else:
            fh = os.fdopen(fd, mode, encoding="utf-8", newline=newline)
        with fh:
            yield fh
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    with atomic_write(path) as fh:
        fh.write(text)
    return Path(path)


def atomic_copy(source, target) -> Path:
    """Copy the file ``source`` to ``target`` atomically; returns the target."""
    with open(source, "rb") as src, atomic_write(target, "wb") as dst:
        shutil.copyfileobj(src, dst)
    return Path(target)
