"""Writing files so that a reader never sees half of one, or half of a set.

:func:`atomic_write` writes under a unique temporary name in the target's
folder and renames into place only when the writer finished without an
exception; otherwise the temporary file is removed and the previous file, if
any, is untouched.  Temporary names are unique per call, so two writers of
the same target never share a temporary file.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import IO, Iterator

from .errors import InputError
from .interrupts import blocked

__all__ = ["atomic_write", "atomic_copy", "write_text", "temp_path", "StagedFiles", "check_folder", "check_file_target",
           "FolderLock", "claim_folder", "write_owner", "read_owner", "OWNER_FILE", "TEMP_SUFFIX",
           "output_file_problems", "output_folder_problems", "build_folders", "is_marked_png", "PNG_MARK"]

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
    try:
        fd, tmp = mkstemp_beside(path)
    except OSError as exc:  # the message names the file asked for, not the temporary one
        raise _naming(exc, path) from None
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
        try:
            os.replace(tmp, path)
        except OSError as exc:
            raise _naming(exc, path) from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _naming(exc: OSError, target: Path) -> OSError:
    """``exc`` naming ``target``, the file a caller asked for (an error of its
    temporary ``.part`` file means nothing to a user)."""
    if exc.filename is not None and TEMP_SUFFIX not in str(exc.filename) and exc.filename2 is None:
        return exc
    return type(exc)(exc.errno, exc.strerror or str(exc), str(target))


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
    try:
        fd, tmp = mkstemp_beside(target)
    except OSError as exc:
        raise _naming(exc, target) from None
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
                try:
                    os.replace(tmp, target)
                except OSError as exc:
                    raise _naming(exc, target) from None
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
MAX_OWNER_BYTES = 1 << 20  # an owner file is a few hundred bytes
FORCE_HINT = "choose another --out, or give --force to take it"


def _ours_only(folder: Path) -> bool:
    """True when ``folder`` holds nothing, or only this tool's lock and
    temporary files (a writer that died leaves those)."""
    for entry in folder.iterdir():
        if entry.name == FolderLock.NAME or (entry.name.startswith(".") and entry.name.endswith(TEMP_SUFFIX)):
            continue
        return False
    return True


def read_owner(folder) -> "dict | None":
    """The owner record of ``folder`` (its :data:`OWNER_FILE`), None when it
    has none; :class:`~heli_cosim.errors.InputError` when it is unreadable."""
    path = Path(folder) / OWNER_FILE
    if not path.is_file():
        return None
    try:
        if path.stat().st_size > MAX_OWNER_BYTES:
            raise ValueError("too large")
        theirs = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(theirs, dict):
            raise ValueError("not a table")
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError([f"{path}: unreadable ({type(exc).__name__}); this folder's owner is unknown: "
                          "choose another --out, or remove the file to claim the folder"]) from None
    return theirs


def _differences(theirs: dict, mine: dict) -> str:
    """What differs between two experiments' parts (``{"ranges": ..., "seed": ...}``), named."""
    if not isinstance(theirs, dict) or not mine:
        return ""
    keys = [k for k in mine if theirs.get(k) != mine[k]] + [k for k in theirs if k not in mine]
    return ", ".join(dict.fromkeys(keys))


def claim_folder(folder, kind: str, name: str, fingerprint: str = "", write: bool = True, *,
                 parts: "dict | None" = None, force: bool = False, adopt=None) -> None:
    """Make ``folder`` the output of one ``kind`` of command (``run``,
    ``sweep``, ``tune``) named ``name`` and, for a study, of one experiment
    (its ``fingerprint``; ``parts`` a short description of what makes it, so
    that a refusal can say what changed), recorded in the folder's
    :data:`OWNER_FILE`.

    The one rule of every command that writes a folder: a folder is taken
    when it is missing or empty, or when it carries this tool's owner file for
    the same kind of work, the same name and the same experiment.  A folder
    of another kind, name or experiment is refused with
    :class:`~heli_cosim.errors.InputError` and left untouched (a second sweep
    into an old sweep's folder would merge two experiments in one table; a
    renamed study would become a second study in the same journal).  A folder
    that holds other files and no owner file is refused unless ``force``, or
    unless ``adopt(folder)`` says it is this command's output from before
    folders had owners.  With ``write`` False the folder is only checked (a
    run folder is claimed, :func:`write_owner`, when its first set of files is
    in place).  Call it holding the folder's :class:`FolderLock`.
    """
    folder = Path(folder)
    theirs = read_owner(folder) if folder.is_dir() else None
    if theirs is None:
        if folder.is_dir() and not _ours_only(folder) and not force and not (adopt is not None and adopt(folder)):
            raise InputError([f"--out {folder}: holds files that heli-cosim did not write (no {OWNER_FILE}); "
                              f"{FORCE_HINT}"])
        if write:
            write_owner(folder, kind, name, fingerprint, parts)
        return
    if theirs.get("kind") != kind:
        raise InputError([f"{folder}: holds the output of heli-cosim {theirs.get('kind')!s} "
                          f"{theirs.get('name')!r}, not of a {kind}; choose another --out"])
    if theirs.get("name") != name and kind == "run":
        raise InputError([f"{folder}: holds another run, of the scenario {theirs.get('name')!r}, not {name!r}; "
                          "choose another --out"])
    if theirs.get("name") != name:
        raise InputError([f"{folder}: holds another {kind}, {theirs.get('name')!r}, not {name!r} (a renamed {kind} "
                          f"is another {kind}); choose another --out, or give it its old name to resume it"])
    if kind != "run" and theirs.get("fingerprint") != fingerprint:
        changed = _differences(theirs.get("parts"), parts or {})
        what = f"of the name {name!r}: its {changed} changed" if changed else f"({name!r}, a different experiment)"
        raise InputError([f"{folder}: holds another {kind} {what}; resume it with its own file, or choose another "
                          "--out (or remove the folder to start afresh)"])
    if write and parts and theirs.get("parts") != parts:  # an owner file from before parts were recorded
        write_owner(folder, kind, name, fingerprint, parts)


