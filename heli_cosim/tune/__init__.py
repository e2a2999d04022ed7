"""Robust controller tuning with Optuna on dask.distributed.

* :mod:`.spec`: the tuning file;
* :mod:`.run`: the study, its trials on the cluster;
* :mod:`.report`: the trials table, ``best.toml``, figures and summary.
"""

from .report import BEST_NAME, TRIALS_NAME, write_report
from .run import STUDY_FILE, run_tune
from .spec import Parameter, TuneSpec, check_against_fmus, load_tune, plant_overrides

__all__ = ["TuneSpec", "Parameter", "load_tune", "check_against_fmus", "plant_overrides", "run_tune",
           "write_report", "STUDY_FILE", "TRIALS_NAME", "BEST_NAME"]
