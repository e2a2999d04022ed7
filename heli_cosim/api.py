"""The package's face for scripts: run a scenario, a sweep or a tune in one
call, the FMUs built first when they are missing or older than their sources
(as the command line does).  ``heli_cosim.run`` is :func:`run`;
``heli_cosim.sweep(...)`` and ``heli_cosim.tune(...)`` call :func:`sweep`
(:mod:`heli_cosim.sweep.study`) and :func:`tune` (:mod:`heli_cosim.tune.study`);
``load_scenario`` and ``derive`` come from :mod:`heli_cosim.scenario`.

Bad input raises :class:`~heli_cosim.errors.InputError` before anything runs
or is written, a build failure :class:`~heli_cosim.errors.BuildError`; a run
that ends early is a :class:`~heli_cosim.master.RunResult` whose ``status``
says why.  Nothing here prints unless ``progress`` or ``notice`` is given.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Optional, Union

from .fmuset import FmuSet, simulate
from .master import ProgressCallback, RunResult
from .prepare import fmus_of_build, output_folder
from .scenario import Scenario, derive, load_scenario, on_fmi_version
from .sweep.study import sweep
from .tune.study import tune

__all__ = ["run", "sweep", "tune", "load_scenario", "derive"]

PathLike = Union[str, Path]


def run(scenario: Union[Scenario, PathLike], *, build_dir: Optional[PathLike] = None, fmi: Optional[int] = None,
        out: Optional[PathLike] = None, plot: bool = False, progress: Optional[ProgressCallback] = None,
        notice: Callable[[str], None] = lambda text: None) -> RunResult:
    """Run one scenario (a :class:`~heli_cosim.scenario.Scenario`, a scenario
    file or a shipped scenario's name) and return its
    :class:`~heli_cosim.master.RunResult` (``data``: the recorded rows, SI).

    ``fmi`` (2 or 3) overrides the scenario's FMI version; ``build_dir`` is
    where the FMUs are (default: the build folder of ``heli-cosim build``).
    With ``out`` the run is written there as ``heli-cosim run`` writes it
    (``results.csv``, ``summary.json``, and with ``plot`` the figure); its rows
    then stream to ``results.csv`` and ``data`` is empty.
    ``progress(steps_done, steps)`` is called as the run advances.
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if fmi is not None:
        sc = on_fmi_version(sc, fmi)
    folder = output_folder(out) if out is not None else None
    paths = fmus_of_build(build_dir, sc.fmi_version, notice)
    if folder is None:
        return simulate(sc, paths, progress)
    from .results import run_to_folder  # heavy
    with FmuSet(paths, sc.fmi_version) as fmus:
        return run_to_folder(fmus, sc, folder, plot=plot, progress=progress, notice=notice).result
