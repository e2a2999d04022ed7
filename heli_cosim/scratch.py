"""Private temporary folders that every tool we drive can spell, and that
nothing leaves behind.

Why the spelling matters: pythonfmu 0.7's export library turns the
``fmuResourceLocation`` URI into a path by decoding ``%20`` only.  fmpy
passes a correct URI (``Path.as_uri()``, every byte outside ``A-Za-z0-9_.-~/``
percent-encoded), so an extraction folder with ``é``, ``'``, ``"``, ``%``,
``#``, ``?`` (or ``+``, ``@``, ``,`` ...) in its path reaches the library as a
path that does not exist; it then reads an empty module name, finds no class,
and calls ``PyObject_Call(NULL, ...)``: the host dies by SIGSEGV.  CMake, for
its part, cannot build in a folder with ``"`` or ``#``.  So every temporary
folder here lives under a root whose path has only ASCII letters, digits,
space and ``_-./``: ``$TMPDIR`` when it is such a path, otherwise the first
such of ``/tmp``, ``/var/tmp``, ``/usr/tmp`` and the user's cache folder.

Why nothing is left: each process gets one folder under that root,
``heli-cosim-<pid>-XXXXXXXX`` (mode 0700), created on first need and held
under an ``flock`` while it exists.  Every private folder (an FMU's
extraction, a build's work folder, dask's scratch space) is made inside it;
the process folder is removed when its last private folder is removed and
at process exit (``atexit``; the CLI, which ends with ``os._exit``, calls
:func:`remove_process_folder` itself).  A process that is killed cannot clean
up, so a process creating its folder, and every process at its end, removes
the process folders whose lock is free: their owner is dead (a lock dies
with its process, by whatever signal, in whatever pid namespace).

This module must not import the rest of the package beyond ``errors``.
"""

from __future__ import annotations

import atexit
import contextlib
import errno
import os
import re
import shutil
import tempfile
import threading
import time
from pathlib import Path
from typing import Iterator, List, Optional, Tuple

from .errors import InputError

__all__ = ["safe_path", "temp_root_candidates", "safe_temp_root", "process_folder", "private_folder",
           "remove", "temporary_folder", "remove_process_folder", "PROCESS_PREFIX"]

PROCESS_PREFIX = "heli-cosim-"
_INIT_PREFIX = ".heli-cosim-init-"  # a process folder before it is locked: never swept while young
_INIT_GRACE = 600.0  # [s] age after which an unlocked, never-renamed folder counts as abandoned

if os.name == "nt":  # a drive, then the same characters with either separator
    _SAFE = re.compile(r"(?:[A-Za-z]:)?[A-Za-z0-9 _.\\/-]*")
else:
    _SAFE = re.compile(r"[A-Za-z0-9 _./-]*")

_HINT = "set TMPDIR to a writable folder whose path has only ASCII letters, digits, spaces and _-./"


def safe_path(path) -> bool:
    """True when ``path`` (as given, made absolute) has only characters that
    pythonfmu's URI decoding and CMake both survive."""
    return bool(_SAFE.fullmatch(os.path.abspath(str(path))))


def _odd_characters(path) -> str:
    drive = ":" if os.name == "nt" else ""  # the drive's colon is fine there
    odd = sorted({c for c in os.path.abspath(str(path)) if not _SAFE.fullmatch(c) and c not in drive})
    return " ".join(repr(c) for c in odd)


def _cache_root() -> Path:
    if os.name == "nt":
        base = os.environ.get("LOCALAPPDATA") or str(Path.home() / "AppData" / "Local")
    else:
        base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "heli-cosim" / "tmp"


def temp_root_candidates() -> List[Tuple[str, Path, bool]]:
    """``(where it comes from, folder, create it)`` in order of preference."""
    out: List[Tuple[str, Path, bool]] = []
    for name in ("TMPDIR", "TEMP", "TMP"):
        if os.environ.get(name):
            out.append((f"{name}={os.environ[name]}", Path(os.environ[name]), False))
    if os.name != "nt":
        out += [(p, Path(p), False) for p in ("/tmp", "/var/tmp", "/usr/tmp")]
    try:
        cache = _cache_root()
        out.append((f"the user's cache folder {cache}", cache, True))
    except RuntimeError:  # no home folder
        pass
    return out


def safe_temp_root() -> Path:
    """The first candidate folder that is safely spelt and writable;
    :class:`~heli_cosim.errors.InputError` (exit 2) naming every candidate,
    why it is not usable, and what to set when none is."""
    reasons = []
    for where, folder, create in temp_root_candidates():
        folder = Path(os.path.abspath(folder))
        if not safe_path(folder):
            reasons.append(f"{where}: {_odd_characters(folder)} in the path")
            continue
        try:
            if create:
                folder.mkdir(parents=True, exist_ok=True)
            if not folder.is_dir():
                reasons.append(f"{where}: not a folder")
                continue
            if not os.access(folder, os.W_OK | os.X_OK):
                reasons.append(f"{where}: not writable")
                continue
        except OSError as exc:
            reasons.append(f"{where}: {exc.strerror or exc}")
            continue
        return folder
    raise InputError([f"no usable temporary folder ({'; '.join(reasons)}): pythonfmu FMUs crash when extracted "
                      f"under a path with other characters; {_HINT}"])


