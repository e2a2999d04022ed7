"""Loading FMUs with fmpy: extraction, the interface by name, typed setters.

An :class:`FmuFile` is extracted once and can create any number of
:class:`FmuInstance` objects.  Value references are always looked up by name
from the model description.  FMI failures become :class:`CosimError` with the
messages the FMU logged, raised in one place (:meth:`FmuInstance.call`).
"""

from __future__ import annotations

import errno
import functools
import itertools
import re
import shutil
import zipfile
from ctypes import byref
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, NamedTuple, Optional, Sequence

import fmpy
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE

from .errors import CosimError, FmuLoadError

__all__ = ["FmuFile", "FmuInstance", "Variable", "FastCalls"]


class FastCalls(NamedTuple):
    """The three FMI functions of a master's hot loop, bound to one instance,
    with one signature whatever the FMI version.  Each returns the FMI status
    (0 OK, 1 warning, > 1 a failure the caller raises on); ``names`` are the
    FMI functions behind them, for that message.

    * ``set_reals(vrs, n, values)``: set ``n`` Real / Float64 inputs from ctypes arrays;
    * ``do_step(t, h, no_set_prior)``: one communication step from ``t`` [s] over ``h`` [s];
    * ``get_reals(vrs, n, values)``: read ``n`` Real / Float64 outputs into a ctypes array.
    """

    set_reals: Callable[..., int]
    do_step: Callable[..., int]
    get_reals: Callable[..., int]
    names: tuple


@dataclass(frozen=True)
class Variable:
    """One model variable as the model description declares it."""

    name: str
    valueReference: int
    type: str  # "Real", "Integer", "Boolean", "String"
    causality: str
    variability: str
    start: Any
    unit: Optional[str]
    min: Optional[float]
    max: Optional[float]
    description: str


_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,199}")


def _number(text) -> Optional[float]:
    return None if text is None else float(text)


MAX_UNCOMPRESSED = 1 << 30  # [bytes] an FMU expanding to more is refused (zip bomb)
MAX_MEMBERS = 100_000
MAX_MODEL_DESCRIPTION = 256 << 20  # [bytes] parsed in memory
# OSErrors while extracting that come from the archive's names, not from the
# system: a member that is a file and a folder at once, a name too long.
_ARCHIVE_ERRNOS = {errno.ENOTDIR, errno.EEXIST, errno.EISDIR, errno.ENAMETOOLONG, errno.EINVAL,
                   getattr(errno, "EILSEQ", errno.EINVAL)}


def _format_size(n: int) -> str:
    return f"{n / (1 << 30):.2f} GiB" if n >= 1 << 30 else f"{n / (1 << 20):.1f} MiB"


def _check_archive(path: Path) -> set:
    """The member names of the FMU at ``path``, after checking the zip
    directory (no member is read): every member stays inside the folder it
    is extracted to, and the whole expands to at most MAX_UNCOMPRESSED bytes.
    zipfile never yields more than a member's declared size, so the declared
    sizes bound what extraction writes."""
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
    except OSError as exc:
        raise FmuLoadError(f"{path}: cannot read the FMU ({exc.strerror or exc})") from exc
    except (zipfile.BadZipFile, zipfile.LargeZipFile, ValueError, EOFError) as exc:
        raise FmuLoadError(f"{path}: not a readable FMU (not a zip archive: {exc})") from exc
    if len(infos) > MAX_MEMBERS:
        raise FmuLoadError(f"{path}: {len(infos)} members, more than the {MAX_MEMBERS} an FMU may have here")
    total = 0
    for info in infos:
        name = info.filename
        parts = name.rstrip("/").split("/")
        if (not name or name.startswith("/") or "\\" in name or ":" in name or "\0" in name
                or any(p in ("", ".", "..") for p in parts)):
            raise FmuLoadError(f"{path}: member {name!r} would be written outside the FMU's folder "
                               "(absolute, a drive, a backslash or a '..' component)")
        total += info.file_size
        if name == "modelDescription.xml" and info.file_size > MAX_MODEL_DESCRIPTION:
            raise FmuLoadError(f"{path}: modelDescription.xml is {_format_size(info.file_size)}, more than "
                               f"the {_format_size(MAX_MODEL_DESCRIPTION)} read here")
    if total > MAX_UNCOMPRESSED:
        raise FmuLoadError(f"{path}: expands to {_format_size(total)}, more than the "
                           f"{_format_size(MAX_UNCOMPRESSED)} an FMU may take here (a zip bomb?)")
    return {info.filename for info in infos}


