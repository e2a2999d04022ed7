"""The package's exception hierarchy; the CLI maps it to exit codes.

* :class:`InputError` (a ``ValueError``): bad input of any kind (scenario, sweep or run folder, parameters) -> exit code 2.
* :class:`BuildError`: the FMUs could not be built -> exit code 1.
* :class:`CosimError` (a ``RuntimeError``): a simulation failed -> exit code 1.
"""

from __future__ import annotations

from typing import Iterable, List

__all__ = ["HeliCosimError", "InputError", "BuildError", "CosimError", "FmuLoadError", "Interrupted",
           "DeprecatedSpelling"]


class HeliCosimError(Exception):
    """Base class of every error raised on purpose by heli_cosim."""

    exit_code = 1


class InputError(HeliCosimError, ValueError):
    """Invalid input.  ``problems`` holds one message per problem, each naming
    its location (``file: key.path: what is wrong``)."""

    exit_code = 2

    def __init__(self, problems: Iterable[str]):
        self.problems: List[str] = list(problems)
        super().__init__("\n".join(self.problems))


class FmuLoadError(HeliCosimError, ValueError):
    """An FMU file that cannot be used (missing, corrupt, wrong model)."""

    exit_code = 2


class BuildError(HeliCosimError):
    """Building an FMU failed."""


class CosimError(HeliCosimError, RuntimeError):
    """A co-simulation failed.  ``time`` is the communication point [s] where
    it failed, or ``None`` before the first step."""

    def __init__(self, message: str, time: float | None = None):
        self.time = time
        super().__init__(message)


class Interrupted(HeliCosimError):
    """Work stopped by SIGINT, SIGTERM or SIGHUP; exit code 128 + the signal."""

    def __init__(self, message: str, signum: int):
        self.signum = signum
        self.exit_code = 128 + int(signum)
        super().__init__(message)


class DeprecatedSpelling(UserWarning):
    """An input file uses a deprecated spelling: it is read, and
    the warning says what to write instead (the CLI prints it as a notice)."""
