"""Build the FMU artifacts from ``fmu_src/``, as FMI 2.0 FMUs in the build
folder and their FMI 3.0 twins, under the same file names, in its ``fmi3/``
subfolder.

* ``HeliPlant.fmu``: a C source FMU (sources plus the FMI headers that fmpy
  ships), compiled for this platform with fmpy's CMake project (and for
  Windows x64 when mingw-w64 is installed).  It keeps its sources, so any
  platform can recompile it.  Both versions compile the same model and
  variable table (``model.h``) with the version's glue (``fmu_src/c_common``).
* ``HeliSignals.fmu``: the same kind of C FMU, producing references and
  disturbances, so that an exported SSP system is self-contained.
* ``HeliController.fmu``: built by pythonfmu (FMI 2.0) or pythonfmu3 (FMI 3.0)
  from the version's adapter (``heli_controller_fmu.py`` /
  ``heli_controller_fmu3.py``), the shared interface, the law
  ``heli_nn_law.py`` and the shared life cycle, with a ``requirements.txt``
  resource.
* ``HeliLQRI.fmu``: the LQR + integral baseline, built the same way.  pythonfmu runs in a child process so that
  building never imports the FMU's modules into the caller.

The FMUs build in parallel (each build is a child process: CMake, the
cross compiler, pythonfmu).  Each artifact is written to a temporary name and
renamed into place, so a failed build leaves the previous artifact untouched.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Dict, Optional, Tuple, Union

from . import scratch
from .c_model import GLUE_SOURCES, build_description, model_description, model_description_fmi3, read_model, \
    table1_header
from .errors import BuildError, InputError
from .fileio import atomic_copy, atomic_write, check_folder
from .interface_table import python_interface, variables_header
from .names import FMI_CHOICES, FMI_VERSIONS, FMU_NAMES
# The paths were first defined here; they stay importable from build for existing callers.
from .paths import CHECKOUT, DEFAULT_BUILD_DIR, REPO_ROOT, SCENARIO_ROOT, SOURCE_ROOT, version_dir

__all__ = ["SOURCE_ROOT", "SCENARIO_ROOT", "DEFAULT_BUILD_DIR", "CHECKOUT", "FMI_VERSIONS", "FMI_CHOICES",
           "fmi_versions", "version_dir", "build_all", "build_plant", "build_controller", "build_signals",
           "build_lqri", "build_controller_c", "build_lqri_c", "BUILDERS", "ensure_built"]

_PLANT_DIR = SOURCE_ROOT / "plant"
_CONTROLLER_DIR = SOURCE_ROOT / "controller"
_COMMON_DIR = SOURCE_ROOT / "common"
_C_COMMON_DIR = SOURCE_ROOT / "c_common"
_C_HEADERS = ("model_api.h", "glue_core.h")  # the shared glue's headers, beside its GLUE_SOURCES
_FMI_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
                3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
# Where each version puts a Windows x64 binary (FMI 3.0 uses platform tuples).
_WIN64_BINARIES = {2: "win64", 3: "x86_64-windows"}
# -fvisibility=hidden: a binary exports its FMI functions only, so that two C FMUs loaded
# into one process with RTLD_GLOBAL cannot bind each other's model_step or variable table.
# -ffp-contract=off: no fused multiply-adds, so that x86_64 and aarch64 binaries round alike
# (GCC's GNU modes contract a*b + c by default; -std=c99 would too turn it off).
_C_FLAGS = "-O2 -Wall -fvisibility=hidden -ffp-contract=off"


def fmi_versions(fmi: Union[int, str]) -> Tuple[int, ...]:
    """The FMI versions of a ``--fmi`` choice: 2, 3 or "both" (ValueError otherwise)."""
    if str(fmi) not in FMI_CHOICES:
        raise ValueError(f"FMI version must be one of {', '.join(FMI_CHOICES)}, got {fmi!r}")
    return FMI_VERSIONS if str(fmi) == "both" else (int(fmi),)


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


_C_LAWS_DIR = SOURCE_ROOT / "c_laws"  # the C controllers' laws, shared by their FMUs


def _c_law_files(*names: str) -> tuple:
    """A C twin's files of fmu_src/c_laws: the law's and what every C controller shares."""
    return tuple(_C_LAWS_DIR / n for n in (*names, "controller_common.c", "controller_common.h", "controller_hooks.h",
                                           "heli_nominal.h"))


def _assemble_c_sources(source_dir: Path, unzip: Path, fmi_version: int, extra_files=(),
                        generated: Optional[Dict[str, str]] = None) -> Path:
    """Copy a C model's files (and ``extra_files``), the shared glue of
    ``fmi_version``, table1.h, the ``generated`` headers ({file name: text})
    and that version's FMI headers into ``unzip/sources``; returns that folder."""
    import fmpy
    sources = unzip / "sources"
    sources.mkdir(parents=True)
    for src in [*sorted(source_dir.iterdir()), *extra_files]:
        if src.suffix in (".c", ".h"):
            shutil.copy2(src, sources / src.name)
    for name, text in (generated or {}).items():
        (sources / name).write_text(text, encoding="utf-8")
    for name in _C_HEADERS + GLUE_SOURCES[fmi_version]:
        shutil.copy2(_C_COMMON_DIR / name, sources / name)
    (sources / "table1.h").write_text(table1_header(nominal_table1()), encoding="utf-8")
    header_dir = Path(fmpy.__file__).parent / "c-code"
    for header in _FMI_HEADERS[fmi_version]:
        shutil.copy2(header_dir / header, sources / header)
    return sources


