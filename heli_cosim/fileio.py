"""Writing files so that a reader never sees half of one, or half of a set.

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

from .errors import InputError
from .interrupts import blocked

__all__ = ["atomic_write", "atomic_copy", "write_text", "temp_path", "StagedFiles", "check_folder", "check_file_target",
           "FolderLock", "claim_folder", "OWNER_FILE", "TEMP_SUFFIX"]

TEMP_SUFFIX = ".part"


def mkstemp_beside(target: Path):
    """A new temporary file next to ``target``: ``.NAME.PID.XXXXXXXX.part`` (the
    writer's process id in the name, so that the next owner of the folder can
    tell the leftovers of a writer that died from the files of one that runs:
    :meth:`FolderLock.acquire` removes the former); (fd, path)."""
    return tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}.", suffix=TEMP_SUFFIX, dir=target.parent)


def remove_dead_writers_files(folder: Path) -> int:
    """Remove the temporary files in ``folder`` whose writer process no longer
    exists (a run killed by SIGKILL or a power loss); the number removed."""
    removed = 0
    for path in Path(folder).glob(f".*{TEMP_SUFFIX}"):
        parts = path.name.rsplit(".", 3)  # ['.NAME', 'PID', 'XXXXXXXX', 'part']
        if len(parts) != 4 or not parts[1].isdigit():
            continue
        pid = int(parts[1])
        try:
            os.kill(pid, 0)
            continue  # alive (or another user's): not ours to remove
        except ProcessLookupError:
            pass
        except PermissionError:
            continue
        with contextlib.suppress(OSError):
            path.unlink()
            removed += 1
    return removed


@contextlib.contextmanager
def atomic_write(path, mode: str = "w", newline: str | None = "") -> Iterator[IO]:
    """Open a unique temporary file next to ``path`` for writing; on a clean
    exit rename it to ``path``, on an exception delete it.

    ``mode`` is ``"w"`` (text, UTF-8) or ``"wb"``.
    """
    path = Path(path)
    fd, tmp = mkstemp_beside(path)
    try:
        if "b" in mode:
            fh = os.fdopen(fd, mode)
        else:
            fh = os.fdopen(fd, mode, encoding="utf-8", newline=newline)
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())  # on disk before the rename: a power loss leaves the old file or the new one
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


def temp_path(target) -> Path:
    """A new, unique, empty temporary file next to ``target`` (for writers that
    need a path, e.g. matplotlib); the caller renames or removes it."""
    target = Path(target)
    fd, tmp = mkstemp_beside(target)
    os.close(fd)
    return Path(tmp)


class StagedFiles:
    """A set of files that appear together or not at all.

    ``stage(target)`` gives a temporary path next to ``target``; ``commit()``
    renames every staged file into place and removes the ``obsolete`` ones,
    with SIGINT / SIGTERM / SIGHUP held back meanwhile, so that a signal
    cannot leave half of the new set beside half of the old one.
    ``discard()`` (also on an exception inside ``with``) removes the
    temporary files and leaves the previous set untouched.
    """

    def __init__(self):
        self._staged: dict = {}

    def stage(self, target) -> Path:
        target = Path(target)
        tmp = temp_path(target)
        self._staged[target] = tmp
        return tmp

    def adopt(self, target, tmp) -> None:
        """Stage an already written temporary file ``tmp`` for ``target``."""
        self._staged[Path(target)] = Path(tmp)

    def commit(self, obsolete=()) -> None:
        with blocked():
            for target, tmp in self._staged.items():
                os.chmod(tmp, 0o644)
                os.replace(tmp, target)
            for path in obsolete:
                if Path(path) not in self._staged:
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(path)
        self._staged.clear()

    def discard(self) -> None:
        for tmp in self._staged.values():
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        self._staged.clear()

    def __enter__(self) -> "StagedFiles":
        return self

    def __exit__(self, exc_type, *exc) -> bool:
        self.discard()  # after a commit there is nothing left to discard
        return False


def check_folder(path, what: str) -> list:
    """Problems that keep ``path`` from being a folder we can write into; an
    empty list when it is fine.  Nothing is created: the nearest existing
    folder on the path is probed with a temporary file that is removed."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        return [f"{what} {path}: is not a folder"]
    existing = path
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if not existing.is_dir():
        return [f"{what} {path}: {existing} is not a folder"]
    try:
        probe = temp_path(existing / "write-test")
        probe.unlink()
    except OSError as exc:
        return [f"{what} {path}: cannot write there ({exc.strerror or exc})"]
    return []


