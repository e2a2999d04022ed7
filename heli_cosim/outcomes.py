"""How a run, a sweep's run or a tune's trial ended: the one vocabulary that
``summary.json``, a sweep's run table, a tune's trials and the verdict share.

A leaf: it imports nothing of heli_cosim and decides nothing; the master, the
sweep engine and the tuner say which outcome a run had.
"""

from __future__ import annotations

import enum

__all__ = ["RunStatus"]


class RunStatus(str, enum.Enum):
    """How a run ended: the one vocabulary of ``summary.json``, a sweep's run
    table, a tune's trials and the verdict.  The value is what files hold."""

    OK = "ok"  # ran to the stop time
    DIVERGED = "diverged"  # |theta| or |phi| passed simulation.angle_limit
    FMI_ERROR = "fmi_error"  # an FMU returned an error status
    INTERRUPTED = "interrupted"  # stopped by SIGINT, SIGTERM or SIGHUP between two steps
    FAILED = "failed"  # could not run: a scenario or design the FMUs refuse, an error outside the FMUs
    CRASHED = "crashed"  # the process running it died (a sweep or tune worker)
    PRUNED = "pruned"  # a tune stopped the trial early: its intermediate score was hopeless

    @property
    def redo(self) -> bool:
        """Whether the outcome says nothing about the scenario itself (the
        run was cut off from outside), so that a resumed study runs it again."""
        return self in (RunStatus.INTERRUPTED, RunStatus.CRASHED)

    @classmethod
    def read(cls, text: str) -> "RunStatus":
        """The status a file holds (``ValueError`` for an unknown one)."""
        return cls(text)
