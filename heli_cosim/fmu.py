"""Loading FMUs with fmpy: extraction, the interface by name, typed setters,
for FMI 2.0 and FMI 3.0 Co-Simulation FMUs alike.

An :class:`FmuFile` is extracted once, knows its FMI version, and can create
any number of :class:`FmuInstance` objects (:class:`Fmi3Instance` for an
FMI 3.0 FMU), which share one version-neutral surface: the life cycle
(:meth:`~FmuInstance.setup_experiment`, :meth:`~FmuInstance.do_step`, ...),
setting by name, reading Reals, the FMU state, and :meth:`~FmuInstance.fast_calls`
for a master's hot loop.  Value references are always looked up by name from
the model description.  FMI failures become :class:`CosimError` with the
messages the FMU logged, raised in one place (:meth:`FmuInstance.call`).
"""

from __future__ import annotations

import ctypes
import errno
import functools
import itertools
import re
import shutil
import zipfile
from ctypes import byref, c_double, c_int, c_void_p
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, NamedTuple, Optional, Sequence

import fmpy
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE

from . import scratch
from .errors import CosimError, FmuLoadError

__all__ = ["FmuFile", "FmuInstance", "Fmi3Instance", "Variable", "FastCalls"]


class FastCalls(NamedTuple):
    """The three FMI functions of a master's hot loop, bound to one instance,
    with one signature whatever the FMI version.  Each returns the FMI status
    (0 OK, 1 warning, > 1 a failure the caller raises on); ``names`` are the
    FMI functions behind them, for that message (fmi2SetReal, fmi2DoStep,
    fmi2GetReal or fmi3SetFloat64, fmi3DoStep, fmi3GetFloat64).

    * ``set_reals(vrs, n, values)``: set ``n`` Real / Float64 inputs from ctypes arrays;
    * ``do_step(t, h, no_set_prior)``: one communication step from ``t`` [s] over ``h`` [s];
    * ``get_reals(vrs, n, values)``: read ``n`` Real / Float64 outputs into a ctypes array.
    """

    set_reals: Callable[..., int]
    do_step: Callable[..., int]
    get_reals: Callable[..., int]
    names: tuple

    def function_name(self, call: str) -> str:
        """The FMI function behind ``call`` ("set_reals", "do_step" or "get_reals")."""
        return self.names[self._fields.index(call)]


@dataclass(frozen=True)
class Variable:
    """One model variable as the model description declares it.

    ``type`` is the kind of value, named as FMI 2.0 names it for both
    versions ("Real", "Integer", "Boolean", "String"), so that checks of a
    value read the same for both twins; ``fmi_type`` is the declared type
    itself (FMI 3.0: "Float64", "Int32", ...; FMI 2.0: the same as ``type``)."""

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
    fmi_type: str = ""


_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,199}")
# FMI 3.0's types by the FMI 2.0 kind of value they hold.
_KIND = {"Float32": "Real", "Float64": "Real", "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer",
         "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer", "UInt64": "Integer"}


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


def _version_major(text: Optional[str]) -> Optional[int]:
    try:
        return int(str(text).split(".")[0])
    except ValueError:
        return None


