"""One progress line on stderr, shown only on a terminal and only once the
work has taken more than about a second."""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """``update(done, total, note="")`` redraws ``[####   ]  42.0%  ETA 3 s  note``.

    Parameters
    ----------
    enabled : False shows nothing (``--quiet``); output also stays off when
        stderr is not a terminal.
    delay : seconds before the first line is drawn [s].
    """

    def __init__(self, enabled: bool = True, delay: float = 1.0):
        self.enabled = enabled and sys.stderr.isatty()
        self.delay = delay
        self.start = time.perf_counter()
        self.shown = False

    def update(self, done: int, total: int, note: str = "") -> None:
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        if elapsed < self.delay and done < total:
            return
        frac = done / total if total else 1.0
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        sys.stderr.write(f"\r[{'#' * int(30 * frac):<30}] {100 * frac:5.1f}%  ETA {eta:5.1f} s  {note}")
        self.shown = True
        if done >= total:
            self.close()

    __call__ = update  # the master's progress callback is (done, total)

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")
            self.shown = False