WIN64_CC = "x86_64-w64-mingw32-gcc"  # Debian's gcc-mingw-w64-x86-64


def win64_compiler() -> Optional[str]:
    """The mingw-w64 cross compiler, when installed."""
    return shutil.which(WIN64_CC)


def _run_quiet(cmd, what: str, quiet: bool) -> None:
    """Run a build tool; its output is shown when not quiet and in the BuildError when it fails."""
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if not quiet:
        print(proc.stdout + proc.stderr, end="")
    if proc.returncode != 0:
        raise BuildError(f"{what} failed:\n{(proc.stderr or proc.stdout).strip()[-3000:]}")


def _build_win64(unzip: Path, name: str, source_files, fmi_version: int, quiet: bool) -> None:
    """Cross-compile the FMU's sources into its Windows x64 binary."""
    target = unzip / "binaries" / _WIN64_BINARIES[fmi_version] / f"{name}.dll"
    target.parent.mkdir(parents=True, exist_ok=True)
    sources = unzip / "sources"
    _run_quiet([win64_compiler(), "-shared", "-O2", "-Wall", "-ffp-contract=off", "-static-libgcc", f"-I{sources}",
                *(sources / f for f in source_files), "-o", target],
               f"cross-compiling {name} (FMI {fmi_version}.0) for win64", quiet)


def _build_native(unzip: Path, cmake_build: Path, name: str, fmi_version: int, quiet: bool) -> None:
    """Compile the extracted source FMU for this platform with fmpy's CMake
    project (what ``fmpy.build.build_platform_binary`` runs), the tools' output
    captured rather than written to this process's descriptors, so that
    several FMUs can build at once."""
    import fmpy
    from fmpy.build import create_cmake_settings
    create_cmake_settings(unzip, cmake_build,
                          cmake_options={"CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm",
                                         "CMAKE_C_FLAGS:STRING": _C_FLAGS})
    source_dir = Path(fmpy.__file__).parent / "c-code"
    what = f"compiling {name} (FMI {fmi_version}.0)"
    _run_quiet(["cmake", "-S", source_dir, "-B", cmake_build], what, quiet)
    _run_quiet(["cmake", "--build", cmake_build, "--target", "install", "--config", "Release"], what, quiet)


