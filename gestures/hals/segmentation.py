"""Gesture segmentation by feature energy (seed 000 eq. (6)).

Eq. (6) averages the squared features over one second.  Applied to the raw features it would
measure the hand's *posture* (a still, half-closed hand has large q_ij), not movement, so we
read f_x as the feature minus its mean over the same window: b_x is then the windowed variance,
zero for a still hand whatever its posture.  A recording starts when the energy b_x of any
feature exceeds its threshold eps_x and ends when all energies have stayed below them for
``hold_s`` (0.35 s bridges the still instant between two pinches of one gesture); a segment
longer than ``max_length_s`` is cut (the paper's maximum time frame) and one shorter than
``min_length_s`` is dropped as a blip.

The thresholds eps_x are found automatically from a rest recording (the hand still in the
glove): ``threshold_factor`` times the largest energy seen at rest.  The window defaults to
half a second rather than the paper's one second so two gestures separated by a one-second
pause come out as two segments; pass ``window_s=1.0`` for the paper's value.
"""

from __future__ import annotations

import numpy as np

from gestures.base import Segment
from gestures.errors import EmptyLibraryError, GestureError
from gestures.hals.validation import as_frame, as_sequence

__all__ = ["EnergySegmenter", "Segment", "window_energy", "column_variance"]


def window_energy(x: np.ndarray, window: int) -> np.ndarray:
    """b_x of eq. (6) at every sample: variance of each feature over the trailing window."""
    x = np.asarray(x, dtype=float)
    c1 = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), x]), axis=0)
    c2 = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), x * x]), axis=0)
    idx = np.arange(1, len(x) + 1)
    lo = np.maximum(idx - window, 0)
    n = (idx - lo)[:, None]
    mean = (c1[idx] - c1[lo]) / n
    return np.maximum((c2[idx] - c2[lo]) / n - mean * mean, 0.0)


def column_variance(rows: np.ndarray) -> np.ndarray:
    """``rows.var(axis=0)`` of a float64 array by the very ufunc calls numpy's ``_var`` makes
    (the sum, divided in place by the count; the deviations squared in place, summed, divided):
    the same floats, without that function's per-call checks, which cost more than the
    arithmetic on the streaming push's one window per glove sample."""
    n = rows.shape[0]
    mean = np.add.reduce(rows, axis=0, keepdims=True)
    np.true_divide(mean, n, out=mean)
    deviation = rows - mean
    np.multiply(deviation, deviation, out=deviation)
    variance = np.add.reduce(deviation, axis=0)
    return np.true_divide(variance, n, out=variance)


