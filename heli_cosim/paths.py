"""Where the package's files are: the checkout or the installed package, the
FMU sources and scenarios it ships, and the build folder with its per-version
subfolders.

A leaf: it imports nothing of heli_cosim, so that every module may import it
at load time.  It only computes paths; it never creates, reads or checks them.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["PACKAGE_ROOT", "REPO_ROOT", "CHECKOUT", "SOURCE_ROOT", "SCENARIO_ROOT", "DOCS_ROOT",
           "DEFAULT_BUILD_DIR", "FMI3_DIR", "VERSION_SUBFOLDERS", "version_dir"]

PACKAGE_ROOT = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_ROOT.parent
# A checkout (editable install) has fmu_src/ and scenarios/ beside the package;
# a wheel carries them inside it (pyproject.toml maps them there).
CHECKOUT = (REPO_ROOT / "fmu_src").is_dir() and not (PACKAGE_ROOT / "fmu_src").is_dir()
SOURCE_ROOT = REPO_ROOT / "fmu_src" if CHECKOUT else PACKAGE_ROOT / "fmu_src"
SCENARIO_ROOT = REPO_ROOT / "scenarios" if CHECKOUT else PACKAGE_ROOT / "scenarios"
DOCS_ROOT = REPO_ROOT / "docs" if CHECKOUT else None  # a wheel ships no docs

FMI3_DIR = "fmi3"
# The build folder's subfolder of each FMI version (names.FMI_VERSIONS are its keys).
VERSION_SUBFOLDERS = {2: "", 3: FMI3_DIR}


def _package_version() -> str:
    from importlib import metadata
    try:
        return metadata.version("heli-cosim")
    except metadata.PackageNotFoundError:
        return "unknown"


def _default_build_dir() -> Path:
    """A checkout builds into its build/ folder; an installed package into a
    per-user cache folder, so that 'heli-cosim run' works from any folder."""
    if CHECKOUT:
        return REPO_ROOT / "build"
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return cache / "heli-cosim" / _package_version() / "build"


DEFAULT_BUILD_DIR = _default_build_dir()


def version_dir(build_dir: Path, fmi_version: int) -> Path:
    """Where the FMUs of ``fmi_version`` are: the build folder (FMI 2.0) or its ``fmi3/`` (FMI 3.0)."""
    if fmi_version not in VERSION_SUBFOLDERS:
        raise ValueError(f"FMI version must be 2 or 3, got {fmi_version!r}")
    sub = VERSION_SUBFOLDERS[fmi_version]
    return Path(build_dir) / sub if sub else Path(build_dir)
