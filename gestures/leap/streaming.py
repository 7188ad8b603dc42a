"""Leap signing as a stream: signs separated by the hand leaving the tracker's view.

A Leap-like tracker reports frames only while it sees a hand.  :class:`SignSpotter` closes a
sign when no frame has come for ``gap_s`` seconds (the hand was taken out of view; the
tracker's own dropouts last a frame or two, far less) and recognises it: a sign whose palm
travels more than ``travel_mm`` or turns more than ``turn_deg`` from its first frame is a
dynamic gesture (given to ``gesture_recogniser`` over :func:`~gestures.leap.features.gesture_features`),
any other is a static posture (``posture_recogniser`` over
:func:`~gestures.leap.features.posture_features`).  Because a gap is only seen when the next
frame arrives, a stream ends with :meth:`SignSpotter.flush` (or a later sample), and an
event's latency counts the ``gap_s`` wait.

:func:`simulate_signing` makes such a stream from the simulator's postures and gestures.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from gestures.base import GestureEvent, Segment, StreamingFrontEnd, check_sequence
from gestures.errors import NotFittedError, TimestampError, TrainingDataError
from gestures.leap.features import gesture_features, posture_features
from gestures.leap.simulator import (DIFFICULTY, GESTURES, N_CHANNELS, POSTURES, LeapDifficulty,
                                     simulate_gesture, simulate_posture)

__all__ = ["SignSpotter", "Signing", "simulate_signing"]


def _turn_deg(frames: np.ndarray) -> float:
    """Largest angle (degrees) of the palm normal or direction from their first-frame values."""
    worst = 0.0
    for cols in (slice(3, 6), slice(6, 9)):
        v = frames[:, cols] / np.maximum(np.linalg.norm(frames[:, cols], axis=1, keepdims=True), 1e-9)
        worst = max(worst, float(np.degrees(np.arccos(np.clip(v @ v[0], -1.0, 1.0)).max())))
    return worst


class SignSpotter(StreamingFrontEnd):
    """Cut a Leap stream at tracking gaps; recognise each sign as a posture or a dynamic gesture.

    Parameters
    ----------
    posture_recogniser, gesture_recogniser: fitted recognisers over posture and gesture
        features (either may be ``None``: that kind of sign is then not recognised).
    gap_s: seconds without a frame that end a sign.
    travel_mm, turn_deg: palm travel or turn beyond which a sign is a dynamic gesture.
    min_frames: signs with fewer frames are ignored (a glimpse of the hand).
    """

    def __init__(self, posture_recogniser=None, gesture_recogniser=None, gap_s: float = 0.25,
                 travel_mm: float = 60.0, turn_deg: float = 20.0, min_frames: int = 5):
        if posture_recogniser is None and gesture_recogniser is None:
            raise TrainingDataError("SignSpotter needs a posture recogniser, a gesture recogniser or both")
        for r in (posture_recogniser, gesture_recogniser):
            if r is not None and not hasattr(r, "classes_"):
                raise NotFittedError(f"{type(r).__name__} is not fitted: fit it before streaming")
        if not (gap_s > 0 and travel_mm > 0 and turn_deg > 0):
            raise TrainingDataError(f"gap_s, travel_mm and turn_deg must be positive, got {gap_s}, "
                                    f"{travel_mm}, {turn_deg}")
        if int(min_frames) < 2:
            raise TrainingDataError(f"min_frames must be at least 2, got {min_frames}")
        self.posture_recogniser, self.gesture_recogniser = posture_recogniser, gesture_recogniser
        self.gap_s, self.travel_mm, self.turn_deg = float(gap_s), float(travel_mm), float(turn_deg)
        self.min_frames = int(min_frames)
        self.reset()

    def reset(self) -> None:
        self._frames: list[np.ndarray] = []
        self._times: list[float] = []
        self._n = 0
        self._start_index = 0
        self._last_t: float | None = None

    def push(self, t: float, sample) -> list[GestureEvent]:
        frame = check_sequence(np.asarray(sample, dtype=float).reshape(1, -1), N_CHANNELS, what="Leap frame")[0]
        t = float(t)
        if not np.isfinite(t):
            raise TimestampError("timestamp is NaN or infinite")
        if self._last_t is not None and t <= self._last_t:
            raise TimestampError(f"timestamp {t} does not increase (last {self._last_t})")
        events = []
        if self._times and t - self._times[-1] >= self.gap_s:
            events = self._close(now=self._times[-1] + self.gap_s)
        if not self._frames:
            self._start_index = self._n
        self._frames.append(frame)
        self._times.append(t)
        self._last_t = t
        self._n += 1
        return events

    def flush(self) -> list[GestureEvent]:
        return self._close(now=self._times[-1] + self.gap_s) if self._times else []

    def _close(self, now: float) -> list[GestureEvent]:
        frames, times = np.asarray(self._frames), self._times
        self._frames, self._times = [], []
        if len(frames) < self.min_frames:
            return []
        t0 = time.perf_counter()
        travel = float(np.linalg.norm(frames[:, :3] - frames[0, :3], axis=1).max())
        dynamic = travel > self.travel_mm or _turn_deg(frames) > self.turn_deg
        model = self.gesture_recogniser if dynamic else self.posture_recogniser
        if model is None:
            return []
        feats = gesture_features(frames) if dynamic else posture_features(frames)
        proba = model.predict_proba([feats])[0]
        k = int(np.argmax(proba))
        label = model.classes_[k]
        label = label.item() if hasattr(label, "item") else label
        compute = time.perf_counter() - t0
        seg = Segment(self._start_index, self._start_index + len(frames), times[0], times[-1])
        return [GestureEvent(label=label, confidence=float(proba[k]), start=times[0], end=times[-1],
                             latency=now - times[-1] + compute, segment=seg,
                             details={"kind": "gesture" if dynamic else "posture", "travel_mm": travel,
                                      "compute_s": compute})]


@dataclass(frozen=True)
class Signing:
    """A stream of signs: frames ``(N, 72)``, their times, and per sign (label, kind, t0, t1)."""

    frames: np.ndarray
    times: np.ndarray
    truth: list[tuple[str, str, float, float]]


def simulate_signing(signs, user: int, session: int, seed: int = 0, out_of_view_s: tuple[float, float] = (0.5, 1.0),
                     difficulty: LeapDifficulty = DIFFICULTY) -> Signing:
    """``signs`` (posture and gesture names) one after another by ``user``, the hand taken out of
    view for ``out_of_view_s`` (uniform range, s) between them; ``session`` picks the repetitions."""
    rng = np.random.default_rng([seed, user, session, 41])
    frames, times, truth, t = [], [], [], 0.0
    for i, sign in enumerate(signs):
        rep = 1000 + 100 * session + i     # never a repetition a training set draws (0, 1, 2, ...)
        if sign in POSTURES:
            rec, kind = simulate_posture(sign, user, rep, seed, difficulty), "posture"
        elif sign in GESTURES:
            rec, kind = simulate_gesture(sign, user, rep, seed, difficulty), "gesture"
        else:
            from gestures.errors import UnknownGestureError
            raise UnknownGestureError(f"unknown sign {sign!r}; known: {', '.join(POSTURES + GESTURES)}")
        ts = rec.times - rec.times[0] + t
        frames.append(rec.frames)
        times.append(ts)
        truth.append((sign, kind, float(ts[0]), float(ts[-1])))
        t = float(ts[-1]) + float(rng.uniform(*out_of_view_s))
    return Signing(np.concatenate(frames), np.concatenate(times), truth)
