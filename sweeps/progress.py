"""The progress line of a sweep on stderr: units done, failed, running, and the time left.

On a terminal the line is redrawn in place (at most ten times a second); into a file or a pipe
a full line is written at most every ``every_s`` seconds and once at the end, so a log stays
short.  The time left is the remaining units at the rate measured so far.
"""

from __future__ import annotations

import sys
import time
from typing import Any, Callable, TextIO

from sweeps.executor import Listener, Outcome


def format_duration(seconds: float | None) -> str:
    """``75`` → ``1:15``, ``3725`` → ``1:02:05``; ``None`` → ``?``."""
    if seconds is None:
        return "?"
    s = int(round(max(0.0, seconds)))
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class ProgressBar(Listener):
    """A :class:`~sweeps.executor.Listener` drawing ``[#####.....] 12/40 done, 1 failed, 2 running, ETA 1:05``.

    ``on_start(index, key)`` and ``on_unit(index, outcome)`` (optional) are called as each unit
    starts and ends, e.g. a benchmark's own per-unit lines; ``label`` starts the line; ``quiet`` draws nothing (for ``--json``) but still
    records the worker count and calls ``on_unit``.
    """

    def __init__(self, stream: TextIO | None = None, *, label: str = "sweep", width: int = 24,
                 every_s: float = 5.0, on_unit: Callable[[int, Outcome], None] | None = None,
                 on_start: Callable[[int, Any], None] | None = None,
                 clock: Callable[[], float] = time.perf_counter, quiet: bool = False) -> None:
        self.quiet = quiet
        self.stream = stream if stream is not None else sys.stderr
        self.label, self.width, self.every_s = label, width, every_s
        self.on_unit, self.on_start, self.clock = on_unit, on_start, clock
        self.tty = not quiet and bool(getattr(self.stream, "isatty", lambda: False)())
        self.total = self.workers = 0
        self.state = (0, 0, 0)
        self.t0 = self.last_draw = 0.0

    def started(self, total: int, workers: int) -> None:
        self.total, self.workers = total, workers
        self.t0 = self.clock()
        self.last_draw = -float("inf")

    def eta_s(self) -> float | None:
        done = self.state[0]
        if done == 0:
            return None
        elapsed = self.clock() - self.t0
        return elapsed / done * (self.total - done)

    def line(self) -> str:
        done, failed, running = self.state
        filled = int(self.width * done / self.total) if self.total else self.width
        bar = "#" * filled + "." * (self.width - filled)
        eta = "done" if done == self.total else f"ETA {format_duration(self.eta_s())}"
        return (f"{self.label} [{bar}] {done}/{self.total} done, {failed} failed, {running} running, "
                f"{eta} ({format_duration(self.clock() - self.t0)} elapsed, {self.workers} "
                f"worker{'s' if self.workers != 1 else ''})")

    def update(self, done: int, failed: int, running: int) -> None:
        changed = (done, failed, running) != self.state
        self.state = (done, failed, running)
        now = self.clock()
        if self.tty and (changed or now - self.last_draw >= 1.0) and now - self.last_draw >= 0.1:
            self.stream.write("\r" + self.line() + "\x1b[K")
            self.stream.flush()
            self.last_draw = now
        elif not self.tty and not self.quiet and changed and now - self.last_draw >= self.every_s:
            self._print(self.line())
            self.last_draw = now

    def unit_started(self, index: int, key: Any) -> None:
        if self.on_start is not None:
            if self.tty:
                self.stream.write("\r\x1b[K")
            self.on_start(index, key)

    def unit_done(self, index: int, outcome: Outcome) -> None:
        if not outcome.ok:
            self._print(f"{self.label}: unit {outcome.key} failed after {outcome.attempts} attempts: {outcome.error}")
        if self.on_unit is not None:
            if self.tty:
                self.stream.write("\r\x1b[K")
            self.on_unit(index, outcome)

    def retrying(self, index: int, key: Any, reason: str) -> None:
        self._print(f"{self.label}: unit {key} failed ({reason}); retrying it once")

    def _print(self, text: str) -> None:
        if self.quiet:
            return
        self.stream.write(("\r\x1b[K" if self.tty else "") + text + "\n")
        self.stream.flush()

    def finished(self) -> None:
        self._print(self.line())
