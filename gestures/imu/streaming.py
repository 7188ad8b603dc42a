"""The streaming recogniser: push IMU samples one at a time, receive command events.

Per sample: the 9-D vector (preprocessing), its K-means symbol, the spotting features and the
network's frame label, and the two counters.  While a segment is open, every ``step`` new
frames the newest full window is scored by the lower HMMs, so that when the end counter fires
only the last window, the majority vote and one upper-HMM step remain to be done.

Bad input (documented behaviour, tested):

* a sample with NaN/inf, of the wrong shape, complex or not numeric, or a timestamp that is not
  a real number or does not increase raises
  (:class:`NonFiniteSampleError`, :class:`StreamError`, :class:`TimestampError`) and changes nothing;
* the stream's rate is judged on the mean of its last :data:`RATE_WINDOW` sample intervals,
  dropouts left out: once :data:`RATE_MIN_INTERVALS` are in, a mean more than
  :data:`RATE_TOLERANCE` (10 %) off
  the recogniser's interval raises :class:`SampleRateError` naming the stream's rate (a 120 Hz
  stream into a 150 Hz recogniser is refused within a tenth of a second, never left deaf);
* timestamp jitter is tolerated: a single interval may lie anywhere between
  :data:`MIN_INTERVAL` (0.4) and :data:`GAP_INTERVAL` (1.5) nominal intervals, so timestamps
  jittered by up to ±20 % of the interval (intervals 0.6–1.4) are neither refused nor gaps;
  a single interval shorter than 0.4 raises :class:`SampleRateError` at once;
* an interval longer than :data:`GAP_INTERVAL` (1.5) nominal intervals is a gap (at least one
  sample dropped): it resets the filters, the spotting features and the counters and
  discards an open segment, so no command is made of data with a hole; the upper layer's
  context is kept.  A :class:`StreamGap` in ``gaps`` records it.  The threshold lies halfway
  between one interval and two, so no rounding of a timestamp can make a regular stream's
  samples gaps, whatever its rate.

Rejection (false commands, issue 14): a closed segment is turned into a command only if it
holds at least ``min_strokes`` (2) strokes of its FFT stroke duration (motion without a
repeated stroke, such as a reach, drift or a sensor burst, has the segment's own length as its
fundamental), lasts at most ``max_duration_s`` (6 s; a command gesture of 2.5-4.5 cycles lasts
1-3.5 s, so continuous waving is not a command) and the command it decides for has a posterior
(or, without the upper layer, a vote share) of at least ``min_confidence`` (0.5).  A rejected
segment leaves the upper layer's context as it was and is recorded in :attr:`rejected`.  The
three values were chosen on development streams (other seeds and users than the benchmarks').

A segment rejected for too few strokes is kept as a *piece*: if the next segment opens within
``join_gap`` frames of its end, the two are one segment, decided (and judged by the same rules)
as a whole.  The network can drop out for a few frames at a stroke reversal of a new user's
wave and cut it into two segments that are each long enough not to be fragments (which the
counters join) but hold one stroke each; each alone is rejected and the gesture was lost (issue
18, development population 11's new user 0: two of the four gestures it still missed after
calibration).  Only a
rejected segment waits, so no command is delayed.  The piece's own rejection stays in
:attr:`rejected`, marked ``continued`` once the piece has been decided again with the next
segment (that decision, an event or a rejection of its own, supersedes it): count rejections
with ``not r.continued`` so that one motion is not counted twice.

Known risk of the join: the segment that continues a piece is never decided alone.  A
one-stroke fidget just before a real command (within ``join_gap`` frames of its start) is
joined to it, which could push the whole over ``max_duration_s`` or lower its confidence, and
lose a command that would have stood alone.  A probe on one session (a 130-frame piece put 20
frames before each of its 20 gestures) changed no label (19/20 right with and without); it is a
risk, not a measured loss.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from gestures.base import GestureEvent, Segment, StreamingFrontEnd
from gestures.errors import NonFiniteSampleError, SampleRateError, StreamError, TimestampError
from gestures.imu.lower_hmm import window_bounds
from gestures.imu.preprocessing import FeatureExtractor
from gestures.imu.recogniser import ImuRecogniser, decide_segment
from gestures.imu.spotting import SpotFeatures
from gestures.imu.upper_hmm import CommandFilter

__all__ = ["StreamGap", "RejectedSegment", "StreamingRecogniser"]

MIN_INTERVAL = 0.4    # x the nominal interval: a single interval shorter than this is a wrong rate
GAP_INTERVAL = 1.5    # x the nominal interval: a longer one means dropped samples (a gap)
RATE_TOLERANCE = 0.10  # the median interval may be this far (relatively) off the nominal one
RATE_WINDOW = 48       # sample intervals whose mean (dropouts left out) judges the stream's rate
RATE_MIN_INTERVALS = 24  # intervals needed before the rate is judged


@dataclass(frozen=True)
class RejectedSegment:
    """A closed segment that was not made a command (kept in ``StreamingRecogniser.rejected``).

    ``continued``: the segment was a piece (too few strokes) that the next segment continued, so
    its motion was decided again as part of that one; it is not a rejection of its own.
    """

    start: float
    end: float
    label: str
    confidence: float
    reason: str
    continued: bool = False


@dataclass(frozen=True)
class _Piece:
    """A closed segment rejected for too few strokes, kept in case the next segment continues it."""

    start: int
    end: int
    start_time: float
    symbols: list
    vectors: list
    record: int       # index of its RejectedSegment in ``StreamingRecogniser.rejected``


@dataclass(frozen=True)
class StreamGap:
    """Samples were missing; the spotting state was reset (kept in ``StreamingRecogniser.gaps``)."""

    time: float
    missing_samples: int
    discarded_segment: bool


def _real_sample(sample) -> np.ndarray:
    """The sample as a flat float array; complex, text or other non-real values are refused (a
    complex sample is not silently cut to its real part)."""
    try:
        raw = np.asarray(sample)
    except (ValueError, TypeError) as exc:
        raise StreamError(f"a sample must be 6 real numbers: {exc}") from None
    if raw.dtype.kind not in "iuf":
        kind = "complex numbers" if raw.dtype.kind == "c" else f"values of type {raw.dtype}"
        raise StreamError(f"a sample must be 6 real numbers, got {kind}; it was rejected")
    return raw.astype(float).reshape(-1)


def _real_time(t) -> float:
    if isinstance(t, (bool, np.bool_)) or not isinstance(t, (int, float, np.integer, np.floating)):
        raise TimestampError(f"a timestamp must be a real number of seconds, got {t!r}"[:200])
    return float(t)


class StreamingRecogniser(StreamingFrontEnd):
    """Feed with :meth:`push`; ``use_upper=False`` reports the lower layer's decisions only.

    Every command is a :class:`~gestures.base.GestureEvent`: ``label`` the command name,
    ``confidence`` the upper layer's posterior of it (the lower layer's vote share without one),
    ``start``/``end`` the stream times of the segment (its first sample, just after its last),
    ``latency`` the delay from the segment's end to the event on a real-time stream;
    ``details`` holds ``index`` (command index), ``posterior`` (the upper layer's posterior or
    None), ``lower_command``, ``votes``, ``detected_time`` (stream time of the sample that closed
    the segment), ``compute_s`` (wall time spent on that sample) and ``stroke_s`` (FFT stroke
    duration).  Gaps in the stream are not gestures: they are recorded in :attr:`gaps`.
    """

    def __init__(self, model: ImuRecogniser, use_upper: bool = True, min_strokes: float = 2.0,
                 max_duration_s: float = 6.0, min_confidence: float = 0.5):
        model._check_streamable()
        for name, value, low in (("min_strokes", min_strokes, 0.0), ("max_duration_s", max_duration_s, 0.0),
                                 ("min_confidence", min_confidence, 0.0)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value < low:
                raise StreamError(f"{name} must be a finite number >= {low:g}, got {value!r}")
        if min_confidence > 1.0:
            raise StreamError(f"min_confidence must lie in [0, 1], got {min_confidence!r}")
        self.min_strokes, self.max_duration_s, self.min_confidence = float(min_strokes), float(max_duration_s), float(min_confidence)
        self.model = model
        self.use_upper = use_upper and model.upper_ is not None
        # the filter's state (the posterior) belongs to this stream, not to the shared model
        self.upper = CommandFilter(model.upper_) if self.use_upper else None
        self.rate_hz = model.rate_hz
        self.features = FeatureExtractor(self.rate_hz, model.frame)
        self.spot = SpotFeatures(self.rate_hz)
        self.segmenter = model.segmenter()
        # frames a segment may reach back to: its start counter, a fragment it continues, the gap
        # (and the gap to a rejected piece before that fragment)
        self._history = deque(maxlen=model.start_threshold + model.min_length + model.end_threshold + 2 * model.join_gap)
        self.reset()

    def reset(self) -> None:
        """Forget everything, including the upper layer's context (a new session)."""
        self._reset_spotting()
        self._last_t: float | None = None
        self._intervals: deque[float] = deque(maxlen=RATE_WINDOW)
        self.frame = 0
        self.gaps: list[StreamGap] = []
        self.rejected: list[RejectedSegment] = []
        if self.upper is not None:
            self.upper.reset()

    def _reset_spotting(self) -> None:
        self.features.reset()
        self.spot.reset()
        self.segmenter.reset()
        self._history.clear()
        self._seg_sym: list[int] | None = None
        self._seg_V: list[np.ndarray] | None = None
        self._seg_t0 = 0.0
        self._seg_ll: list[np.ndarray] = []
        self._piece: _Piece | None = None      # the last segment rejected for too few strokes
        self._joined: _Piece | None = None    # the piece the open segment continues

    # -- input checks --------------------------------------------------------------------
    def _check(self, t: float, sample: np.ndarray) -> float | None:
        if sample.shape != (6,):
            raise StreamError(f"a sample must hold 6 values (ax, ay, az, wx, wy, wz), got shape {sample.shape}")
        if not np.all(np.isfinite(sample)) or not np.isfinite(t):
            raise NonFiniteSampleError(f"sample at t={t} holds NaN or infinite values; it was rejected")
        if self._last_t is None:
            return None
        dt = t - self._last_t
        if dt <= 0.0:
            raise TimestampError(f"timestamp {t} does not increase (previous {self._last_t})")
        nominal = 1.0 / self.rate_hz
        if dt < MIN_INTERVAL * nominal:
            raise SampleRateError(f"samples {dt * 1e3:.2f} ms apart (~{1.0 / dt:.0f} Hz); "
                                  f"the recogniser was trained at {self.rate_hz:g} Hz")
        recent = np.array(list(self._intervals)[1 - RATE_WINDOW:] + [dt])
        if len(recent) >= RATE_MIN_INTERVALS:
            # the mean interval, dropouts (longer than 1.5 x the median) left out: jitter of
            # the timestamps cancels in it, a few dropped samples do not move it
            regular = recent[recent <= GAP_INTERVAL * np.median(recent)]
            interval = float(regular.mean())
            if abs(interval / nominal - 1.0) > RATE_TOLERANCE:
                low, high = self.rate_hz / (1 + RATE_TOLERANCE), self.rate_hz / (1 - RATE_TOLERANCE)
                raise SampleRateError(f"the stream runs at ~{1.0 / interval:.0f} Hz (its last {len(recent)} "
                                      f"sample intervals); the recogniser was trained at {self.rate_hz:g} Hz "
                                      f"and accepts {low:.0f}-{high:.0f} Hz")
        return dt

    # -- the stream ----------------------------------------------------------------------
    def push(self, t: float, sample) -> list[GestureEvent]:
        """Process one sample taken at stream time ``t`` (seconds); returns the new events."""
        t0 = time.perf_counter()
        sample = _real_sample(sample)
        dt = self._check(_real_time(t), sample)
        # after the checks (a refused sample changes nothing, so runs no owed work either),
        # before the sample's first step; t0 above keeps its time in this sample's
        self._before_sample()
        events: list[GestureEvent] = []
        nominal = 1.0 / self.rate_hz
        if dt is not None:
            self._intervals.append(dt)
        if dt is not None and dt > GAP_INTERVAL * nominal:
            discarded = self._seg_sym is not None or self.segmenter.in_gesture
            self._reset_spotting()
            self.gaps.append(StreamGap(float(t), max(1, int(round(dt / nominal)) - 1), discarded))
        self._last_t = float(t)
        model = self.model
        v = self.features.step(sample)
        sym = int(model.lower_.symbols(v)[0])
        label = model.spotter_.predict_frame(self.spot.step(sample))
        self._history.append((sym, v, float(t)))
        was_open = self.segmenter.in_gesture
        closed = self.segmenter.step(label, self.frame)
        if not was_open and self.segmenter.in_gesture:
            # the segment began start_threshold frames ago (or where the fragment it continues
            # began): those frames are in the history
            first = self.frame - len(self._history) + 1
            piece = self._piece
            self._joined = None
            if piece is not None and 0 <= self.segmenter.start - piece.end <= model.join_gap \
                    and piece.end >= first:
                # it continues a piece rejected for too few strokes: one gesture the network cut
                # in two, both pieces long enough not to be fragments; decided as a whole
                back = list(self._history)[piece.end - first:]
                self._seg_sym = piece.symbols + [h[0] for h in back]
                self._seg_V = piece.vectors + [h[1] for h in back]
                self._seg_t0 = piece.start_time
                self._joined = piece
            else:
                back = list(self._history)[max(0, self.segmenter.start - first):]
                self._seg_sym = [h[0] for h in back]
                self._seg_V = [h[1] for h in back]
                self._seg_t0 = back[0][2]
            self._seg_ll = []
        elif was_open and self._seg_sym is not None:
            self._seg_sym.append(sym)
            self._seg_V.append(v)
        if self._seg_sym is not None and self.segmenter.in_gesture:
            # score every full window (``step`` apart) as soon as its last frame is in.  When the
            # segment continues a piece, the piece's windows are all scored here, in the sample that
            # opens it: that cost is in no event's compute_s (which is the closing sample's), though
            # a real-time stream waits for it too
            w, st = model.lower_.window, model.lower_.step
            while len(self._seg_ll) * st + w <= len(self._seg_sym):
                a = len(self._seg_ll) * st
                self._seg_ll.append(model.lower_.window_log_likelihoods(np.array(self._seg_sym[a:a + w])))
        if closed is not None:
            self._piece = None    # decided now, alone or with the segment it continued
        if closed is not None and self._seg_sym is not None:
            joined = self._joined
            if joined is not None:
                closed = Segment(joined.start, closed.end, detected=closed.detected)
                self._joined = None
                # the piece is decided again, within this segment: its rejection is superseded
                self.rejected[joined.record] = replace(self.rejected[joined.record], continued=True)
            event = self._decide(closed, t, t0)
            if event is not None:
                events.append(event)
        if not self.segmenter.in_gesture and closed is None and was_open:
            self._seg_sym = None  # a segment shorter than min_length was dropped
            self._joined = None   # (the piece waits on: the fragment may become a segment)
        if self._piece is not None and self.segmenter.earliest_start is None \
                and self.frame - self._piece.end > model.join_gap + model.start_threshold:
            self._piece = None    # no segment (nor a fragment of one) opened near enough to continue it
        self.frame += 1
        return events

    def _before_sample(self) -> None:
        """Work owed from an earlier sample, done first in this one (inside its compute time);
        the plain stream owes none (see the adaptive stream)."""

    def _too_few_strokes(self, duration: float, stroke_s) -> bool:
        return bool(stroke_s is not None and np.isfinite(stroke_s) and stroke_s > 0
                    and duration / stroke_s < self.min_strokes - 1e-9)

    def _rejection(self, duration: float, stroke_s, confidence: float) -> str | None:
        """Why a closed segment is not a command, or None."""
        if self._too_few_strokes(duration, stroke_s):
            return f"{duration / stroke_s:.1f} strokes, fewer than {self.min_strokes:g}"
        if duration > self.max_duration_s:
            return f"{duration:.1f} s long, longer than {self.max_duration_s:g} s"
        if confidence < self.min_confidence:
            return f"confidence {confidence:.2f} below {self.min_confidence:g}"
        return None

    def _decide(self, seg: Segment, t: float, t0: float) -> GestureEvent | None:
        model = self.model
        lower = model.lower_
        length = seg.end - seg.start
        symbols = np.array(self._seg_sym[:length])
        V = np.array(self._seg_V[:length])
        bounds = window_bounds(length, lower.window, lower.step)
        # windows scored while the segment was open, in order, then whatever is still missing
        scored = self._seg_ll[: sum(1 for a, b in bounds if b - a == lower.window and a % lower.step == 0)]
        rest = bounds[len(scored):]
        ll = scored + [lower.window_log_likelihoods(symbols[a:b]) for a, b in rest]
        belief = None if self.upper is None else self.upper.belief.copy()
        dec = decide_segment(model, symbols, V, seg, np.array(ll), upper=self.upper)
        start_time = self._seg_t0
        end_time = start_time + length / self.rate_hz
        self._seg_sym = None
        self._seg_V = None
        self._seg_ll = []
        cmd = dec.upper if dec.upper is not None else dec.lower
        confidence = float(dec.posterior[cmd]) if dec.posterior is not None else float(dec.votes[cmd])
        reason = self._rejection(end_time - start_time, dec.stroke_s, confidence)
        if reason is not None and self._too_few_strokes(end_time - start_time, dec.stroke_s):
            self._piece = _Piece(seg.start, seg.end, start_time, symbols.tolist(), list(V), len(self.rejected))
        if reason is not None:
            if belief is not None:
                self.upper.belief = belief   # a rejected segment is no context for the next one
            self.rejected.append(RejectedSegment(start_time, end_time, model.commands[cmd], confidence, reason))
            return None
        compute_s = time.perf_counter() - t0
        return GestureEvent(
            label=model.commands[cmd], confidence=confidence, start=start_time, end=end_time,
            latency=float(t) - end_time + compute_s,
            segment=Segment(seg.start, seg.end, start_time, end_time, detected=seg.detected),
            details=dict(index=cmd, posterior=dec.posterior, lower_command=model.commands[dec.lower],
                         votes=dec.votes, detected_time=float(t), compute_s=compute_s, stroke_s=dec.stroke_s),
        )

    def run(self, timestamps, samples) -> list[GestureEvent]:
        """Push a whole recording (then :meth:`flush`); returns all events."""
        events = []
        for t, x in zip(timestamps, samples):
            events.extend(self.push(t, x))
        return events + self.flush()