def write_owner(folder, kind: str, name: str, fingerprint: str = "", parts: "dict | None" = None) -> None:
    """Record ``folder``'s owner (see :func:`claim_folder`)."""
    mine = {"kind": kind, "name": name, "fingerprint": fingerprint}
    if parts:
        mine["parts"] = parts
    write_text(Path(folder) / OWNER_FILE, json.dumps(mine, indent=2) + "\n")


def _resolved(path) -> Path:
    try:
        return Path(path).resolve()
    except (OSError, RuntimeError):
        return Path(os.path.abspath(path))


def _inside(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def build_folders(fmu_paths) -> list:
    """The build folders behind FMU paths (``BUILD`` for ``BUILD/X.fmu`` and
    ``BUILD/fmi3/X.fmu``), resolved."""
    out = set()
    for p in (fmu_paths.values() if hasattr(fmu_paths, "values") else fmu_paths):
        parent = _resolved(p).parent
        out.add(parent.parent if parent.name == "fmi3" else parent)
    return sorted(out)


def output_folder_problems(path, what: str, build_dirs=(), inputs=(), writes=()) -> list:
    """Problems that keep the folder ``path`` from being a command's output,
    whatever ``--force`` says: a build folder or a folder inside one (the
    FMUs and their sources of truth for every later run), or a folder where
    one of the command's ``inputs`` has the name of a file it ``writes``
    (a ``.png`` name: any figure)."""
    target = _resolved(path)
    for build in build_dirs:
        build = _resolved(build)
        if _inside(target, build):
            return [f"{what} {path}: is {'the' if target == build else 'inside the'} build folder {build}; "
                    "choose another --out"]
    for given in inputs:
        if given is None:
            continue
        source = _resolved(given)
        if source.parent == target and (source.name in writes or source.suffix.lower() == ".png"):
            return [f"{what} {path}: holds {source.name}, one of this command's inputs, which it would "
                    "overwrite; choose another --out"]
    return []


def is_marked_png(path) -> bool:
    """True for a PNG that heli-cosim's figures wrote (:data:`PNG_MARK` in its text chunks)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(1 << 16)
    except OSError:
        return False
    return head.startswith(b"\x89PNG\r\n\x1a\n") and PNG_MARK.encode() in head


PNG_MARK = "heli-cosim"  # the Software text of every figure this tool writes


def output_file_problems(path, what: str, *, inputs=(), build_dirs=(), ours=None, force: bool = False) -> list:
    """The one rule of every command that writes a file (``plot --out``,
    ``compare --out``, ``export-ssp --out``): problems that keep ``path`` from
    being its output; an empty list when it may be written.

    * never one of the command's ``inputs`` (whatever ``force`` says);
    * never a file of a build folder other than this command's own kind
      (``ours``), so never a built FMU;
    * an existing file only when ``ours(path)`` says this tool wrote it (a
      figure, a package), or with ``force``;
    * a file whose folder can be written (:func:`check_file_target`)."""
    target = _resolved(path)
    for given in inputs:
        if given is not None and _resolved(given) == target:
            return [f"{what} {path}: is one of this command's inputs ({given}); choose another --out"]
    problems = check_file_target(path, what)
    if problems:
        return problems
    for build in build_dirs:
        build = _resolved(build)
        if _inside(target, build) and (target.suffix == ".fmu" or (target.exists() and not (ours and ours(target)))):
            return [f"{what} {path}: is {'a built FMU' if target.suffix == '.fmu' else 'a file of the build folder'} "
                    f"({build}); choose another --out"]
    if target.exists() and not force and not (ours and ours(target)):
        return [f"{what} {path}: exists and was not written by this command; {FORCE_HINT.replace('take', 'replace')}"]
    return []
