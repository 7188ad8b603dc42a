"""Online start and end detection by still frames (seed 003 §IV.B), as a streaming front end.

A gesture starts when the body moves after at least ``still_frames`` still frames and ends
when it has been still again for ``still_frames`` frames (seed 003: 25 frames at 30 Hz).  A
frame is still when every joint's speed is below ``still_speed``; a joint's speed is its
displacement over the last ``velocity_lag`` frames divided by the time they span (a one-frame
difference of tracker positions is mostly noise).  The stretch between start and end, framed
by ``margin`` still frames, is given to a fitted recogniser.

Limitation of the rule itself: a gesture that holds a pose for ``still_frames`` frames or more
(an arm held out sideways for a slow user) ends there, and its second half is spotted as
another gesture; ``bench skeleton`` counts these as false alarms.

Works for any sensor: ``point_dims`` channels form one point (3 for a skeleton's joints, 1 to
treat every channel on its own), and the speed threshold is in the channels' unit per second.
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np

from gestures.base import GestureEvent, Segment, StreamingFrontEnd, check_sequence
from gestures.errors import FeatureCountError, NotFittedError, TimestampError, TrainingDataError

__all__ = ["StillnessSpotter"]


class StillnessSpotter(StreamingFrontEnd):
    """Spot gestures between still stretches and recognise each with ``recogniser``.

    Parameters
    ----------
    recogniser: a fitted :class:`~gestures.base.SequenceRecogniser` over the same frames.
    still_frames: still frames that close a gesture (and must precede one).
    still_speed: largest speed (channel units per second) of a still point.
    point_dims: channels per point (3: x, y, z of a joint).
    velocity_lag: frames over which a point's speed is measured.
    margin: still frames kept on either side of a spotted gesture.
    min_frames / max_frames: moving stretches shorter than ``min_frames`` are ignored; one
        longer than ``max_frames`` is closed and recognised there.
    """

    def __init__(self, recogniser, still_frames: int = 25, still_speed: float = 0.3, point_dims: int = 3,
                 velocity_lag: int = 5, margin: int = 3, min_frames: int = 10, max_frames: int = 600):
        if not hasattr(recogniser, "n_channels_"):
            raise NotFittedError("StillnessSpotter needs a fitted recogniser")
        for name, v in (("still_frames", still_frames), ("point_dims", point_dims),
                        ("velocity_lag", velocity_lag), ("min_frames", min_frames)):
            if int(v) < 1:
                raise TrainingDataError(f"{name} must be at least 1, got {v}")
        if margin < 0 or max_frames < min_frames:
            raise TrainingDataError("margin must be >= 0 and max_frames >= min_frames")
        if not still_speed > 0:
            raise TrainingDataError(f"still_speed must be positive, got {still_speed}")
        if recogniser.n_channels_ % point_dims:
            raise FeatureCountError(f"{recogniser.n_channels_} channels do not split into points of {point_dims}")
        self.recogniser = recogniser
        self.still_frames = int(still_frames)
        self.still_speed = float(still_speed)
        self.point_dims = int(point_dims)
        self.velocity_lag = int(velocity_lag)
        self.margin = int(margin)
        self.min_frames = int(min_frames)
        self.max_frames = int(max_frames)
        self.reset()

    def reset(self) -> None:
        self._n = 0                       # samples seen
        self._times: deque = deque(maxlen=self.velocity_lag + self.margin + 2)
        self._recent: deque = deque(maxlen=self.velocity_lag + self.margin + 2)
        self._still_run = 0               # consecutive still frames so far
        self._armed = False               # enough stillness seen for a gesture to start
        self._active: list | None = None  # frames of the gesture being recorded
        self._active_times: list = []
        self._start_index = 0

    # -- the stream ---------------------------------------------------------------------------
    def _is_still(self, frame: np.ndarray, t: float) -> bool:
        if len(self._recent) <= self.velocity_lag:
            return True
        old, t_old = self._recent[-1 - self.velocity_lag], self._times[-1 - self.velocity_lag]
        d = (frame - old).reshape(-1, self.point_dims)
        speed = np.linalg.norm(d, axis=1) / max(t - t_old, 1e-9)
        return bool(np.all(speed < self.still_speed))

    def push(self, t: float, sample) -> list[GestureEvent]:
        frame = check_sequence(np.asarray(sample, dtype=float).reshape(1, -1), self.recogniser.n_channels_,
                               what="sample")[0]
        t = float(t)
        if not np.isfinite(t):
            raise TimestampError("timestamp is NaN or infinite")
        if self._times and t <= self._times[-1]:
            raise TimestampError(f"timestamp {t} does not increase (last {self._times[-1]})")
        still = self._is_still(frame, t)
        events: list[GestureEvent] = []
        if self._active is None:
            if not still and self._armed:
                # the motion began up to velocity_lag frames ago: keep those and the margin
                back = min(len(self._recent), self.velocity_lag + self.margin)
                self._active = list(self._recent)[-back:] if back else []
                self._active_times = list(self._times)[-back:] if back else []
                self._start_index = self._n - back
                self._still_run = 0
            else:
                self._still_run = self._still_run + 1 if still else 0
                self._armed = self._armed or self._still_run >= self.still_frames
        if self._active is not None:
            self._active.append(frame)
            self._active_times.append(t)
            self._still_run = self._still_run + 1 if still else 0
            moving = len(self._active) - self._still_run
            if self._still_run >= self.still_frames or len(self._active) >= self.max_frames:
                keep = len(self._active) - max(0, self._still_run - self.margin)
                if moving >= self.min_frames:
                    events.append(self._recognise(keep, t))
                self._active = None
                self._armed = self._still_run >= self.still_frames
        self._recent.append(frame)
        self._times.append(t)
        self._n += 1
        return events

    def flush(self) -> list[GestureEvent]:
        events = []
        if self._active is not None and len(self._active) - self._still_run >= self.min_frames:
            events.append(self._recognise(len(self._active), self._active_times[-1]))
        self._active = None
        return events

    def _recognise(self, n: int, now: float) -> GestureEvent:
        t0 = time.perf_counter()
        frames = np.asarray(self._active[:n])
        proba = self.recogniser.predict_proba([frames])[0]
        k = int(np.argmax(proba))
        compute = time.perf_counter() - t0
        times = self._active_times[:n]
        dt = times[-1] - times[-2] if n > 1 else 0.0
        # the gesture ended where the closing still stretch began
        moving_end = self._active_times[len(self._active) - self._still_run - 1] if self._still_run else times[-1]
        seg = Segment(self._start_index, self._start_index + n, times[0], times[-1] + dt)
        return GestureEvent(label=self.recogniser.classes_[k].item() if hasattr(self.recogniser.classes_[k], "item")
                            else self.recogniser.classes_[k], confidence=float(proba[k]), start=times[0],
                            end=moving_end, latency=now - moving_end + compute, segment=seg,
                            details={"proba": proba.tolist(), "compute_s": compute})
