"""Streaming front end of the glove library: samples one at a time in, gesture events out.

Each sample goes through an optional feature function (e.g. ``glove_features`` for raw glove
transforms), the energy segmenter of eq. (6) and, when a segment ends, the recogniser
(a :class:`GestureLibrary` or an :class:`OnlineRecogniser`).  Every event is a
:class:`gestures.base.GestureEvent`: the gesture, the CI of eq. (9) as ``confidence``, the stream
times of the segment's first and last samples as ``start`` and ``end``, ``latency`` the delay
from the segment's end to the event (the recogniser's wall time), the :class:`Segment`, and in
``details``: ``status`` ("pending"/"ok" or "bad"), ``reason``, ``log_likelihoods`` (gesture ->
log P), ``symbols`` (the record's encoded tags, what the online update of eq. (10)-(11) needs)
and ``recognise_s`` (wall time of the recogniser call; with an OnlineRecogniser it
includes confirming the previous record's update).  A sample that is rejected (NaN, wrong
size) raises and changes nothing.

``follow_rest=True`` (for a library calibrated with the surgeon's rest recording) keeps the
library's thresholds on the day's hand: every frame the segmenter sees no movement in is given to
a :class:`gestures.hals.day_shift.DayShift` (the median of the last ``rest_window`` of them), which
moves the thresholds once a second of rest, so that the next segment is recognised on the day's
hand.  The library is then changed in place.
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np

from gestures.base import GestureEvent, Segment, StreamingFrontEnd
from gestures.errors import FeatureSetMismatchError
from gestures.hals.day_shift import DEFAULT_REST_WINDOW, DayShift
from gestures.hals.dynamic import OnlineRecogniser
from gestures.hals.library import GestureLibrary
from gestures.hals.segmentation import EnergySegmenter
from gestures.hals.validation import as_frame

__all__ = ["StreamingRecogniser"]


class StreamingRecogniser(StreamingFrontEnd):
    """Feed ``push(t, sample)``; collect :class:`GestureEvent` lists."""

    def __init__(self, recogniser, segmenter: EnergySegmenter, features=None,
                 valid_gestures=None, follow_rest: bool = False, rest_window: int = DEFAULT_REST_WINDOW):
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
        self.day_shift = DayShift(library, rest_window) if follow_rest else None
        self._frames = deque(maxlen=segmenter.max_length + segmenter.window + 2)
        self._times = deque(maxlen=self._frames.maxlen)
        self.reset()

    def reset(self) -> None:
        """A new stream: forget the samples and any open segment."""
        self.segmenter.reset()
        self._frames.clear()
        self._times.clear()
        self._k = 0

    def push(self, t: float, sample) -> list[GestureEvent]:
        """One sample taken at stream time ``t`` (seconds) in; the events of segments that
        ended at this sample out."""
        x = self.features(np.asarray(sample)) if self.features is not None else sample
        x = as_frame(x, self.library.n_features_in_)
        t = float(t)
        segment = self.segmenter.push(x)
        self._frames.append(x)
        self._times.append(t)
        self._k += 1
        if self.day_shift is not None and segment is None and not self.segmenter.in_segment:
            self.day_shift.observe(x)
        return [] if segment is None else self._recognise(segment)

    def flush(self) -> list[GestureEvent]:
        """End of stream: recognise a segment still open."""
        segment = self.segmenter.flush()
        return [] if segment is None else self._recognise(segment)

    def _recognise(self, segment) -> list[GestureEvent]:
        first = self._k - len(self._frames)
        lo, hi = max(segment.start, first), min(segment.end, self._k)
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
        t0, t1 = times[lo - first], times[hi - 1 - first]
        return [GestureEvent(rec.label, rec.confidence, t0, t1, elapsed,
                             Segment(lo, hi, t0, t1, segment.truncated),
                             {"status": status, "reason": reason,
                              "log_likelihoods": dict(rec.log_likelihoods), "symbols": rec.symbols,
                              "recognise_s": elapsed})]
