"""Parameter sweeps and Monte Carlo robustness runs on dask.distributed.

* :mod:`.spec`: the sweep file, key paths, expansion into validated runs;
* :mod:`.execution`: running them on a dask cluster, the run table;
* :mod:`.report`: statistics and the summary files.
"""

import sys
import types

from . import study

from .execution import METRIC_COLUMNS, TABLE_NAME, execute_run, read_table, run_sweep, write_table
from .report import summarize
from .spec import DEFAULT_DIVERGENCE_BOUND, Distribution, Run, SweepSpec, expand, expand_with_fmus, load_sweep

__all__ = ["SweepSpec", "Distribution", "Run", "load_sweep", "expand", "expand_with_fmus", "run_sweep",
           "execute_run", "summarize", "read_table", "write_table", "TABLE_NAME", "METRIC_COLUMNS",
           "DEFAULT_DIVERGENCE_BOUND"]


class _CallableModule(types.ModuleType):
    """``heli_cosim.sweep(...)`` is :func:`.study.sweep` whether the package
    attribute is that function or, once imported, this subpackage (an import
    sets the package's attribute to its submodule)."""

    def __call__(self, *args, **kwargs):
        return study.sweep(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
