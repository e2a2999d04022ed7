"""Parameter sweeps and Monte Carlo robustness runs on dask.distributed.

* :mod:`.spec`: the sweep file, key paths, expansion into validated runs;
* :mod:`.execution`: running them on a dask cluster, the run table;
* :mod:`.report`: statistics and the summary files.
"""

from .execution import METRIC_COLUMNS, TABLE_NAME, execute_run, read_table, run_sweep, write_table
from .report import summarize
from .spec import DEFAULT_DIVERGENCE_BOUND, Distribution, Run, SweepSpec, expand, expand_with_fmus, load_sweep

__all__ = ["SweepSpec", "Distribution", "Run", "load_sweep", "expand", "expand_with_fmus", "run_sweep",
           "execute_run", "summarize", "read_table", "write_table", "TABLE_NAME", "METRIC_COLUMNS",
           "DEFAULT_DIVERGENCE_BOUND"]
