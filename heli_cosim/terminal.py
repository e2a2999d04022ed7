"""The command line's terminal plumbing: notices on stderr, the mapping of
errors and signals to one message and an exit code, streams any terminal can
show, and the end of the process.  No command lives here (see
:mod:`heli_cosim.cli`); nothing here runs a simulation.

Exit codes: 0 success, 1 the simulation (or a build) failed, 2 bad input
(scenario, run folder or FMU file), 128 + N stopped by signal N (130 SIGINT,
143 SIGTERM, 129 SIGHUP).
"""

from __future__ import annotations

import signal
import sys
from typing import Callable

from .errors import DeprecatedSpelling, HeliCosimError, InputError, Interrupted
from .interrupts import deferred_signals, exit_code, pending, raising_signals, signal_name
from .scratch import remove_process_folder

__all__ = ["EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT", "notice", "stopped", "show_notices", "run_guarded",
           "usable_streams", "end_process"]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def notice(text: str) -> None:
    """One line for the user, on stderr (stdout carries a command's results)."""
    print(text, file=sys.stderr)


def stopped(what: str) -> Interrupted:
    """The error of a command that a termination signal stopped."""
    signum = pending() or signal.SIGINT
    return Interrupted(what, signum)


_SHOW_WARNING = None  # Python's own warning display, for warnings that are not ours


def _show_notice(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings of our own (a deprecated spelling in an input file) as one notice line each;
    any other as Python shows it."""
    if issubclass(category, DeprecatedSpelling):
        print(f"notice: {message}", file=sys.stderr)
    else:
        _SHOW_WARNING(message, category, filename, lineno, file, line)


def show_notices() -> None:
    """Show our own warnings (an earlier spelling in an input file) as one notice line each, once per file and key."""
    import warnings
    warnings.simplefilter("default", DeprecatedSpelling)  # once per file and key
    if warnings.showwarning is not _show_notice:
        global _SHOW_WARNING
        _SHOW_WARNING, warnings.showwarning = warnings.showwarning, _show_notice


def run_guarded(command: Callable[[object], int], args, raising: bool = False) -> int:
    """Run ``command(args)`` under the signal guard and map what it raises to one
    message on stderr and an exit code.  ``raising``: signals interrupt it
    anywhere (a process that runs no FMU itself); otherwise they are deferred to
    safe points (see :mod:`heli_cosim.interrupts`)."""
    guard = raising_signals() if raising else deferred_signals()
    with guard as signals:
        try:
            code = command(args)
        except InputError as exc:
            for problem in exc.problems:
                print(f"error: {problem}", file=sys.stderr)
            code = EXIT_BAD_INPUT
        except Interrupted as exc:
            print(f"interrupted by {signal_name(exc.signum)}: {exc}", file=sys.stderr)
            code = exc.exit_code
        except HeliCosimError as exc:
            print(f"error: {exc}", file=sys.stderr)
            code = exc.exit_code
        except BrokenPipeError:  # `heli-cosim info X | head`: the reader has what it wanted
            import os
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            code = EXIT_OK
        except OSError as exc:  # a full disk, a folder removed under us, ...
            where = f": {exc.filename}" if exc.filename else ""
            print(f"error: {exc.strerror or exc}{where}; nothing half-written was left", file=sys.stderr)
            code = EXIT_FAILED
        except KeyboardInterrupt:
            print("interrupted: nothing half-written was left behind", file=sys.stderr)
            code = exit_code(signals.received or signal.SIGINT)
        if signals and code in (EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT):
            name = signal_name(signals.received)
            print(f"interrupted by {name}: what was finished is complete on disk", file=sys.stderr)
            code = exit_code(signals.received)
    return code


_ASCII = {"°": " deg", "±": "+-", "×": "x", "·": "*", "≤": "<=", "≥": ">=", "−": "-", "θ": "theta", "φ": "phi",
          "…": "...", "⁻": "^-", "¹": "1", "²": "2", "³": "3", "⁰": "0", "⁴": "4", "⁵": "5", "⁶": "6", "⁷": "7",
          "⁸": "8", "⁹": "9", "Γ": "Gamma", "σ": "sigma", "γ": "gamma", "Ξ": "Xi", "’": "'", "–": "-", "—": "-"}


def _ascii_fallback(exc: UnicodeEncodeError):
    """An encoding error handler: what an ASCII (or other narrow) terminal can show of our symbols."""
    text = exc.object[exc.start:exc.end]
    return "".join(_ASCII.get(c, "?") for c in text), exc.end


def usable_streams() -> None:
    """Standard streams every message can go to: a closed one (``>&-``) goes to
    the null device, and one whose encoding cannot show a character
    (``LC_ALL=C``, ``PYTHONIOENCODING=ascii``) spells it in ASCII."""
    import codecs
    import os
    codecs.register_error("heli_cosim_ascii", _ascii_fallback)
    for name in ("stdout", "stderr"):
        stream = getattr(sys, name)
        if stream is None:  # the descriptor was closed when the process started
            setattr(sys, name, open(os.devnull, "w", encoding="utf-8"))
        elif hasattr(stream, "reconfigure"):
            try:
                stream.reconfigure(errors="heli_cosim_ascii")
            except (ValueError, OSError):  # pragma: no cover - a stream that cannot be reconfigured
                pass


def end_process(code: int) -> None:  # pragma: no cover - what entry_point ends with
    """End the process with ``code``, without the interpreter's exit-time teardown.

    pythonfmu 0.7's export library releases its static interpreter state twice
    at process exit (upstream PythonFMU #228, #229); in a Python host that has
    loaded a pythonfmu FMU the heap is then corrupt, and the process
    sometimes aborts after its work is done ("corrupted double-linked list",
    SIGABRT).  Every file is closed and every FMU freed when the command returns, so
    the process flushes its streams and ends with os._exit instead."""
    import os
    remove_process_folder()  # what atexit would do: os._exit below skips it
    try:
        sys.stdout.flush()
    except (OSError, ValueError):  # a closed pipe: the reader has gone
        pass
    try:
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    os._exit(code)
