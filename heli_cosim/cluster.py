"""The dask side that sweeps and tunes share: a client of a local cluster or
of an existing scheduler, the FMUs sent to the workers once, and each
worker's cached FMUs and masters.

What runs on a worker is plain functions of plain data (FMU blobs, scenario
dicts); nothing here knows what a sweep or a tune is.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from pathlib import Path
from typing import Any, Dict, Iterator, Mapping, Optional

from .errors import CosimError, InputError
from .interrupts import shielded
from .names import CONTROLLER_FMUS, DEFAULT_FMI_VERSION, PLANT_FMU
from .scratch import private_folder

__all__ = ["connect", "check_scheduler", "fmu_blobs", "worker_master", "SCHEDULER_TIMEOUT"]

SCHEDULER_TIMEOUT = 10.0  # [s] to reach an existing scheduler


def _FILES_NEEDED(workers: int) -> int:
    """Open files a local cluster's client process needs (measured: about 40 plus 30 per worker; doubled)."""
    return 2 * (40 + 30 * workers)


def fmu_blobs(paths: Mapping[str, Path]) -> Dict[str, bytes]:
    """The contents of the plant and controller FMUs among ``paths`` ({model name: path})."""
    return {name: Path(paths[name]).read_bytes() for name in (*CONTROLLER_FMUS, PLANT_FMU) if name in paths}


# -- on a worker ----------------------------------------------------------------
_WORKER_FMUS: Dict[str, Any] = {}  # FmuSet per FMU content, created once per worker process


def worker_master(blobs: Mapping[str, bytes], controller: str, fmi_version: int = DEFAULT_FMI_VERSION):
    """This worker process's :class:`~heli_cosim.master.Master` for
    ``controller`` and the plant, FMI ``fmi_version`` FMUs (an FMU of the
    other version is an :class:`~heli_cosim.errors.FmuLoadError`), created
    once per FMU content and reused across runs (its instances are reset, not
    re-created)."""
    from .fmuset import FmuSet  # heavy
    digest = hashlib.sha256(blobs[controller] + blobs[PLANT_FMU] + bytes([fmi_version])).hexdigest()
    fmus = _WORKER_FMUS.get(digest)
    if fmus is None:
        fmus = FmuSet.from_blobs({n: blobs[n] for n in (controller, PLANT_FMU)}, fmi_version=fmi_version)
        _WORKER_FMUS[digest] = fmus
    return fmus.master(controller)


# -- the client -------------------------------------------------------------------
def _local_cluster(n_workers: int, log_level: int):
    """A LocalCluster of single-threaded process workers that ignore SIGINT:
    a Ctrl-C on the terminal reaches the whole process group, and inside a
    worker it would land in FMU code (fmi2Fatal) and turn a good run into a
    failed one.  The client's process handles the interrupt.  No dashboard:
    nobody watches a cluster that lives for one command."""
    import signal
    import threading
    import dask
    from dask.distributed import LocalCluster
    ignore = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if ignore else None
    try:
        # The scheduler's, nannies' and workers' scratch space inside this process's
        # folder (removed at exit), not a dask-scratch-space in $TMPDIR.  No dashboard,
        # and the scheduler's small HTTP server (health routes) on a free port: the
        # default, 8787, is taken by any other cluster on the machine (and then warns).
        with dask.config.set({"temporary-directory": str(private_folder("dask_"))}):
            return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                                silence_logs=log_level)
    finally:
        if ignore:
            signal.signal(signal.SIGINT, previous)


def _client_of(scheduler: str):
    from dask.distributed import Client
    try:
        return Client(scheduler, timeout=SCHEDULER_TIMEOUT)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise InputError([f"--scheduler {scheduler}: cannot reach a dask scheduler there within "
                          f"{SCHEDULER_TIMEOUT:g} s ({type(exc).__name__}: {exc})"]) from None


def check_scheduler(scheduler: Optional[str]) -> None:
    """An :class:`~heli_cosim.errors.InputError` unless the scheduler at
    ``scheduler`` (an address; None: a local cluster, nothing to check)
    answers: checked before a study touches its folder."""
    if scheduler:
        _client_of(scheduler).close()


@contextlib.contextmanager
def connect(workers: Optional[int] = None, scheduler: Optional[str] = None,
            config: Optional[Dict[str, Any]] = None) -> Iterator[Any]:
    """A dask client for the duration: of ``scheduler`` (an address) when
    given, else of a new local cluster of ``workers`` processes (default: the
    number of cores), closed afterwards.  ``config`` is dask configuration set
    for the duration.  An unreachable scheduler is an
    :class:`~heli_cosim.errors.InputError` within :data:`SCHEDULER_TIMEOUT`."""
    import logging
    import dask
    import distributed  # noqa: F401  (registers its configuration before dask.config.set below)
    from dask.distributed import Client
    with dask.config.set(config or {}):
        cluster = None
        if scheduler:
            client = _client_of(scheduler)
        else:
            n = workers or os.cpu_count() or 1
            import resource
            soft, _ = resource.getrlimit(resource.RLIMIT_NOFILE)
            advice = "raise that limit, use fewer --workers, or give --scheduler"
            if soft != resource.RLIM_INFINITY and soft < _FILES_NEEDED(n):
                raise CosimError(f"a local dask cluster of {n} worker(s) needs about {_FILES_NEEDED(n)} open files, "
                                 f"and this process may open {soft} (ulimit -n): {advice}")
            quiet = [logging.getLogger(name) for name in ("asyncio", "tornado", "distributed")]
            levels = [log.level for log in quiet]
            for log in quiet:  # a failed start logs tracebacks from the event loop: the error below says it all
                log.setLevel(logging.CRITICAL + 1)
            try:
                cluster = _local_cluster(n, logging.CRITICAL)
                client = Client(cluster)
            except Exception as exc:  # e.g. too few file descriptors for the workers' sockets
                if cluster is not None:
                    cluster.close()
                raise CosimError(f"cannot start a local dask cluster of {n} worker(s) ({type(exc).__name__}: "
                                 f"{str(exc)[:200]}); this process may open {soft} files (ulimit -n): "
                                 f"{advice}") from None
            finally:
                for log, level in zip(quiet, levels):
                    log.setLevel(level)
        try:
            yield client
        finally:
            with shielded():  # a Ctrl-C now would leave worker processes and semaphores behind
                try:
                    client.close()
                finally:
                    if cluster is not None:
                        cluster.close()