def check_file_target(path, what: str) -> list:
    """Problems that keep ``path`` from being a file we can write (atomically,
    through its folder); an empty list when it is fine."""
    path = Path(path)
    if path.is_dir():
        return [f"{what} {path}: is a folder; name a file"]
    if path.exists() and not path.is_file():
        return [f"{what} {path}: is not a regular file"]
    return [p.replace(f"{what} {path.parent}", f"{what} {path}") for p in check_folder(path.parent, what)]


class FolderLock:
    """An exclusive lock on a folder (``.heli-cosim.lock`` inside it, ``flock``),
    taken at once or refused with :class:`~heli_cosim.errors.InputError`
    naming the process that holds it.  Taking it removes the temporary files
    that a writer which died left in the folder."""

    NAME = ".heli-cosim.lock"

    def __init__(self, folder):
        self.folder = Path(folder)
        self.path = self.folder / self.NAME
        self._fd = None

    def acquire(self) -> "FolderLock":
        import fcntl
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 64).decode("ascii", "replace").strip() or "unknown"
                os.close(fd)
                raise InputError([f"{self.folder}: in use by another heli-cosim process (pid {holder}); "
                                  "wait for it or choose another --out"]) from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:  # not a lock file that its holder removed meanwhile
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self._fd = fd
        remove_dead_writers_files(self.folder)  # the owner of the folder cleans up after a writer that died
        return self

    def release(self) -> None:
        if self._fd is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.path)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> "FolderLock":
        return self.acquire()

    def __exit__(self, *exc) -> bool:
        self.release()
        return False


OWNER_FILE = ".heli-cosim.json"  # which command's output a folder is, and of which experiment


def claim_folder(folder, kind: str, name: str, fingerprint: str = "", write: bool = True) -> None:
    """Make ``folder`` the output of one ``kind`` of command (``run``,
    ``sweep``, ``tune``) and, for a study, of one experiment (its
    ``fingerprint``), recorded in the folder's :data:`OWNER_FILE`.

    A folder that already belongs to another kind, or to another experiment
    of the same kind, is refused with :class:`~heli_cosim.errors.InputError`
    and left untouched: a second, different sweep into an old sweep's folder
    would otherwise merge two experiments into one table.  A folder that has
    no owner file yet is claimed (with ``write`` False only checked: a run
    folder is claimed when its first set of files is in place).  Call it
    holding the folder's :class:`FolderLock`.
    """
    import json
    folder = Path(folder)
    path = folder / OWNER_FILE
    mine = {"kind": kind, "name": name, "fingerprint": fingerprint}
    if path.is_file():
        try:
            theirs = json.loads(path.read_text(encoding="utf-8"))
            if not isinstance(theirs, dict):
                raise ValueError("not a table")
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise InputError([f"{path}: unreadable ({type(exc).__name__}); this folder's owner is unknown: "
                              "choose another --out, or remove the file to claim the folder"]) from None
        if theirs.get("kind") != kind:
            raise InputError([f"{folder}: holds the output of heli-cosim {theirs.get('kind')!s} "
                              f"{theirs.get('name')!r}, not of a {kind}; choose another --out"])
        if kind != "run" and theirs.get("fingerprint") != fingerprint:
            raise InputError([f"{folder}: holds another {kind} ({theirs.get('name')!r}, a different experiment "
                              f"than {name!r}); choose another --out, or remove the folder to start afresh"])
        return
    if write:
        write_text(path, json.dumps(mine, indent=2) + "\n")
