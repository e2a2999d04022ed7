"""``heli_cosim.sweep(...)``: a sweep in one call, as ``heli-cosim sweep`` runs it."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Dict, Optional, Union

from ..cluster import check_scheduler
from ..prepare import fmus_of_build, output_folder
from .execution import run_sweep
from .spec import SweepSpec, expand_with_fmus, load_sweep

__all__ = ["sweep"]


def sweep(spec, out: Union[str, Path], *, build_dir: Optional[Union[str, Path]] = None, fmi: Optional[int] = None,
          workers: Optional[int] = None, scheduler: Optional[str] = None, progress: bool = False,
          notice: Callable[[str], None] = lambda text: None) -> Dict[str, Any]:
    """Run (or resume) a sweep (a sweep file, a shipped sweep's name or a
    :class:`~heli_cosim.sweep.SweepSpec`) into ``out`` on a local dask cluster
    of ``workers`` (or the ``scheduler`` at that address), as ``heli-cosim
    sweep`` does; returns its summary (``runs``, ``wall_time_s``, ...)."""
    spec = spec if isinstance(spec, SweepSpec) else load_sweep(spec)
    spec.run_on(fmi)
    folder = output_folder(out)
    check_scheduler(scheduler)
    paths = fmus_of_build(build_dir, spec.fmi_version, notice)
    return run_sweep(spec, expand_with_fmus(spec, paths), paths, folder, workers=workers, scheduler=scheduler,
                     progress=progress, notice=notice)