def _build_c_fmu(name: str, source_dir: Path, build_dir: Path, quiet: bool, fmi_version: int = 2, extra_files=(),
                 generated: Callable[[], Dict[str, str]] = dict) -> Path:
    """Assemble a C source FMU of ``fmi_version`` (sources, shared glue, FMI
    headers, and the modelDescription generated from the model's variable
    table), compile it for this platform (and for win64 when mingw-w64 is
    installed) and zip it into the version's folder of build_dir."""
    import fmpy

    _require_sources()
    out_dir = version_dir(Path(build_dir).resolve(), fmi_version)
    out_dir.mkdir(parents=True, exist_ok=True)
    # CMake fails under a path with " or #: a scratch folder has a safe path
    with scratch.temporary_folder(f"{name.lower()}_fmi{fmi_version}_") as tmp:
        unzip = Path(tmp) / "fmu"
        sources = _assemble_c_sources(source_dir, unzip, fmi_version, extra_files, generated())
        model = read_model([sources])
        if model.name != name:
            raise BuildError(f"{source_dir}/model.h declares MODEL_NAME {model.name!r}, expected {name!r}")
        if fmi_version == 2:
            (unzip / "modelDescription.xml").write_text(model_description(model), encoding="utf-8")
        else:
            (unzip / "modelDescription.xml").write_text(model_description_fmi3(model), encoding="utf-8")
            (sources / "buildDescription.xml").write_text(build_description(model), encoding="utf-8")
        cmake_build = Path(tmp) / "cmake"
        cmake_build.mkdir()
        try:
            _build_native(unzip, cmake_build, name, fmi_version, quiet)
        except OSError as exc:  # no cmake
            raise BuildError(f"compiling {name} failed ({exc}); building needs CMake and a C compiler") from exc
        if win64_compiler() and fmpy.platform != "win64":
            _build_win64(unzip, name, model.sources(fmi_version), fmi_version, quiet)
        target = out_dir / f"{name}.fmu"
        _zip_dir(unzip, target)
    return target


def build_plant(build_dir: Path = DEFAULT_BUILD_DIR, quiet: bool = True, fmi_version: int = 2) -> Path:
    """Build ``HeliPlant.fmu`` of ``fmi_version`` (2 or 3) into the version's
    folder of ``build_dir`` (:func:`version_dir`); returns its path."""
    return _build_c_fmu("HeliPlant", _PLANT_DIR / "sources", build_dir, quiet, fmi_version)


def build_signals(build_dir: Path = DEFAULT_BUILD_DIR, quiet: bool = True, fmi_version: int = 2) -> Path:
    """Build ``HeliSignals.fmu`` (reference / disturbance sources) of ``fmi_version``."""
    return _build_c_fmu("HeliSignals", SOURCE_ROOT / "signals" / "sources", build_dir, quiet, fmi_version)


def _twin_variables(folder: str, module: str, class_name: str, model: str) -> Callable[[], Dict[str, str]]:
    """The generated ``variables.h`` of a C twin, from its Python twin's interface (heli_cosim.interface_table)."""
    def generate() -> Dict[str, str]:
        interface = python_interface(SOURCE_ROOT, folder, module, class_name)
        return {"variables.h": variables_header(interface, model, f"fmu_src/{folder}/{module}.py")}
    return generate


def build_controller_c(build_dir: Path = DEFAULT_BUILD_DIR, quiet: bool = True, fmi_version: int = 2) -> Path:
    """Build ``HeliControllerC.fmu``, the C twin of HeliController (the NN law in C,
    HeliController's variable table), of ``fmi_version``; returns its path."""
    return _build_c_fmu("HeliControllerC", SOURCE_ROOT / "controller_c" / "sources", build_dir, quiet, fmi_version,
                        _c_law_files("heli_nn_law.c", "heli_nn_law.h"),
                        _twin_variables("controller", "heli_controller_interface", "NNController",
                                                        "HeliControllerC"))