class FmuFile:
    """An FMU on disk, extracted once, when first instantiated, into a private
    temporary folder (see :mod:`heli_cosim.scratch` for where and why).

    Parameters
    ----------
    path : path to the ``.fmu`` file.
    model_name : optional expected ``modelIdentifier``; a mismatch is an
        :class:`FmuLoadError` naming the file.
    fmi_version : the FMI version expected, 2 (default) or 3, or None for
        either; an FMU of the other version is an :class:`FmuLoadError`
        naming the file and both versions.

    ``fmi_version`` (2 or 3) is then the FMU's version, and the file's
    :meth:`instantiate` returns an instance of that version.
    """

    def __init__(self, path, model_name: Optional[str] = None, fmi_version: Optional[int] = 2):
        self.path = Path(path)
        self._tmp = None
        if not self.path.is_file():
            raise FmuLoadError(f"{self.path}: no such FMU file (run 'heli-cosim build')")
        # Only the archive's directory and modelDescription.xml are read here:
        # 'info' needs no more, and a zip bomb is refused before a byte of it is written.
        self._members = _check_archive(self.path)
        try:
            self.model_description = read_model_description(str(self.path))
        except Exception as exc:  # a missing or invalid modelDescription, ...
            problems = getattr(exc, "problems", None)  # fmpy's ValidationError lists what it found
            if problems:
                more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
                raise FmuLoadError(f"{self.path}: not a readable FMU: modelDescription.xml: "
                                   f"{str(problems[0]).strip()}{more}") from exc
            raise FmuLoadError(f"{self.path}: not a readable FMU ({exc})") from exc
        md = self.model_description
        found = _version_major(md.fmiVersion)
        if str(md.fmiVersion).strip() not in ("2.0", "3.0"):  # fmpy reads "3.1" as 3.0: the standard has none
            raise FmuLoadError(f"{self.path}: an FMI {md.fmiVersion} FMU; heli-cosim loads FMI 2.0 and 3.0 FMUs")
        if found not in (2, 3):
            raise FmuLoadError(f"{self.path}: an FMI {md.fmiVersion} FMU; heli-cosim loads FMI 2.0 and 3.0 FMUs")
        if fmi_version is not None and found != fmi_version:
            raise FmuLoadError(f"{self.path}: an FMI {md.fmiVersion} FMU where an FMI {fmi_version}.0 FMU is "
                               "expected")
        self.fmi_version: int = found
        if md.coSimulation is None:
            raise FmuLoadError(f"{self.path}: not a Co-Simulation FMU")
        self.model_identifier = md.coSimulation.modelIdentifier
        if not _IDENTIFIER.fullmatch(self.model_identifier or ""):
            raise FmuLoadError(f"{self.path}: modelIdentifier {self.model_identifier!r} is not a C identifier "
                               f"(FMI {md.fmiVersion} requires one)")
        if model_name is not None and self.model_identifier != model_name:
            raise FmuLoadError(f"{self.path}: model identifier is {self.model_identifier!r}, "
                               f"expected {model_name!r}")
        self.variables: Dict[str, Variable] = {}
        for v in md.modelVariables:
            self.variables[v.name] = Variable(
                name=v.name, valueReference=v.valueReference, type=_KIND.get(v.type, v.type), causality=v.causality,
                variability=v.variability, start=v.start, unit=v.unit or (v.declaredType.unit if v.declaredType else None),
                min=_number(v.min), max=_number(v.max), description=v.description or "", fmi_type=v.type)
        self._check_variables()
        binary = f"binaries/{self.platform}/{self.model_identifier}{fmpy.sharedLibraryExtension}"
        if binary not in self._members:
            raise FmuLoadError(f"{self.path}: no binary for this platform ({self.platform}); "
                               "rebuild it with 'heli-cosim build'")
        self._tmp: Optional[Path] = None
        self._unzip_dir: Optional[str] = None

    def _check_variables(self) -> None:
        """What fmpy's validation leaves to us, for both FMI versions: no
        range with min > max; in FMI 3.0, one value reference per variable
        (FMI 2.0 allows aliases: two names of one variable)."""
        for v in self.variables.values():
            if v.min is not None and v.max is not None and v.min > v.max:
                raise FmuLoadError(f"{self.path}: variable {v.name!r} declares min = {v.min:g} > max = {v.max:g}")
        if self.fmi_version == 3:
            seen: Dict[int, str] = {}
            for v in self.variables.values():
                if v.valueReference in seen:
                    raise FmuLoadError(f"{self.path}: variables {seen[v.valueReference]!r} and {v.name!r} share the "
                                       f"value reference {v.valueReference} (FMI 3.0 requires one per variable)")
                seen[v.valueReference] = v.name

    def check_interface(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        """:class:`FmuLoadError` naming the file and the variable when an
        interface variable is not what the master exchanges: a Real (FMI 3.0:
        Float64) input or output of its own value reference."""
        real = "Real" if self.fmi_version == 2 else "Float64"
        owner: Dict[int, str] = {}
        for names, causality in ((inputs, "input"), (outputs, "output")):
            for n in names:
                v = self.variables[n]
                if v.causality != causality:
                    raise FmuLoadError(f"{self.path}: {n} is declared as {v.causality!r}, where the master needs an "
                                       f"{causality}")
                if v.fmi_type != real:
                    raise FmuLoadError(f"{self.path}: {n} is declared as {v.fmi_type}, where the master exchanges "
                                       f"{real}")
                if v.valueReference in owner:
                    raise FmuLoadError(f"{self.path}: {owner[v.valueReference]} and {n} share the value reference "
                                       f"{v.valueReference}: they would read one value")
                owner[v.valueReference] = n

    @property
    def members(self) -> set:
        """The archive's member names (checked, never extracted for this)."""
        return set(self._members)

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

    @property
    def platform(self) -> str:
        """The binaries folder of this platform: FMI 2.0's name (``linux64``) or
        FMI 3.0's platform tuple (``x86_64-linux``)."""
        return fmpy.platform if self.fmi_version == 2 else fmpy.platform_tuple

    @property
    def binary(self) -> Path:
        """This platform's shared library in the extracted FMU."""
        return Path(self.unzip_dir) / "binaries" / self.platform / (self.model_identifier
                                                                    + fmpy.sharedLibraryExtension)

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
        """A new instance of the FMU's version.  Logging is on by default:
        pythonfmu and pythonfmu3 pass an FMU's messages (errors included) to the
        logger only when it is."""
        cls = FmuInstance if self.fmi_version == 2 else Fmi3Instance
        return cls(self, instance_name or self.model_identifier, logging_on)

    def close(self) -> None:
        """Delete the extracted files (instances must be freed first)."""
        if self._tmp:
            scratch.remove(self._tmp)
            self._tmp, self._unzip_dir = None, None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _raw(fmu, name: str, argtypes, restype=c_int):
    """A private ctypes function object for the FMU's function ``name`` (fmpy's
    own stay untouched)."""
    f = fmu.dll._FuncPtr((name, fmu.dll))
    f.argtypes = argtypes
    f.restype = restype
    return f


class FmuInstance:
    """One instantiated FMI 2.0 Co-Simulation slave.

    ``fmu`` is the raw :class:`fmpy.fmi2.FMU2Slave`.  ``messages`` collects
    every message the FMU logs, as ``(status, text)``.  The life-cycle methods
    (``setup_experiment`` ... ``reset``), :meth:`set`, :meth:`get_real`, the
    FMU-state methods and :meth:`fast_calls` are the same for
    :class:`Fmi3Instance`; :meth:`call` reaches any method of fmpy's slave.
    """

    fmi_version = 2

    def __init__(self, file: FmuFile, instance_name: str, logging_on: bool):
        self.file = file
        self.name = instance_name
        self.messages: List[tuple] = []
        self._freed = False
        self.fmu = self._slave(file, instance_name)
        self._instantiate(logging_on)

    # -- creation, messages, errors -------------------------------------------------
    def _slave(self, file: FmuFile, instance_name: str):
        return FMU2Slave(guid=file.model_description.guid, unzipDirectory=file.unzip_dir,
                         modelIdentifier=file.model_identifier, instanceName=instance_name)

    def _instantiate(self, logging_on: bool) -> None:
        self._env = next(_ENV_IDS)
        _MESSAGES[self._env] = self.messages
        self._callbacks = _callbacks(self._env)
        self.call("instantiate", callbacks=self._callbacks, loggingOn=logging_on)

    def last_messages(self, n: int = 3) -> str:
        return " | ".join(text for _, text in self.messages[-n:])

    def call(self, method: str, *args, time: Optional[float] = None, **kwargs):
        """Call a method of fmpy's slave; an FMI failure becomes a CosimError
        naming the instance, the FMI function and the messages it logged."""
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

    # -- life cycle (version-neutral) -------------------------------------------------
    def setup_experiment(self, start_time: float = 0.0, stop_time: Optional[float] = None) -> None:
        """The experiment's start and optional stop time [s] (before initialisation)."""
        self.call("setupExperiment", startTime=start_time, stopTime=stop_time)

    def enter_initialization_mode(self) -> None:
        self.call("enterInitializationMode")

    def exit_initialization_mode(self) -> None:
        self.call("exitInitializationMode")

    def do_step(self, t: float, h: float) -> None:
        """One communication step from ``t`` over ``h`` [s]."""
        self.call("doStep", currentCommunicationPoint=t, communicationStepSize=h, time=t)

    def terminate(self) -> None:
        self.call("terminate")

    def reset(self) -> None:
        self.call("reset")

    # -- values -----------------------------------------------------------------------
    # fmpy's typed setters and getters of this version, by kind of value
    _SETTERS = {"Real": ("setReal", float), "Integer": ("setInteger", int), "Boolean": ("setBoolean", bool),
                "String": ("setString", str)}
    _GET_REAL = "getReal"

    def set(self, values: Dict[str, Any]) -> None:
        """Set variables by name, dispatching on their declared type."""
        by_type: Dict[str, tuple] = {}
        for name, value in values.items():
            var = self.file.variables[name]
            vrs, vals = by_type.setdefault(var.type, ([], []))
            vrs.append(var.valueReference)
            vals.append(value)
        for typ, (vrs, vals) in by_type.items():
            method, convert = self._SETTERS.get(typ, self._SETTERS["String"])
            self.call(method, vrs, [convert(v) for v in vals])

    def get_real(self, names: Sequence[str]) -> List[float]:
        return self.call(self._GET_REAL, self.file.vr(names))

    # -- FMU state ----------------------------------------------------------------------
    _STATE_CALLS = ("getFMUstate", "setFMUstate", "freeFMUstate", "serializeFMUstate", "deSerializeFMUstate")

    def get_state(self):
        """A copy of the instance's complete state (an opaque FMU state)."""
        return self.call(self._STATE_CALLS[0])

    def set_state(self, state) -> None:
        """Restore ``state``.  An FMU that refuses it by logging an error (a
        pythonfmu FMU can return no error status from this call without
        losing the instance) is a :class:`CosimError` here, at once."""
        before = len(self.messages)
        self.call(self._STATE_CALLS[1], state)
        refused = [text for status, text in self.messages[before:] if status >= 3]
        if refused:
            raise CosimError(f"{self.name}: {self._STATE_CALLS[1]} refused the state: {refused[-1]}")

    def free_state(self, state) -> None:
        self.call(self._STATE_CALLS[2], state)

    def serialize_state(self, state) -> bytes:
        return self.call(self._STATE_CALLS[3], state)

    def deserialize_state(self, blob: bytes):
        """The FMU state ``blob`` (from :meth:`serialize_state`) describes."""
        return self.call(self._STATE_CALLS[4], blob)

    # -- the hot loop ------------------------------------------------------------------------
    def fast_calls(self) -> FastCalls:
        """The hot loop's calls: fmpy's ctypes functions bound to this
        instance, without fmpy's Python wrappers (two frames and a status
        check each; the master checks the status itself).  Here, for FMI 2.0:
        ``functools.partial`` of fmi2SetReal, fmi2DoStep and fmi2GetReal."""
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
            _MESSAGES.pop(getattr(self, "_env", None), None)


class Fmi3Instance(FmuInstance):
    """One instantiated FMI 3.0 Co-Simulation slave (:class:`fmpy.fmi3.FMU3Slave`),
    with the surface of :class:`FmuInstance`.

    FMI 3.0 has no setupExperiment: :meth:`setup_experiment` keeps the times
    for :meth:`enter_initialization_mode`, which passes them.  Values are set
    as Float64 / Int32 / Boolean / String by their kind; :meth:`get_real`
    reads Float64.  The instance is created without event mode, early return
    or intermediate update, so it enters Step Mode at the end of
    initialisation."""

    fmi_version = 3
    _SETTERS = {"Real": ("setFloat64", float), "Integer": ("setInt32", int), "Boolean": ("setBoolean", bool),
                "String": ("setString", str)}
    _GET_REAL = "getFloat64"
    _STATE_CALLS = ("getFMUState", "setFMUState", "freeFMUState", "serializeFMUState", "deserializeFMUState")

    def _slave(self, file: FmuFile, instance_name: str):
        from fmpy.fmi3 import FMU3Slave
        self._start_time, self._stop_time = 0.0, None
        return FMU3Slave(guid=file.model_description.guid, unzipDirectory=file.unzip_dir,
                         modelIdentifier=file.model_identifier, instanceName=instance_name)

    def _instantiate(self, logging_on: bool) -> None:
        # FMI 3.0's logMessage is not variadic: each instance gets its own callback.
        messages = self.messages

        def log_message(env, status, category, message):
            messages.append((int(status), message.decode("utf-8", "replace") if message else ""))

        self.call("instantiate", loggingOn=logging_on, logMessage=log_message)

    def setup_experiment(self, start_time: float = 0.0, stop_time: Optional[float] = None) -> None:
        self._start_time, self._stop_time = float(start_time), None if stop_time is None else float(stop_time)

    def enter_initialization_mode(self) -> None:
        self.call("enterInitializationMode", startTime=self._start_time, stopTime=self._stop_time)

    def fast_calls(self) -> FastCalls:
        """As :meth:`FmuInstance.fast_calls`, with fmi3SetFloat64, fmi3DoStep and
        fmi3GetFloat64.  Their extra arguments make each a small closure
        (nValues = n; fmi3DoStep's four results land in buffers of this
        instance, ``step_results``: eventHandlingNeeded, terminateSimulation,
        earlyReturn, lastSuccessfulTime), one Python frame more per call than
        FMI 2.0's partials (bench/bench_fmi3.py measures it)."""
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64
        raw, c = self.fmu._functions, self.fmu.component
        set_f64, get_f64 = raw["fmi3SetFloat64"], raw["fmi3GetFloat64"]
        self.step_results = (fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64())
        # The results as plain addresses: ctypes converts an int for a c_void_p faster than a
        # pointer object for fmpy's POINTER(...) argument types (about a fifth of the call).
        step = _raw(self.fmu, "fmi3DoStep", [c_void_p, c_double, c_double, fmi3Boolean] + [c_void_p] * 4)
        event, terminate, early, last = (ctypes.addressof(x) for x in self.step_results)

        def set_reals(vrs, n, values):
            return set_f64(c, vrs, n, values, n)

        def do_step(t, h, no_set_prior):
            return step(c, t, h, no_set_prior, event, terminate, early, last)

        def get_reals(vrs, n, values):
            return get_f64(c, vrs, n, values, n)

        names = ("fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64")
        return FastCalls(set_reals, do_step, get_reals, names=names)


# fmpy's native logger proxy (which formats FMI 2.0's variadic message) keeps ONE
# Python logger in a C global, so every FMI 2.0 instance shares the single logger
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
