"""Termination signals as requests, never as exceptions inside FMU code.

A pythonfmu FMU runs in this very interpreter: a ``KeyboardInterrupt``
raised while its code runs becomes fmi2Fatal, and pythonfmu 0.7 does not
survive freeing a fatal instance.  :func:`deferred_signals` therefore turns
SIGINT, SIGTERM and SIGHUP into a recorded request that the master polls
between two steps and the CLI checks at safe points.  Nested uses share one
record.  Outside the main thread it records nothing (signals go to the main
thread only).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Iterator, List, Optional

__all__ = ["deferred_signals", "raising_signals", "Deferred", "HANDLED", "exit_code", "signal_name", "blocked",
           "pending", "shielded"]

HANDLED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def exit_code(signum: int) -> int:
    """The shell's convention: 128 + the signal number (130, 143, 129)."""
    return 128 + int(signum)


def signal_name(signum: int) -> str:
    return signal.Signals(signum).name


class Deferred:
    """The signals received while deferred (first one first)."""

    def __init__(self):
        self.signals: List[int] = []

    @property
    def received(self) -> Optional[int]:
        return self.signals[0] if self.signals else None

    def __bool__(self) -> bool:
        return bool(self.signals)


_active: List[Deferred] = []  # deferrals in force, innermost last
_raising: List[Deferred] = []  # records of raising_signals in force


@contextlib.contextmanager
def deferred_signals() -> Iterator[Deferred]:
    """Record SIGINT / SIGTERM / SIGHUP instead of acting on them, for the
    duration; the previous handlers come back afterwards."""
    if _active:
        yield _active[-1]
        return
    record = Deferred()
    if threading.current_thread() is not threading.main_thread():
        yield record
        return
    with _installed(lambda signum, frame: record.signals.append(signum), _active, record):
        yield record


@contextlib.contextmanager
def _handling(handler) -> Iterator[None]:
    """``handler`` for every handled signal, for the duration; the previous
    handlers come back afterwards."""
    previous = {}
    try:
        for sig in HANDLED:
            previous[sig] = signal.signal(sig, handler)
    except ValueError:  # pragma: no cover - not the main interpreter
        pass
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


@contextlib.contextmanager
def _installed(handler, registry: List[Deferred], record: Deferred) -> Iterator[None]:
    """``handler`` for every handled signal and ``record`` in ``registry``, for the
    duration; the previous handlers come back afterwards."""
    with _handling(handler):
        registry.append(record)
        try:
            yield
        finally:
            registry.remove(record)


def pending() -> Optional[int]:
    """The first signal recorded by the innermost active deferral (or by
    :func:`raising_signals` in force), if any."""
    for records in (_active, _raising):
        if records and records[-1].received:
            return records[-1].received
    return None


@contextlib.contextmanager
def blocked() -> Iterator[None]:
    """Hold the handled signals back entirely (they are delivered on exit):
    for a few renames that must happen together."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, HANDLED)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextlib.contextmanager
def raising_signals() -> Iterator[Deferred]:
    """SIGTERM and SIGHUP raise ``KeyboardInterrupt`` as SIGINT does, and every
    one is recorded: for code that runs no FMU itself (the sweep's own
    process, whose FMUs run in worker processes)."""
    record = Deferred()
    if threading.current_thread() is not threading.main_thread():
        yield record
        return

    def handler(signum, frame):
        record.signals.append(signum)
        raise KeyboardInterrupt
    with _installed(handler, _raising, record):
        yield record


@contextlib.contextmanager
def shielded() -> Iterator[None]:
    """For clean-up that should finish (stopping a local cluster): under
    :func:`raising_signals`, the first signal is recorded and does not raise
    when it comes during the clean-up; the next one raises as before (a second
    Ctrl-C still stops a clean-up that hangs, also when the first one is what
    began the clean-up).  Under :func:`deferred_signals`, or outside the main
    thread, signals already do not raise: nothing changes."""
    if not _raising or threading.current_thread() is not threading.main_thread():
        yield
        return
    record = _raising[-1]

    def handler(signum, frame):
        record.signals.append(signum)
        if len(record.signals) > 1:
            raise KeyboardInterrupt
    with _handling(handler):
        yield