def build_lqri_c(build_dir: Path = DEFAULT_BUILD_DIR, quiet: bool = True, fmi_version: int = 2) -> Path:
    """Build ``HeliLQRIC.fmu``, the C twin of the LQR + integral baseline HeliLQRI, of ``fmi_version``."""
    return _build_c_fmu("HeliLQRIC", SOURCE_ROOT / "lqri_c" / "sources", build_dir, quiet, fmi_version,
                        _c_law_files("heli_lqri_law.c", "heli_lqri_law.h"),
                        _twin_variables("lqri", "heli_lqri_interface", "LQRIController", "HeliLQRIC"))


# pythonfmu (FMI 2.0) and pythonfmu3 (FMI 3.0): the same command line.
_PYTHON_FMU_TOOL = {2: "pythonfmu", 3: "pythonfmu3"}


def _build_python_fmu(name: str, script: Path, project_files, build_dir: Path, quiet: bool,
                      fmi_version: int = 2) -> Path:
    """Build a pythonfmu (FMI 2.0) or pythonfmu3 (FMI 3.0) FMU in a child
    process (so that building never imports the FMU's modules into the caller)
    and move it into the version's folder of build_dir atomically."""
    _require_sources()
    out_dir = version_dir(Path(build_dir).resolve(), fmi_version)
    out_dir.mkdir(parents=True, exist_ok=True)
    tool = _PYTHON_FMU_TOOL[fmi_version]
    with scratch.temporary_folder(f"{name.lower()}_fmi{fmi_version}_") as tmp:
        cmd = [sys.executable, "-m", tool, "build", "-f", str(script), "-d", str(tmp),
               "--handle-state", "--serialize-state", *map(str, project_files)]
        # The builder imports the script to read its interface: let it find the shared modules.
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(_COMMON_DIR), str(script.parent),
                                                           os.environ.get("PYTHONPATH", "")]))
        env["TMPDIR"] = str(tmp)  # the builder's own staging folder goes with ours, whatever $TMPDIR is
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
        built = Path(tmp) / f"{name}.fmu"
        if not quiet:
            print(proc.stdout + proc.stderr, end="")
        if proc.returncode != 0 or not built.is_file():
            output = (proc.stderr.strip() or proc.stdout.strip()).splitlines()
            # the builder's own traceback says nothing to the user: its last line says what went wrong
            reason = output[-1] if output else f"exit status {proc.returncode}"
            raise BuildError(f"{tool} failed to build {name}: {reason} (rerun 'heli-cosim build --verbose' to see "
                             "its whole output)")
        target = atomic_copy(built, out_dir / f"{name}.fmu")
    return target


# What each version's controller FMU is built from (the adapter first); the
# law, the shared interface and life cycle are the same files for both.
_SLAVE_MODULE = {2: "heli_fmi2_slave.py", 3: "heli_fmi3_slave.py"}
_ADAPTER_SUFFIX = {2: "", 3: "3"}


def _controller_files(folder: Path, adapter: str, interface: str, law: str, fmi_version: int):
    script = folder / f"{adapter}{_ADAPTER_SUFFIX[fmi_version]}.py"
    return script, [folder / interface, folder / law, _COMMON_DIR / "heli_fmu_common.py",
                    _COMMON_DIR / _SLAVE_MODULE[fmi_version], _COMMON_DIR / "heli_nominal.py",
                    folder / "requirements.txt"]


def build_controller(build_dir: Path = DEFAULT_BUILD_DIR, quiet: bool = True, fmi_version: int = 2) -> Path:
    """Build ``HeliController.fmu`` of ``fmi_version`` (pythonfmu / pythonfmu3); returns its path."""
    script, files = _controller_files(_CONTROLLER_DIR, "heli_controller_fmu", "heli_controller_interface.py",
                                      "heli_nn_law.py", fmi_version)
    return _build_python_fmu("HeliController", script, files, build_dir, quiet, fmi_version)


def build_lqri(build_dir: Path = DEFAULT_BUILD_DIR, quiet: bool = True, fmi_version: int = 2) -> Path:
    """Build the baseline ``HeliLQRI.fmu`` (LQR + integral) of ``fmi_version``."""
    script, files = _controller_files(SOURCE_ROOT / "lqri", "heli_lqri_fmu", "heli_lqri_interface.py",
                                      "heli_lqri_law.py", fmi_version)
    return _build_python_fmu("HeliLQRI", script, files, build_dir, quiet, fmi_version)