# -- the process folder --------------------------------------------------------
class _State:
    def __init__(self):
        self.lock = threading.Lock()
        self.reset()

    def reset(self):
        self.pid = os.getpid()
        self.folder: Optional[Path] = None
        self.fd: Optional[int] = None
        self.users = 0
        self.last_root: Optional[Path] = None  # where this process's folders were made


_STATE = _State()


def _after_fork_in_child():
    # The child must not remove (or keep using) its parent's folder; the
    # inherited descriptor shares the parent's lock, so it is dropped too.
    fd = _STATE.fd
    _STATE.lock = threading.Lock()
    _STATE.reset()
    if fd is not None:
        with contextlib.suppress(OSError):
            os.close(fd)


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)


def _try_lock(fd: int) -> Optional[bool]:
    """True: locked now; False: someone holds it; None: cannot lock here."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no flock, no sweep
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except OSError as exc:
        return False if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES) else None


def _sweep_stale(root: Path) -> None:
    """Remove the process folders under ``root`` whose owner is dead (their
    lock is free), and abandoned half-made ones."""
    try:
        entries = list(os.scandir(root))
    except OSError:
        return
    uid = os.getuid() if hasattr(os, "getuid") else None
    now = time.time()
    for entry in entries:
        half_made = entry.name.startswith(_INIT_PREFIX)
        if not half_made and not entry.name.startswith(PROCESS_PREFIX):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
            if not entry.is_dir(follow_symlinks=False) or (uid is not None and st.st_uid != uid):
                continue
            if half_made and now - st.st_mtime < _INIT_GRACE:
                continue
            fd = os.open(entry.path, os.O_RDONLY)
        except OSError:
            continue
        try:
            if _try_lock(fd):
                shutil.rmtree(entry.path, ignore_errors=True)
        finally:
            os.close(fd)


def _new_process_folder() -> Tuple[Path, Optional[int]]:
    root = safe_temp_root()
    _sweep_stale(root)
    # Made under a name the sweep leaves alone, locked, then renamed: a sweep
    # in another process can never see it unlocked under its final name.
    init = Path(tempfile.mkdtemp(prefix=_INIT_PREFIX, dir=root))
    try:
        fd = os.open(init, os.O_RDONLY)
    except OSError:
        shutil.rmtree(init, ignore_errors=True)
        raise
    if not _try_lock(fd):
        os.close(fd)
        fd = None
    final = root / f"{PROCESS_PREFIX}{os.getpid()}-{init.name[len(_INIT_PREFIX):]}"
    try:
        os.rename(init, final)
    except OSError:
        if fd is not None:
            os.close(fd)
        shutil.rmtree(init, ignore_errors=True)
        raise
    return final, fd


def process_folder() -> Path:
    """This process's folder (created, and stale ones swept, on first call)."""
    with _STATE.lock:
        return _process_folder_locked()


def _process_folder_locked() -> Path:
    if _STATE.pid != os.getpid():  # pragma: no cover - forked without the at-fork hook
        _STATE.reset()
    if _STATE.folder is None or not _STATE.folder.is_dir():
        _STATE.folder, _STATE.fd = _new_process_folder()
        _STATE.users = 0
        _STATE.last_root = _STATE.folder.parent
    return _STATE.folder


def private_folder(prefix: str) -> Path:
    """A new folder (mode 0700) inside this process's folder; give it back
    with :func:`remove`."""
    with _STATE.lock:
        parent = _process_folder_locked()
        folder = Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
        _STATE.users += 1
        return folder


def remove(folder) -> None:
    """Delete a folder made by :func:`private_folder`; the process folder
    goes with its last one."""
    shutil.rmtree(folder, ignore_errors=True)
    with _STATE.lock:
        if _STATE.folder is not None and Path(folder).parent == _STATE.folder and _STATE.pid == os.getpid():
            _STATE.users -= 1
            if _STATE.users <= 0:
                _drop_locked()


@contextlib.contextmanager
def temporary_folder(prefix: str) -> Iterator[Path]:
    """:func:`private_folder` as a context manager."""
    folder = private_folder(prefix)
    try:
        yield folder
    finally:
        remove(folder)


def _drop_locked() -> None:
    folder, fd = _STATE.folder, _STATE.fd
    _STATE.folder, _STATE.fd, _STATE.users = None, None, 0
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)
    if fd is not None:
        with contextlib.suppress(OSError):
            os.close(fd)


def remove_process_folder() -> None:
    """Delete this process's folder and everything in it (at process end:
    FMU binaries still loaded may be unlinked on POSIX), then the folders of
    dead processes beside it (a sweep's workers that were killed)."""
    if _STATE.pid != os.getpid():
        return
    # At exit another thread may hold the lock for ever: wait a little only.
    locked = _STATE.lock.acquire(timeout=1.0)
    try:
        root = _STATE.folder.parent if _STATE.folder is not None else _STATE.last_root
        _drop_locked()
        if root is not None:
            _sweep_stale(root)
    finally:
        if locked:
            _STATE.lock.release()


atexit.register(remove_process_folder)
