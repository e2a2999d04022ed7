"""Run functions for the sweep tests (pickled by value to the workers)."""

import os

from heli_cosim.sweep import execute_run


def crash_on_index_5(fmu_blobs, run):
    """The real run, except that run 5 kills its worker process."""
    if run["index"] == 5:
        os._exit(17)
    return execute_run(fmu_blobs, run)
