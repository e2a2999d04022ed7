"""Robust controller tuning with Optuna on dask.distributed.

* :mod:`.spec`: the tuning file;
* :mod:`.run`: the study, its trials on the cluster;
* :mod:`.report`: the trials table, ``best.toml``, figures and summary.
"""

import sys
import types

from . import study

from .report import BEST_NAME, TRIALS_NAME, write_report
from .run import STUDY_FILE, run_tune
from .spec import Parameter, TuneSpec, check_against_fmus, load_tune, plant_overrides

__all__ = ["TuneSpec", "Parameter", "load_tune", "check_against_fmus", "plant_overrides", "run_tune",
           "write_report", "STUDY_FILE", "TRIALS_NAME", "BEST_NAME"]


class _CallableModule(types.ModuleType):
    """``heli_cosim.tune(...)`` is :func:`.study.tune` whether the package
    attribute is that function or, once imported, this subpackage (an import
    sets the package's attribute to its submodule)."""

    def __call__(self, *args, **kwargs):
        return study.tune(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
