"""Energy segmentation (eq. (6)) with thresholds from a rest recording and a maximum length."""

import numpy as np
import pytest

from gestures.errors import EmptyLibraryError, FeatureCountError, InvalidSampleError
from gestures.hals.segmentation import EnergySegmenter, window_energy


def stream_with_bumps(rng, bumps, n=600, d=3, noise=0.01):
    x = rng.normal(0, noise, size=(n, d)) + np.array([1.0, -2.0, 5.0])  # posture offset
    for a, b, ch in bumps:
        x[a:b, ch] += np.sin(np.linspace(0, np.pi, b - a)) ** 2
    return x


def test_window_energy_is_the_windowed_variance_of_eq6():
    x = np.array([[1.0], [3.0], [5.0], [7.0]])
    e = window_energy(x, 2)
    # windows: [1] -> 0, [1,3] -> 1, [3,5] -> 1, [5,7] -> 1
    assert np.allclose(e[:, 0], [0.0, 1.0, 1.0, 1.0])


def test_thresholds_come_from_rest_and_segments_cover_the_movements():
    rng = np.random.default_rng(0)
    seg = EnergySegmenter(rate_hz=50, window_s=0.2, min_length_s=0.2, max_length_s=3.0,
                          hold_s=0.3).fit(rng.normal(0, 0.01, size=(500, 3)))
    assert seg.thresholds_.shape == (3,)
    assert np.all(seg.thresholds_ < 0.01 ** 2 * 10)   # ~ a few noise variances
    x = stream_with_bumps(rng, [(100, 160, 0), (300, 380, 2)])
    segs = seg.segment(x)
    assert len(segs) == 2
    for s, (a, b) in zip(segs, [(100, 160), (300, 380)]):
        overlap = min(s.end, b) - max(s.start, a)
        assert overlap > 0.7 * (b - a) and abs(s.start - a) < 15 and abs(s.end - b) < 15


def test_streaming_push_gives_the_offline_segments():
    rng = np.random.default_rng(1)
    seg = EnergySegmenter(rate_hz=50, window_s=0.2, min_length_s=0.2, hold_s=0.3).fit(
        rng.normal(0, 0.01, size=(500, 3)))
    x = stream_with_bumps(rng, [(50, 120, 1), (200, 230, 0), (400, 470, 2)])
    offline = [(s.start, s.end) for s in seg.segment(x)]
    online = []
    for frame in x:
        s = seg.push(frame)
        if s is not None:
            online.append((s.start, s.end))
    s = seg.flush()
    if s is not None:
        online.append((s.start, s.end))
    assert online == offline and len(online) == 3


def test_maximum_length_cuts_and_minimum_length_drops():
    rng = np.random.default_rng(2)
    seg = EnergySegmenter(rate_hz=50, window_s=0.2, min_length_s=0.4, max_length_s=1.0,
                          hold_s=0.3).fit(rng.normal(0, 0.01, size=(500, 2)))
    x = rng.normal(0, 0.01, size=(400, 2))
    x[50:250, 0] += np.sin(np.linspace(0, 12 * np.pi, 200))   # 4 s of movement
    x[320:326, 1] += 1.0                                      # a 0.12 s blip
    segs = seg.segment(x)
    assert all(len(s) <= 50 for s in segs)
    assert any(s.truncated for s in segs)
    assert all(a.end <= b.start for a, b in zip(segs, segs[1:]))   # cuts do not overlap
    assert all(s.end < 310 for s in segs)   # the blip gave nothing


def test_bad_input_is_refused_and_changes_nothing():
    seg = EnergySegmenter()
    with pytest.raises(EmptyLibraryError):
        seg.segment(np.zeros((100, 2)))
    with pytest.raises(InvalidSampleError):
        seg.fit(np.full((100, 2), np.nan))
    seg.fit(np.random.default_rng(0).normal(size=(200, 2)))
    thresholds = seg.thresholds_.copy()
    with pytest.raises(FeatureCountError):
        seg.push(np.zeros(3))
    with pytest.raises(InvalidSampleError):
        seg.push([np.inf, 0.0])
    assert seg._k == 0 and seg._filled == 0
    assert np.array_equal(seg.thresholds_, thresholds)


def test_the_streaming_window_is_the_trailing_samples_bit_for_bit():
    """The ring the streaming push keeps gives, at every sample (before and after it wraps, and
    after a reset), the very variance a fresh array of the last ``window`` samples gives: a
    boundary cannot move by a rounding."""
    from collections import deque

    rng = np.random.default_rng(3)
    seg = EnergySegmenter(rate_hz=50, window_s=0.2).fit(rng.normal(0, 0.01, size=(200, 4)))
    x = rng.normal(0, 0.01, size=(260, 4)) + np.array([1.0, -2.0, 5.0, 0.5])
    x[40:90, 1] += np.sin(np.linspace(0, np.pi, 50)) ** 2
    for run in range(2):
        seg.reset()
        trailing = deque(maxlen=seg.window)
        for k, frame in enumerate(x[: 60 + 100 * run]):
            trailing.append(frame)
            held = seg._window_with(frame)
            assert held.shape == (len(trailing), 4)
            assert np.array_equal(held.var(axis=0), np.asarray(trailing).var(axis=0)), k


def test_streaming_segments_are_those_of_the_window_built_per_sample():
    """Pushed sample by sample, the segments equal those of the former push, which built the
    window afresh from a deque at every sample."""
    from collections import deque

    class DequeWindow(EnergySegmenter):
        def reset(self):
            super().reset()
            self._rows = deque(maxlen=self.window)

        def push(self, frame):
            frame = np.asarray(frame, dtype=float)
            self._rows.append(frame)
            buf = np.asarray(self._rows)
            seg = self._step(self._k, len(buf) >= 2 and bool(np.any(buf.var(axis=0) > self.thresholds_)))
            self._k += 1
            return seg

    rng = np.random.default_rng(4)
    rest = rng.normal(0, 0.01, size=(300, 3))
    x = stream_with_bumps(rng, [(50, 110, 0), (160, 175, 1), (240, 400, 2), (430, 470, 0)])
    new, old = EnergySegmenter(rate_hz=50, window_s=0.3).fit(rest), DequeWindow(rate_hz=50, window_s=0.3).fit(rest)
    got = [s for f in x if (s := new.push(f)) is not None]
    want = [s for f in x if (s := old.push(f)) is not None]
    assert len(got) >= 3 and got == want


def test_the_column_variance_is_numpys_bit_for_bit():
    """The streaming push's variance (the same ufunc calls as ``ndarray.var``, without its
    checks) equals ``var(axis=0)`` to the last bit: on windows of every size and scale, whole
    arrays and slices of a ring as the push holds them."""
    from gestures.hals.segmentation import column_variance

    rng = np.random.default_rng(12)
    for _ in range(2000):
        w, n = int(rng.integers(2, 60)), int(rng.integers(1, 30))
        x = rng.normal(rng.normal(0, 10), 10 ** rng.uniform(-4, 1), size=(w, n))
        ring = np.vstack([x, x])
        start = int(rng.integers(0, w))
        for rows in (x, ring[start:start + w]):
            assert np.array_equal(column_variance(rows), rows.var(axis=0))
