"""Streaming front end: frames one at a time in, recognised-gesture events out.

Each frame goes through an optional feature function (e.g. ``glove_features`` for raw glove
transforms), the energy segmenter of eq. (6) and, when a segment ends, the recogniser
(a :class:`GestureLibrary` or an :class:`OnlineRecogniser`).  An event carries the gesture, the
CI, start and end timestamps (seconds from the first frame, or the caller's clock) and whether
it is a bad result.  A frame that is rejected (NaN, wrong size) raises and changes nothing.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from gestures.errors import FeatureSetMismatchError
from gestures.hals.dynamic import OnlineRecogniser
from gestures.hals.library import GestureLibrary
from gestures.hals.segmentation import EnergySegmenter
from gestures.hals.validation import as_frame


@dataclass
class GestureEvent:
    """One recognised gesture in the stream."""

    label: str
    confidence: float
    t_start: float
    t_end: float
    start: int             # sample indices [start, stop) in the stream
    stop: int
    status: str            # "pending"/"ok" or "bad"
    reason: str = ""
    log_likelihoods: dict = field(default_factory=dict)
    recognise_s: float = 0.0   # wall time of the recogniser call (with an OnlineRecogniser it
                               # includes confirming the previous record's update)


class StreamingRecogniser:
    """Feed ``push(frame)``; collect :class:`GestureEvent` lists."""

    def __init__(self, recogniser, segmenter: EnergySegmenter, features=None,
                 valid_gestures=None):
        library = recogniser.library if isinstance(recogniser, OnlineRecogniser) else recogniser
        if not isinstance(library, GestureLibrary):
            raise TypeError("recogniser must be a GestureLibrary or an OnlineRecogniser")
        library._check_fitted()
        segmenter._check_fitted()
        if segmenter.n_features_in_ != library.n_features_in_:
            raise FeatureSetMismatchError(
                f"segmenter thresholds are for {segmenter.n_features_in_} features, the library "
                f"for {library.n_features_in_}")
        self.recogniser = recogniser
        self.library = library
        self.segmenter = segmenter
        self.features = features
        self.valid_gestures = valid_gestures
        self.segmenter.reset()
        self._frames = deque(maxlen=segmenter.max_length + segmenter.window + 2)
        self._times = deque(maxlen=self._frames.maxlen)
        self._k = 0

    def push(self, frame, t: float | None = None) -> list[GestureEvent]:
        """One frame in; the events of segments that ended at this frame out."""
        x = self.features(np.asarray(frame)) if self.features is not None else frame
        x = as_frame(x, self.library.n_features_in_)
        segment = self.segmenter.push(x)
        self._frames.append(x)
        self._times.append(self._k / self.segmenter.rate_hz if t is None else float(t))
        self._k += 1
        return [] if segment is None else self._recognise(segment)

    def flush(self) -> list[GestureEvent]:
        """End of stream: recognise a segment still open."""
        segment = self.segmenter.flush()
        return [] if segment is None else self._recognise(segment)

    def _recognise(self, segment) -> list[GestureEvent]:
        first = self._k - len(self._frames)
        lo, hi = max(segment.start, first), min(segment.stop, self._k)
        if hi - lo < self.library.min_length:
            return []
        record = np.asarray(list(self._frames)[lo - first:hi - first])
        tic = time.perf_counter()
        if isinstance(self.recogniser, OnlineRecogniser):
            outcome = self.recogniser.recognise(record, self.valid_gestures)
            rec, status, reason = outcome.recognition, outcome.status, outcome.reason
        else:
            rec = self.recogniser.recognise(record)
            status, reason = "ok", ""
            if self.valid_gestures is not None and rec.label not in self.valid_gestures:
                status, reason = "bad", f"{rec.label} is not valid in the current stage"
        elapsed = time.perf_counter() - tic
        times = list(self._times)
        return [GestureEvent(rec.label, rec.confidence, times[lo - first], times[hi - 1 - first],
                             lo, hi, status, reason, dict(rec.log_likelihoods), elapsed)]
