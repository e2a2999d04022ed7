"""Build the FMU artifacts from ``fmu_src/``.

* ``HeliPlant.fmu``: a C source FMU (sources plus the FMI 2.0 headers that
  fmpy ships), compiled for this platform with ``fmpy.build``.  It keeps its
  sources, so any platform can recompile it.
* ``HeliSignals.fmu``: the same kind of C FMU, producing references and
  disturbances, so that an exported SSP system is self-contained.
* ``HeliController.fmu``: built by pythonfmu from the adapter
  ``heli_controller_fmu.py``, the law ``heli_nn_law.py`` and the shared
  ``heli_fmu_common.py``, with a ``requirements.txt`` resource.
* ``HeliLQRI.fmu``: the LQR + integral baseline, built the same way.  pythonfmu runs in a child process so that
  building never imports the FMU's modules into the caller.

Each artifact is written to a temporary name and renamed into place, so a
failed build leaves the previous artifact untouched.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Callable, Dict, Optional

from . import scratch
from .errors import BuildError
from .fileio import atomic_copy, atomic_write
from .names import FMU_NAMES

__all__ = ["SOURCE_ROOT", "SCENARIO_ROOT", "DEFAULT_BUILD_DIR", "CHECKOUT", "build_all", "build_plant",
           "build_controller", "build_signals", "build_lqri", "ensure_built"]

_PACKAGE = Path(__file__).resolve().parent
REPO_ROOT = _PACKAGE.parent
# A checkout (editable install) has fmu_src/ and scenarios/ beside the package;
# a wheel carries them inside it (pyproject.toml maps them there).
CHECKOUT = (REPO_ROOT / "fmu_src").is_dir() and not (_PACKAGE / "fmu_src").is_dir()
SOURCE_ROOT = REPO_ROOT / "fmu_src" if CHECKOUT else _PACKAGE / "fmu_src"
SCENARIO_ROOT = REPO_ROOT / "scenarios" if CHECKOUT else _PACKAGE / "scenarios"


def _default_build_dir() -> Path:
    """A checkout builds into its build/ folder; an installed package into a
    per-user cache folder, so that 'heli-cosim run' works from any folder."""
    if CHECKOUT:
        return REPO_ROOT / "build"
    from . import __version__
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return cache / "heli-cosim" / __version__ / "build"


DEFAULT_BUILD_DIR = _default_build_dir()

_PLANT_DIR = SOURCE_ROOT / "plant"
_CONTROLLER_DIR = SOURCE_ROOT / "controller"
_COMMON_DIR = SOURCE_ROOT / "common"
_GLUE = SOURCE_ROOT / "c_common" / "fmi2_glue.c"
_FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")


def _require_sources() -> None:
    if not SOURCE_ROOT.is_dir():
        raise BuildError(f"FMU sources not found at {SOURCE_ROOT}: the installation is incomplete "
                         "(reinstall heli-cosim)")


def _zip_dir(folder: Path, target: Path) -> None:
    """Zip ``folder``'s contents into ``target`` atomically."""
    with atomic_write(target, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(folder.rglob("*")):
            if path.is_file():
                zf.write(path, path.relative_to(folder).as_posix())


def nominal_table1() -> Dict[str, float]:
    """Paper Table 1 as the controllers' nominal model declares it
    (``fmu_src/common/heli_nominal.py``, the one place it is written) [SI]."""
    import dataclasses
    import importlib.util
    name = "_heli_cosim_build_nominal"  # private: never the name an FMU imports
    spec = importlib.util.spec_from_file_location(name, _COMMON_DIR / "heli_nominal.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
        return dataclasses.asdict(module.NominalModel())
    finally:
        sys.modules.pop(name, None)


def _assemble_c_sources(source_dir: Path, unzip: Path) -> Path:
    """Copy a C model's sources, the shared glue, table1.h and the FMI headers
    into ``unzip/sources``; returns that folder."""
    import fmpy
    from .c_model import table1_header
    sources = unzip / "sources"
    sources.mkdir(parents=True)
    for src in sorted(source_dir.iterdir()) + [_GLUE, _GLUE.with_name("fmi2_model.h")]:
        if src.suffix in (".c", ".h"):
            shutil.copy2(src, sources / src.name)
    (sources / "table1.h").write_text(table1_header(nominal_table1()), encoding="utf-8")
    header_dir = Path(fmpy.__file__).parent / "c-code"
    for header in _FMI2_HEADERS:
        shutil.copy2(header_dir / header, sources / header)
    return sources


WIN64_CC = "x86_64-w64-mingw32-gcc"  # Debian's gcc-mingw-w64-x86-64


def win64_compiler() -> Optional[str]:
    """The mingw-w64 cross compiler, when installed."""
    return shutil.which(WIN64_CC)


def _build_win64(unzip: Path, name: str, source_files) -> None:
    """Cross-compile the FMU's sources into ``binaries/win64/NAME.dll``."""
    target = unzip / "binaries" / "win64" / f"{name}.dll"
    target.parent.mkdir(parents=True, exist_ok=True)
    sources = unzip / "sources"
    cmd = [win64_compiler(), "-shared", "-O2", "-Wall", "-static-libgcc", f"-I{sources}",
           *(str(sources / f) for f in source_files), "-o", str(target)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"cross-compiling {name} for win64 failed:\n{proc.stderr.strip()}")


def _build_c_fmu(name: str, source_dir: Path, build_dir: Path, quiet: bool) -> Path:
    """Assemble a C source FMU (sources, shared glue, FMI headers, and the
    modelDescription generated from the model's variable table), compile it
    for this platform with fmpy.build (and for win64 when mingw-w64 is
    installed) and zip it into build_dir."""
    import fmpy
    from fmpy.build import build_platform_binary
    from .c_model import model_description, read_model

    _require_sources()
    build_dir = Path(build_dir).resolve()
    build_dir.mkdir(parents=True, exist_ok=True)
    with scratch.temporary_folder(f"{name.lower()}_") as tmp:  # CMake fails under a path with " or #
        unzip = Path(tmp) / "fmu"
        sources = _assemble_c_sources(source_dir, unzip)
        model = read_model([sources])
        if model.name != name:
            raise BuildError(f"{source_dir}/model.h declares MODEL_NAME {model.name!r}, expected {name!r}")
        (unzip / "modelDescription.xml").write_text(model_description(model), encoding="utf-8")
        cmake_build = Path(tmp) / "cmake"
        cmake_build.mkdir()
        out = subprocess.DEVNULL if quiet else None
        # fmpy.build runs cmake through check_call; silence it by redirecting
        # this process's output descriptors for the duration when quiet.
        try:
            with _redirect_fd(1, out), _redirect_fd(2, out):
                build_platform_binary(unzip, cmake_build,
                                      cmake_options={"CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm",
                                                     "CMAKE_C_FLAGS:STRING": "-O2 -Wall"})
        except (subprocess.CalledProcessError, OSError) as exc:
            raise BuildError(f"compiling {name} failed ({exc}); rerun 'heli-cosim build "
                             "--verbose' to see the compiler output") from exc
        if win64_compiler() and fmpy.platform != "win64":
            _build_win64(unzip, name, model.source_files)
        target = build_dir / f"{name}.fmu"
        _zip_dir(unzip, target)
    return target


def build_plant(build_dir: Path = DEFAULT_BUILD_DIR, quiet: bool = True) -> Path:
    """Build ``HeliPlant.fmu`` into ``build_dir``; returns its path."""
    return _build_c_fmu("HeliPlant", _PLANT_DIR / "sources", build_dir, quiet)


def build_signals(build_dir: Path = DEFAULT_BUILD_DIR, quiet: bool = True) -> Path:
    """Build ``HeliSignals.fmu`` (reference / disturbance sources) into ``build_dir``."""
    return _build_c_fmu("HeliSignals", SOURCE_ROOT / "signals" / "sources", build_dir, quiet)


class _redirect_fd:
    """Temporarily point a file descriptor at ``target`` (None: leave it)."""

    def __init__(self, fd: int, target):
        self.fd, self.target, self.saved = fd, target, None

    def __enter__(self):
        if self.target is subprocess.DEVNULL:
            sys.stdout.flush()
            sys.stderr.flush()
            self.saved = os.dup(self.fd)
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self.fd)
            os.close(devnull)
        return self

    def __exit__(self, *exc):
        if self.saved is not None:
            os.dup2(self.saved, self.fd)
            os.close(self.saved)
        return False


def _build_python_fmu(name: str, script: Path, project_files, build_dir: Path, quiet: bool) -> Path:
    """Build a pythonfmu FMU in a child process (so that building never imports
    the FMU's modules into the caller) and move it into build_dir atomically."""
    _require_sources()
    build_dir = Path(build_dir).resolve()
    build_dir.mkdir(parents=True, exist_ok=True)
    with scratch.temporary_folder(f"{name.lower()}_") as tmp:
        cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(tmp),
               "--handle-state", "--serialize-state", *map(str, project_files)]
        # pythonfmu imports the script to read its interface: let it find the shared module.
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(_COMMON_DIR), os.environ.get("PYTHONPATH", "")]))
        env["TMPDIR"] = str(tmp)  # pythonfmu's own staging folder goes with ours, whatever $TMPDIR is
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
        built = Path(tmp) / f"{name}.fmu"
        if proc.returncode != 0 or not built.is_file():
            raise BuildError(f"pythonfmu failed to build {name}:\n" + (proc.stderr.strip() or proc.stdout.strip()))
        if not quiet and proc.stdout:
            print(proc.stdout, end="")
        target = atomic_copy(built, build_dir / f"{name}.fmu")
    return target


