"""A live glove stream: a simulated surgeon's glove played sample by sample, piece by piece.

:meth:`Surgeon.perform` records a whole session at once.  A surgeon who reacts (waits for the
robot, repeats a gesture after a bad result) decides what to do next only when the previous
piece has been played, so :class:`LiveGlove` asks its ``decide`` callback for the next piece
whenever its buffer runs dry: ``("gesture", name)``, ``("pause", allow_unintended)`` (a natural
pause of :attr:`Difficulty.pause_range_s`, possibly with an unintended movement) or
``("rest", seconds)`` (the hand still).  Every piece comes from the same simulator as the
training sessions (same morphology, style and drift, glove noise, tremor), so the stream is
what a glove on that surgeon's hand would send.  ``truth`` keeps the ground truth:
``(label, start_s, end_s)`` of every gesture and unintended movement played, and
:attr:`LiveGlove.posture` the joint angles of the sample played last (what a scene shows the
hand doing: the posture the streamed features were computed from).
"""

from __future__ import annotations

from typing import Callable, Iterator

import numpy as np

from gestures.glove.simulator import GESTURES, Surgeon

__all__ = ["LiveGlove"]


class LiveGlove:
    """Stream a :class:`Surgeon`'s glove features at the glove rate; see the module docstring."""

    def __init__(self, surgeon: Surgeon, decide: Callable[[float], tuple]) -> None:
        self.surgeon = surgeon
        self.decide = decide
        self.rate_hz = surgeon.difficulty.rate_hz
        self.truth: list[tuple[str, float, float]] = []
        self._buffer = np.zeros((0, 0))
        self._angles = np.zeros((0, 5, 4))
        self.posture: np.ndarray | None = None   # (5, 4) joint angles [rad] of the last sample played
        self._k = 0            # index of the next sample of the whole stream
        self._start = 0        # stream index of the buffer's first sample

    @property
    def time(self) -> float:
        """Stream time of the next sample [s]."""
        return self._k / self.rate_hz

    def _next_piece(self) -> None:
        s = self.surgeon
        kind, arg = self.decide(self.time)
        events = []
        if kind == "gesture":
            if arg not in GESTURES:
                raise ValueError(f"unknown gesture {arg!r}")
            traj = s._gesture(arg)
            events.append((arg, 0, len(traj)))
        elif kind == "pause":
            traj, twitch = s._pause(bool(arg))
            if twitch is not None:
                events.append(("unintended", twitch[0], twitch[1]))
        elif kind == "rest":
            traj = np.zeros((max(int(round(float(arg) * self.rate_hz)), 1), 5, 4))
        else:
            raise ValueError(f"unknown piece {kind!r}")
        rec = s._record(traj, [])
        self._start = self._k
        self._buffer = rec.features
        self._angles = rec.angles
        for label, a, b in events:
            self.truth.append((label, (self._k + a) / self.rate_hz, (self._k + b) / self.rate_hz))

    def samples_until(self, t: float) -> Iterator[tuple[float, np.ndarray]]:
        """Every sample with a stream time up to ``t``, as ``(time, features)``."""
        while self.time <= t:
            if self._k - self._start >= len(self._buffer):
                self._next_piece()
                continue
            sample = self._buffer[self._k - self._start]
            self.posture = self._angles[self._k - self._start]
            ts = self.time
            self._k += 1
            yield ts, sample

    def truth_of(self, start: float, end: float) -> str | None:
        """The played gesture (or ``"unintended"``) overlapping ``[start, end]`` most, or None."""
        best, best_ov = None, 0.0
        for label, a, b in self.truth:
            ov = min(end, b) - max(start, a)
            if ov > best_ov:
                best, best_ov = label, ov
        return best