class FmuFile:
    """An FMU on disk, extracted once, when first instantiated, into a private
    temporary folder (see :mod:`heli_cosim.scratch` for where and why).

    Parameters
    ----------
    path : path to the ``.fmu`` file.
    model_name : optional expected ``modelIdentifier``; a mismatch is an
        :class:`FmuLoadError` naming the file.
    """

    def __init__(self, path, model_name: Optional[str] = None):
        self.path = Path(path)
        if not self.path.is_file():
            raise FmuLoadError(f"{self.path}: no such FMU file (run 'heli-cosim build')")
        # Only the archive's directory and modelDescription.xml are read here:
        # 'info' needs no more, and a zip bomb is refused before a byte of it is written.
        self._members = _check_archive(self.path)
        try:
            self.model_description = read_model_description(str(self.path))
        except Exception as exc:  # a missing or invalid modelDescription, ...
            raise FmuLoadError(f"{self.path}: not a readable FMU ({exc})") from exc
        md = self.model_description
        if md.coSimulation is None:
            raise FmuLoadError(f"{self.path}: not a Co-Simulation FMU")
        self.model_identifier = md.coSimulation.modelIdentifier
        if not _IDENTIFIER.fullmatch(self.model_identifier or ""):
            raise FmuLoadError(f"{self.path}: modelIdentifier {self.model_identifier!r} is not a C identifier "
                               "(FMI 2.0 requires one)")
        if model_name is not None and self.model_identifier != model_name:
            raise FmuLoadError(f"{self.path}: model identifier is {self.model_identifier!r}, "
                               f"expected {model_name!r}")
        self.variables: Dict[str, Variable] = {}
        for v in md.modelVariables:
            self.variables[v.name] = Variable(
                name=v.name, valueReference=v.valueReference, type=v.type, causality=v.causality,
                variability=v.variability, start=v.start, unit=v.unit or (v.declaredType.unit if v.declaredType else None),
                min=_number(v.min), max=_number(v.max), description=v.description or "")
        binary = f"binaries/{fmpy.platform}/{self.model_identifier}{fmpy.sharedLibraryExtension}"
        if binary not in self._members:
            raise FmuLoadError(f"{self.path}: no binary for this platform ({fmpy.platform}); "
                               "rebuild it with 'heli-cosim build'")
        self._tmp: Optional[Path] = None
        self._unzip_dir: Optional[str] = None

    @property
    def unzip_dir(self) -> str:
        """The folder the FMU is extracted into, extracted on first use (an
        instance needs it; reading the interface does not)."""
        if self._unzip_dir is None:
            self._extract()
        return self._unzip_dir

    def _extract(self) -> None:
        """Extract every member into a new private folder whose path pythonfmu
        can decode (see :mod:`heli_cosim.scratch`).  A member that cannot be
        written for the system's reasons (full disk, file-size limit, quota,
        read-only) is a write failure, an ``OSError``; anything else wrong with
        the archive is an :class:`FmuLoadError` naming the file."""
        from . import scratch
        folder = scratch.private_folder(f"{self.model_identifier}_")
        member = target = None
        try:
            with zipfile.ZipFile(self.path) as zf:
                for info in zf.infolist():
                    member = info.filename
                    target = folder.joinpath(*member.rstrip("/").split("/"))
                    if info.is_dir():
                        target.mkdir(parents=True, exist_ok=True)
                        continue
                    target.parent.mkdir(parents=True, exist_ok=True)
                    with zf.open(info) as src, open(target, "wb") as dst:
                        shutil.copyfileobj(src, dst, 1 << 20)
        except OSError as exc:
            scratch.remove(folder)
            if exc.errno in _ARCHIVE_ERRNOS:
                raise FmuLoadError(f"{self.path}: cannot extract member {member!r} ({exc.strerror})") from exc
            raise OSError(exc.errno, f"{exc.strerror or exc} while extracting {self.path}",
                          exc.filename or (str(target) if target else None)) from exc
        except Exception as exc:  # a corrupt member: bad CRC, bad deflate stream, truncated file
            scratch.remove(folder)
            raise FmuLoadError(f"{self.path}: cannot extract member {member!r} ({exc})") from exc
        self._tmp, self._unzip_dir = folder, str(folder)

    def require(self, names: Sequence[str]) -> None:
        """:class:`FmuLoadError` naming the file and every variable of ``names`` it lacks."""
        missing = [n for n in names if n not in self.variables]
        if missing:
            raise FmuLoadError(f"{self.path}: not a {self.model_identifier} FMU of this interface: "
                               f"no variable {', '.join(missing)}")

    def names(self, causality: str) -> List[str]:
        """Names of the variables with the given causality, in declaration order."""
        return [v.name for v in self.variables.values() if v.causality == causality]

    def vr(self, names: Sequence[str]) -> List[int]:
        """Value references of ``names`` (``KeyError`` naming the unknown one)."""
        out = []
        for n in names:
            if n not in self.variables:
                raise KeyError(f"{self.model_identifier} has no variable {n!r}")
            out.append(self.variables[n].valueReference)
        return out

    def instantiate(self, instance_name: Optional[str] = None, logging_on: bool = True) -> "FmuInstance":
        """A new instance.  Logging is on by default: pythonfmu passes an FMU's
        messages (errors included) to the logger only when it is."""
        return FmuInstance(self, instance_name or self.model_identifier, logging_on)

    def close(self) -> None:
        """Delete the extracted files (instances must be freed first)."""
        if self._tmp:
            from . import scratch
            scratch.remove(self._tmp)
            self._tmp, self._unzip_dir = None, None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class FmuInstance:
    """One instantiated Co-Simulation slave.

    ``fmu`` is the raw :class:`fmpy.fmi2.FMU2Slave`; the master uses its
    ``fmi2*`` methods directly with preallocated ctypes arrays on the hot
    path.  ``messages`` collects every message the FMU logs, as
    ``(status, text)``.
    """

    def __init__(self, file: FmuFile, instance_name: str, logging_on: bool):
        self.file = file
        self.name = instance_name
        self.messages: List[tuple] = []
        self.fmu = FMU2Slave(guid=file.model_description.guid, unzipDirectory=file.unzip_dir,
                             modelIdentifier=file.model_identifier, instanceName=instance_name)
        self._env = next(_ENV_IDS)
        _MESSAGES[self._env] = self.messages
        self._callbacks = _callbacks(self._env)
        self._freed = False
        self.call("instantiate", callbacks=self._callbacks, loggingOn=logging_on)

    def last_messages(self, n: int = 3) -> str:
        return " | ".join(text for _, text in self.messages[-n:])

    def call(self, method: str, *args, time: Optional[float] = None, **kwargs):
        """Call an FMU2Slave method; an FMI failure becomes a CosimError."""
        try:
            return getattr(self.fmu, method)(*args, **kwargs)
        except FMICallException as exc:
            raise self.error(exc, time) from None
        except Exception as exc:
            if method == "instantiate":
                raise CosimError(f"{self.name}: instantiation failed ({exc}): {self.last_messages()}") from None
            raise

    def error(self, exc: FMICallException, time: Optional[float]) -> CosimError:
        where = f" at t = {time:.6g} s" if time is not None else ""
        logged = self.last_messages()
        return CosimError(f"{self.name}: {str(exc).rstrip('.')}{where}" + (f": {logged}" if logged else ""), time)

    def set(self, values: Dict[str, Any]) -> None:
        """Set variables by name, dispatching on their declared type."""
        by_type: Dict[str, tuple] = {}
        for name, value in values.items():
            var = self.file.variables[name]
            vrs, vals = by_type.setdefault(var.type, ([], []))
            vrs.append(var.valueReference)
            vals.append(value)
        for typ, (vrs, vals) in by_type.items():
            if typ == "Real":
                self.call("setReal", vrs, [float(v) for v in vals])
            elif typ == "Integer":
                self.call("setInteger", vrs, [int(v) for v in vals])
            elif typ == "Boolean":
                self.call("setBoolean", vrs, [bool(v) for v in vals])
            else:
                self.call("setString", vrs, [str(v) for v in vals])

    def get_real(self, names: Sequence[str]) -> List[float]:
        return self.call("getReal", self.file.vr(names))

    def fast_calls(self) -> FastCalls:
        """The hot loop's calls: fmpy's ctypes functions bound to this
        instance, without fmpy's Python wrappers (two frames and a status
        check each; the master checks the status itself)."""
        raw, component = self.fmu._functions, self.fmu.component
        names = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")
        return FastCalls(*(functools.partial(raw[n], component) for n in names), names=names)

    def free(self) -> None:
        if not self._freed:
            self._freed = True
            try:
                self.fmu.freeInstance()
            except Exception:
                pass
            _MESSAGES.pop(self._env, None)


# fmpy's native logger proxy (which formats the variadic message) keeps ONE
# Python logger in a C global, so every instance shares the single logger
# below, which routes each message by the componentEnvironment it was given.
_ENV_IDS = itertools.count(1)
_MESSAGES: Dict[int, List[tuple]] = {}


def _route(env, instance_name, status, category, message):
    sink = _MESSAGES.get(env or 0)
    text = message.decode("utf-8", "replace") if message else ""
    if sink is not None:
        sink.append((int(status), text))


_LOGGER = fmi2CallbackLoggerTYPE(_route)
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(fmpy.free)


def _callbacks(env: int) -> fmi2CallbackFunctions:
    cb = fmi2CallbackFunctions()
    cb.logger = _LOGGER
    cb.allocateMemory = _ALLOCATE
    cb.freeMemory = _FREE
    cb.componentEnvironment = env
    try:
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(byref(cb))
    except Exception:  # pragma: no cover - without the proxy messages stay unformatted
        pass
    return cb