def build_controller(build_dir: Path = DEFAULT_BUILD_DIR, quiet: bool = True) -> Path:
    """Build ``HeliController.fmu`` with pythonfmu into ``build_dir``; returns its path."""
    return _build_python_fmu("HeliController", _CONTROLLER_DIR / "heli_controller_fmu.py",
                             [_CONTROLLER_DIR / "heli_nn_law.py", _COMMON_DIR / "heli_fmu_common.py",
                              _COMMON_DIR / "heli_nominal.py", _CONTROLLER_DIR / "requirements.txt"],
                             build_dir, quiet)


def build_lqri(build_dir: Path = DEFAULT_BUILD_DIR, quiet: bool = True) -> Path:
    """Build the baseline ``HeliLQRI.fmu`` (LQR + integral) into ``build_dir``."""
    lqri = SOURCE_ROOT / "lqri"
    return _build_python_fmu("HeliLQRI", lqri / "heli_lqri_fmu.py",
                             [lqri / "heli_lqri_law.py", _COMMON_DIR / "heli_fmu_common.py",
                              _COMMON_DIR / "heli_nominal.py", lqri / "requirements.txt"], build_dir, quiet)


def build_all(build_dir: Path = DEFAULT_BUILD_DIR, quiet: bool = True,
              notice: Callable[[str], None] = lambda text: print(text, file=sys.stderr)) -> Dict[str, Path]:
    """Build every FMU; returns ``{model name: path}``.  ``notice`` receives one
    line when the C FMUs can carry linux64 binaries only."""
    if win64_compiler() is None:
        notice(f"notice: {WIN64_CC} not found: HeliPlant and HeliSignals get no win64 binary "
               "(install Debian's gcc-mingw-w64-x86-64 to add it)")
    builders = {"HeliPlant": build_plant, "HeliController": build_controller, "HeliSignals": build_signals,
                "HeliLQRI": build_lqri}
    return {name: builders[name](build_dir, quiet) for name in FMU_NAMES}


def _newest_source_mtime() -> float:
    return max(p.stat().st_mtime for p in SOURCE_ROOT.rglob("*") if p.is_file())


def ensure_built(build_dir: Path = DEFAULT_BUILD_DIR) -> Dict[str, Path]:
    """Return the FMU paths in ``build_dir``, building any that is missing or
    older than the sources in ``fmu_src/``."""
    build_dir = Path(build_dir)
    paths = {name: build_dir / f"{name}.fmu" for name in FMU_NAMES}
    stale = not all(p.is_file() for p in paths.values())
    if not stale and SOURCE_ROOT.is_dir():
        newest = _newest_source_mtime()
        stale = any(p.stat().st_mtime < newest for p in paths.values())
    if stale:
        return build_all(build_dir)
    return paths