class EnergySegmenter:
    """Cuts a feature stream into candidate gestures; ``fit`` learns thresholds from rest."""

    def __init__(self, rate_hz: float = 75.0, window_s: float = 0.5,
                 threshold_factor: float = 3.0, max_length_s: float = 4.0,
                 min_length_s: float = 0.4, hold_s: float = 0.35):
        self.rate_hz = rate_hz
        self.window_s = window_s
        self.threshold_factor = threshold_factor
        self.max_length_s = max_length_s
        self.min_length_s = min_length_s
        self.hold_s = hold_s

    # -- parameters in samples ---------------------------------------------------------------
    @property
    def window(self) -> int:
        return max(2, int(round(self.window_s * self.rate_hz)))

    @property
    def max_length(self) -> int:
        return int(round(self.max_length_s * self.rate_hz))

    @property
    def hold(self) -> int:
        return max(1, int(round(self.hold_s * self.rate_hz)))

    @property
    def min_length(self) -> int:
        return int(round(self.min_length_s * self.rate_hz))

    def fit(self, rest) -> "EnergySegmenter":
        """Set eps_x from a recording of the still hand (at least two windows long)."""
        rest = as_sequence(rest, min_length=2 * self.window, what="rest recording")
        if self.threshold_factor <= 0 or self.max_length <= self.min_length:
            raise GestureError("threshold_factor must be > 0 and max_length_s > min_length_s")
        energy = window_energy(rest, self.window)[self.window:]
        floor = 1e-12 * (1.0 + np.abs(rest).max(axis=0)) ** 2
        self.thresholds_ = np.maximum(self.threshold_factor * energy.max(axis=0), floor)
        self.n_features_in_ = rest.shape[1]
        self.reset()
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "thresholds_"):
            raise EmptyLibraryError("the segmenter has no thresholds: fit it on a rest recording")

    def active(self, x) -> np.ndarray:
        """For each sample, whether any feature's energy exceeds its threshold."""
        self._check_fitted()
        x = as_sequence(x, self.n_features_in_, what="stream")
        return np.any(window_energy(x, self.window) > self.thresholds_, axis=1)

    def segment(self, x) -> list[Segment]:
        """All segments of a whole recording (the offline path of the training session)."""
        self._check_fitted()
        x = as_sequence(x, self.n_features_in_, what="stream")
        active = np.any(window_energy(x, self.window) > self.thresholds_, axis=1)
        self.reset()
        out = []
        for k in range(len(x)):
            seg = self._step(k, bool(active[k]))
            if seg is not None:
                out.append(seg)
        seg = self._close(len(x))
        if seg is not None:
            out.append(seg)
        self.reset()
        return out

    # -- streaming ---------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the stream seen so far."""
        # the trailing window as a ring written twice over (row i and row i + window), so the
        # window, oldest sample first, is always one contiguous slice: no array is built per
        # sample (np.asarray of a deque of rows, ~7 us of the ~45 us push), and the
        # variance is taken over the same rows in the same order as before
        n = getattr(self, "n_features_in_", None)
        self._ring = None if n is None else np.empty((2 * self.window, n))
        self._head = 0      # where the next sample is written
        self._filled = 0    # samples in the window (up to ``window``)
        self._k = 0
        self._start = None
        self._quiet = 0
        self._cut_at = -1

    @property
    def in_segment(self) -> bool:
        """Whether the stream pushed so far ends inside a movement (a segment is open)."""
        return self._start is not None

    def push(self, frame) -> Segment | None:
        """Feed one sample; returns a segment (sample indices of the stream) when one ends."""
        self._check_fitted()
        frame = as_frame(frame, self.n_features_in_)
        buf = self._window_with(frame)
        is_active = len(buf) >= 2 and bool(np.any(column_variance(buf) > self.thresholds_))
        seg = self._step(self._k, is_active)
        self._k += 1
        return seg

    def _window_with(self, frame: np.ndarray) -> np.ndarray:
        """The trailing window (``window`` rows at most, oldest first) once ``frame`` is in it."""
        w = self.window
        if self._ring is None or self._ring.shape[1] != frame.shape[0]:
            self._ring = np.empty((2 * w, frame.shape[0]))
        i = self._head
        self._ring[i] = frame
        self._ring[i + w] = frame
        self._head = (i + 1) % w
        if self._filled < w:
            self._filled += 1
            return self._ring[:self._filled]   # not yet wrapped: rows 0 … i
        return self._ring[self._head:self._head + w]

    def flush(self) -> Segment | None:
        """End of stream: close a segment still open."""
        seg = self._close(self._k)
        return seg

    def _step(self, k: int, is_active: bool) -> Segment | None:
        # The trailing window sees a movement as soon as it starts and keeps seeing it for up to
        # one window after it stops; the segment is therefore shifted back by half a window.
        half = self.window // 2
        if self._start is None:
            if is_active:
                # Right after a cut at the maximum length the movement simply goes on.
                self._start = k if self._cut_at == k else max(k - half, 0)
                self._quiet = 0
            return None
        if is_active:
            self._quiet = 0
        else:
            self._quiet += 1
        if self._quiet >= self.hold:
            return self._close(k - self._quiet + 1 - half)
        if k + 1 - self._start >= self.max_length:
            seg = self._segment(self._start, k + 1, truncated=True)
            self._start = None
            self._cut_at = k + 1
            return seg if len(seg) >= self.min_length else None
        return None

    def _segment(self, start: int, end: int, truncated: bool = False) -> Segment:
        """Samples ``[start, end)``; times in seconds from the first sample at ``rate_hz``."""
        return Segment(start, end, start / self.rate_hz, end / self.rate_hz, truncated)

    def _close(self, stop: int) -> Segment | None:
        if self._start is None:
            return None
        seg = self._segment(self._start, max(stop, self._start + 1))
        self._start = None
        self._quiet = 0
        return seg if len(seg) >= self.min_length else None