BUILDERS = {"HeliPlant": build_plant, "HeliController": build_controller, "HeliSignals": build_signals,
             "HeliLQRI": build_lqri, "HeliControllerC": build_controller_c, "HeliLQRIC": build_lqri_c}


def build_all(build_dir: Path = DEFAULT_BUILD_DIR, quiet: bool = True,
              notice: Callable[[str], None] = lambda text: print(text, file=sys.stderr),
              fmi: Union[int, str] = "both") -> Dict[str, Path]:
    """Build every FMU of the FMI versions ``fmi`` (2, 3 or "both"): the FMI 2.0
    ones into ``build_dir``, the FMI 3.0 twins into ``build_dir/fmi3``, under
    the same file names.  Returns ``{model name: path}`` of the FMI 2.0 set
    when it was built, else of the FMI 3.0 set (:func:`ensure_built` returns
    either).  ``notice`` receives one line when the C FMUs can carry linux
    binaries only."""
    versions = fmi_versions(fmi)
    if win64_compiler() is None:
        notice(f"notice: {WIN64_CC} not found: the C FMUs (HeliPlant, HeliSignals, HeliControllerC, HeliLQRIC) "
               "get no win64 binary "
               "(install Debian's gcc-mingw-w64-x86-64 to add it)")
    jobs = [(name, v) for v in versions for name in FMU_NAMES]
    # Every build is a child process (CMake, the cross compiler, pythonfmu): threads overlap them.
    with ThreadPoolExecutor(max_workers=min(len(jobs), max(2, os.cpu_count() or 1))) as pool:
        futures = {job: pool.submit(BUILDERS[job[0]], build_dir, quiet, job[1]) for job in jobs}
        built = {job: future.result() for job, future in futures.items()}
    first = versions[0]
    return {name: built[(name, first)] for name in FMU_NAMES}


def _newest_source_mtime() -> float:
    return max(p.stat().st_mtime for p in SOURCE_ROOT.rglob("*") if p.is_file())


def ensure_built(build_dir: Path = DEFAULT_BUILD_DIR, fmi: int = 2,
                 notice: Callable[[str], None] = lambda text: print(text, file=sys.stderr),
                 what: str = "build folder") -> Dict[str, Path]:
    """Return the paths of the FMI ``fmi`` (2 or 3) FMUs of ``build_dir``
    (``{model name: path}``; the FMI 3.0 ones are in ``build_dir/fmi3``),
    building that set when one is missing or older than the sources in
    ``fmu_src/`` (``notice`` says so first: it takes seconds).

    Only a build needs to write: current FMUs in a read-only folder (a
    read-only checkout, a CI image, a shared prebuilt cache) are used as they
    are.  A build that is needed where nothing can be written is an
    :class:`~heli_cosim.errors.InputError` naming ``what`` (the folder's
    name in messages, e.g. ``--build-dir`` when the user gave one)."""
    if fmi not in FMI_VERSIONS:
        raise ValueError(f"FMI version must be 2 or 3, got {fmi!r}")
    folder = version_dir(Path(build_dir), fmi)
    paths = {name: folder / f"{name}.fmu" for name in FMU_NAMES}
    missing = [name for name, p in paths.items() if not p.is_file()]
    stale = []
    if not missing and SOURCE_ROOT.is_dir():
        newest = _newest_source_mtime()
        stale = [name for name, p in paths.items() if p.stat().st_mtime < newest]
    if not missing and not stale:
        return paths
    why = (f"{', '.join(missing)} missing" if missing else
           f"{', '.join(stale)} older than {SOURCE_ROOT}")
    problems = check_folder(Path(build_dir), what)
    if problems:
        raise InputError([f"{problems[0]}; the FMUs there must be built ({why})"])
    notice(f"building the FMI {fmi}.0 FMUs into {folder} ({why}; this takes a few seconds) ...")
    return build_all(build_dir, fmi=fmi)
