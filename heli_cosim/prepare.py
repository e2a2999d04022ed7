"""What a one-call run, sweep or tune (:mod:`heli_cosim.api`) does before it
starts: check its output folder and find (or build) the FMUs, as the command
line does.  Bad input raises :class:`~heli_cosim.errors.InputError`."""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Dict, Optional, Union

from .build import ensure_built
from .errors import InputError
from .fileio import check_folder
from .paths import DEFAULT_BUILD_DIR

__all__ = ["output_folder", "fmus_of_build"]


def output_folder(out: Union[str, Path]) -> Path:
    """``out`` as a folder a study may write (:func:`~heli_cosim.fileio.check_folder`)."""
    out = Path(out)
    problems = check_folder(out, "out")
    if problems:
        raise InputError(problems)
    return out


def fmus_of_build(build_dir: Optional[Union[str, Path]], fmi_version: int,
                  notice: Callable[[str], None]) -> Dict[str, Path]:
    """The FMU paths of ``build_dir`` (default: the build folder of ``heli-cosim build``), built if needed."""
    return ensure_built(Path(build_dir) if build_dir is not None else DEFAULT_BUILD_DIR, fmi=fmi_version,
                        notice=notice)
