"""``heli_cosim.tune(...)``: a tuning study in one call, as ``heli-cosim tune`` runs it."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Dict, Mapping, Optional, Union

from ..cluster import check_scheduler
from ..fmuset import FmuSet
from ..prepare import fmus_of_build, output_folder
from .run import run_tune
from .spec import TuneSpec, check_against_fmus, load_tune, plant_overrides

__all__ = ["tune"]


def tune(spec, out: Union[str, Path], *, build_dir: Optional[Union[str, Path]] = None, fmi: Optional[int] = None,
         trials: Optional[int] = None, workers: Optional[int] = None, scheduler: Optional[str] = None,
         progress: bool = False, notice: Callable[[str], None] = lambda text: None) -> Dict[str, Any]:
    """Run (or resume) a tuning study (a tuning file, a shipped one's name or a
    :class:`~heli_cosim.tune.TuneSpec`) into ``out``, as ``heli-cosim tune``
    does; ``trials`` overrides its budget.  Returns its summary; the best
    design is ``out/best.toml``."""
    spec = spec if isinstance(spec, TuneSpec) else load_tune(spec)
    if trials:
        spec.trials = trials
    spec.run_on(fmi)
    folder = output_folder(out)
    check_scheduler(scheduler)
    paths = fmus_of_build(build_dir, spec.fmi_version, notice)
    with FmuSet(paths, spec.fmi_version) as fmus:
        files: Mapping[str, Any] = fmus.sections(spec.controller_fmu)
        check_against_fmus(spec, files)
        plants = plant_overrides(spec, files["plant"])
    return run_tune(spec, plants, paths, folder, workers=workers, scheduler=scheduler, progress=progress,
                    notice=notice)
