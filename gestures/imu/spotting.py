"""Gesture spotting of seed 001 §2.1: a feed-forward network labels every frame gesture (1) or
non-gesture (0), and two counters turn the frame labels into gesture segments.

The network is eq. (1): ``hardlim(logsig(W2 logsig(W1 y + b1) + b2) - 0.5)``.  Its input ``y`` is
a causal description of the last moments of motion (:class:`SpotFeatures`): the magnitudes of
the gravity- and bias-free acceleration and angular velocity over the last 60 ms, their RMS
over 0.3 s and 0.8 s, and the RMS of the 5 Hz low-passed motion over 0.8 s and 1.6 s.  The counters need ``start_threshold`` gesture frames in a row to open a
segment and ``end_threshold`` non-gesture frames in a row to close it, so that isolated frame
errors neither start nor split a gesture.
"""

from __future__ import annotations


import numpy as np
from sklearn.base import BaseEstimator
import torch
from scipy.signal import lfilter

from gestures.base import Segment
from gestures.errors import GestureError, NotFittedError
from gestures.imu.preprocessing import LowPass, signal_cutoff

__all__ = ["SpotFeatures", "SpottingNetwork", "GestureSpotter", "GestureSegmenter"]

GRAVITY_TAU_S = 0.5      # time constant of the running gravity/bias estimate
RECENT_LAGS = 9          # magnitudes of the last 9 samples (60 ms at 150 Hz)
RMS_WINDOWS_S = (0.3, 0.8)
SMOOTH_RMS_WINDOWS_S = (0.8, 1.6)  # of the 5 Hz low-passed motion: one to three strokes


class _RunningRms:
    """RMS of the last ``window`` rows of a (n, 2) signal, one row at a time or for a block."""

    def __init__(self, window: int):
        self.window = int(window)
        self.reset()

    def reset(self) -> None:
        self._sq = np.zeros((self.window, 2))
        self._pos = 0
        self._sum = np.zeros(2)

    def step(self, x: np.ndarray) -> np.ndarray:
        sq = x * x
        self._sum = self._sum + sq - self._sq[self._pos]
        self._sq[self._pos] = sq
        self._pos = (self._pos + 1) % self.window
        return np.sqrt(np.maximum(self._sum, 0.0) / self.window)

    def transform(self, x: np.ndarray) -> np.ndarray:
        """A block that starts from a fresh state; leaves the state a row-by-row run would."""
        sq = x * x
        n, w = len(sq), self.window
        csum = np.vstack([np.zeros((1, 2)), np.cumsum(sq, axis=0)])
        idx = np.arange(1, n + 1)
        out = np.sqrt(np.maximum(csum[idx] - csum[np.maximum(idx - w, 0)], 0.0) / w)
        last = np.vstack([np.zeros((w, 2)), sq])[-w:]  # oldest square next
        self._sq, self._pos, self._sum = last.copy(), 0, last.sum(axis=0)
        return out


class _DynamicMagnitude:
    """|a - g| and |w - b|: the magnitudes of a signal less its running mean (gravity, gyro bias)."""

    def __init__(self, rate_hz: float):
        self.k = 1.0 - np.exp(-1.0 / (GRAVITY_TAU_S * rate_hz))
        self.reset()

    def reset(self) -> None:
        self._g: np.ndarray | None = None

    @staticmethod
    def _magnitudes(dyn: np.ndarray) -> np.ndarray:
        return np.stack([np.linalg.norm(dyn[..., :3], axis=-1), np.linalg.norm(dyn[..., 3:], axis=-1)], axis=-1)

    def step(self, x: np.ndarray) -> np.ndarray:
        if self._g is None:
            self._g = x.copy()
        self._g = (1.0 - self.k) * self._g + self.k * x
        return self._magnitudes(x - self._g)

    def transform(self, x: np.ndarray) -> np.ndarray:
        if self._g is None:
            self._g = x[0].copy()
        g, _ = lfilter([self.k], [1.0, -(1.0 - self.k)], x, axis=0, zi=((1.0 - self.k) * self._g)[None, :])
        self._g = g[-1].copy()
        return self._magnitudes(x - g)


class SpotFeatures:
    """Per-frame spotting inputs, computed causally (``step``) or for a block (``transform``).

    Two views of the motion, each without gravity and gyro bias: the raw samples (magnitudes
    of the last 60 ms, RMS over 0.3 s and 0.8 s: quick to see a gesture end) and the samples
    through the 5 Hz low-pass of §2.2.1 (RMS over 0.8 s and 1.6 s).  The second view is for
    weak, slow gestures whose raw magnitudes barely rise above the sensor noise (the low-pass
    keeps the waves and a fifteenth of the white noise's power); without it the network let
    such gestures flicker below its threshold and the counters never opened a segment.
    """

    def __init__(self, rate_hz: float = 150.0):
        self.rate_hz = float(rate_hz)
        self.raw = _DynamicMagnitude(rate_hz)
        self.smooth = _DynamicMagnitude(rate_hz)
        self.lowpass = LowPass(rate_hz, signal_cutoff(rate_hz))  # 5 Hz, lower on slow streams
        self.raw_rms = [_RunningRms(max(1, int(round(w * rate_hz)))) for w in RMS_WINDOWS_S]
        self.smooth_rms = [_RunningRms(max(1, int(round(w * rate_hz)))) for w in SMOOTH_RMS_WINDOWS_S]
        self.n_features = 2 * RECENT_LAGS + 2 * len(self.raw_rms) + 2 * len(self.smooth_rms)
        self.reset()

    def reset(self) -> None:
        self._mags = np.zeros((RECENT_LAGS, 2))          # newest last
        for part in (self.raw, self.smooth, self.lowpass, *self.raw_rms, *self.smooth_rms):
            part.reset()

    def step(self, sample: np.ndarray) -> np.ndarray:
        x = np.asarray(sample, dtype=float)
        mag = self.raw.step(x)
        self._mags = np.vstack([self._mags[1:], mag])
        smooth = self.smooth.step(self.lowpass.step(x))
        return np.log1p(np.concatenate([self._mags[::-1].ravel(), *(r.step(mag) for r in self.raw_rms),
                                        *(r.step(smooth) for r in self.smooth_rms)]))

    def transform(self, samples: np.ndarray) -> np.ndarray:
        """Features of a block; the block must start a recording (state is reset first)."""
        x = np.asarray(samples, dtype=float)
        if x.ndim != 2 or x.shape[1] != 6:
            raise GestureError(f"expected IMU samples of shape (n, 6), got {x.shape}")
        self.reset()
        n = len(x)
        if n == 0:
            return np.zeros((0, self.n_features))
        mag = self.raw.transform(x)
        padded = np.vstack([np.zeros((RECENT_LAGS - 1, 2)), mag])
        lags = [padded[RECENT_LAGS - 1 - j: RECENT_LAGS - 1 - j + n] for j in range(RECENT_LAGS)]
        smooth = self.smooth.transform(self.lowpass.transform(x))
        feats = [np.hstack(lags), *(r.transform(mag) for r in self.raw_rms), *(r.transform(smooth) for r in self.smooth_rms)]
        # leave the state where a sample-by-sample run would have left it
        self._mags = padded[-RECENT_LAGS:].copy()
        return np.log1p(np.hstack(feats))


class SpottingNetwork(torch.nn.Module):
    """The two trainable layers of eq. (1); the hard limit is applied outside training."""

    def __init__(self, n_inputs: int, n_hidden: int = 16):
        super().__init__()
        self.hidden = torch.nn.Linear(n_inputs, n_hidden)
        self.output = torch.nn.Linear(n_hidden, 1)

    def forward(self, y: torch.Tensor) -> torch.Tensor:
        """The network's output before the hard limit, in (0, 1)."""
        return torch.sigmoid(self.output(torch.sigmoid(self.hidden(y)))).squeeze(-1)


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * z))


class GestureSpotter(BaseEstimator):
    """Frame classifier gesture / non-gesture (scikit-learn contract on spotting features).

    Training restarts from new random weights while the training accuracy misses
    ``accuracy_goal`` (seed 001 §3.3.1 restarts a network that misses its performance goal),
    at most ``max_restarts`` times; the best network is kept.  Training is full-batch Adam on
    at most ``max_frames`` randomly chosen frames.  32 hidden units and 1000 epochs were chosen
    on development populations of simulated users (seeds 2 and 99), not on the benchmark's.
    """

    def __init__(self, n_hidden: int = 32, epochs: int = 1000, learning_rate: float = 0.02,
                 accuracy_goal: float = 0.95, max_restarts: int = 3, max_frames: int = 30000,
                 random_state: int = 0):
        self.n_hidden = n_hidden
        self.epochs = epochs
        self.learning_rate = learning_rate
        self.accuracy_goal = accuracy_goal
        self.max_restarts = max_restarts
        self.max_frames = max_frames
        self.random_state = random_state

    def fit(self, X: np.ndarray, y: np.ndarray) -> "GestureSpotter":
        X = np.asarray(X, dtype=float)
        y = np.asarray(y).astype(float)
        if X.ndim != 2 or len(X) != len(y) or len(X) == 0:
            raise GestureError(f"fit needs frames X (n, d) and labels y (n,), got {X.shape} and {y.shape}")
        if not set(np.unique(y)) <= {0.0, 1.0}:
            raise GestureError("spotting labels must be 0 (non-gesture) or 1 (gesture)")
        self.mean_ = X.mean(axis=0)
        self.scale_ = X.std(axis=0) + 1e-9
        self.train_frames_ = len(X)
        if len(X) > self.max_frames:  # full-batch training on a random subset of frames
            keep = np.random.default_rng(self.random_state).choice(len(X), self.max_frames, replace=False)
            X, y = X[keep], y[keep]
        xt = torch.as_tensor((X - self.mean_) / self.scale_, dtype=torch.float32)
        yt = torch.as_tensor(y, dtype=torch.float32)
        gen = torch.Generator().manual_seed(int(self.random_state))
        best, best_acc = None, -1.0
        self.attempts_ = 0
        for _attempt in range(self.max_restarts + 1):
            self.attempts_ += 1
            net = SpottingNetwork(X.shape[1], self.n_hidden)
            with torch.no_grad():
                for p in net.parameters():
                    p.copy_(torch.randn(p.shape, generator=gen) * 0.5)
            opt = torch.optim.Adam(net.parameters(), lr=self.learning_rate)
            loss_fn = torch.nn.BCELoss()
            for _ in range(self.epochs):
                opt.zero_grad()
                loss = loss_fn(net(xt), yt)
                loss.backward()
                opt.step()
            with torch.no_grad():
                acc = float(((net(xt) >= 0.5).float() == yt).float().mean())
            if acc > best_acc:
                best, best_acc = net, acc
            if acc >= self.accuracy_goal:
                break
        self.network_ = best.eval()
        self.train_accuracy_ = best_acc
        self._export_weights()
        return self

    def _export_weights(self) -> None:
        sd = self.network_.state_dict()
        self.w1_ = sd["hidden.weight"].double().numpy()
        self.b1_ = sd["hidden.bias"].double().numpy()
        self.w2_ = sd["output.weight"].double().numpy()[0]
        self.b2_ = float(sd["output.bias"].double().numpy()[0])

    def _check(self) -> None:
        if not hasattr(self, "network_"):
            raise NotFittedError("the gesture spotter is not fitted; call fit() or load a model")

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        """The network output before the hard limit (probability of 'gesture') per frame."""
        self._check()
        Z = (np.atleast_2d(np.asarray(X, dtype=float)) - self.mean_) / self.scale_
        return _sigmoid(_sigmoid(Z @ self.w1_.T + self.b1_) @ self.w2_ + self.b2_)

    def predict(self, X: np.ndarray) -> np.ndarray:
        """eq. (1): hardlim(output - 0.5), 1 = gesture."""
        return (self.predict_proba(X) - 0.5 >= 0.0).astype(int)

    def predict_frame(self, y: np.ndarray) -> int:
        """One frame (the streaming path; same arithmetic as ``predict``)."""
        z = (y - self.mean_) / self.scale_
        out = _sigmoid(float(_sigmoid(self.w1_ @ z + self.b1_) @ self.w2_) + self.b2_)
        return int(out - 0.5 >= 0.0)

    def score(self, X: np.ndarray, y: np.ndarray) -> float:
        """Frame accuracy."""
        return float(np.mean(self.predict(X) == np.asarray(y)))


class GestureSegmenter:
    """The two counters of §2.1 over the frame labels of the network.

    A segment opens when ``start_threshold`` gesture frames follow each other (it starts at
    the first of them) and closes when ``end_threshold`` non-gesture frames follow each other
    (it ends before the first of them).  A segment shorter than ``min_length`` frames is not a
    gesture by itself; if the next segment opens within ``join_gap`` frames of its end, the two
    are one gesture (the network drops out at the stroke reversals of a slow, weak wave and cuts
    it into fragments), otherwise it is dropped as spotting noise.  Joining never delays a
    segment of ``min_length`` or more.  ``reset()`` forgets an open segment and a fragment
    (used after a stream gap).
    """

    def __init__(self, start_threshold: int = 8, end_threshold: int = 6, min_length: int = 60, join_gap: int = 0):
        if start_threshold < 1 or end_threshold < 1:
            raise GestureError("counter thresholds must be at least 1")
        if join_gap < 0:
            raise GestureError(f"join_gap must be non-negative, got {join_gap}")
        self.start_threshold = int(start_threshold)
        self.end_threshold = int(end_threshold)
        self.min_length = int(min_length)
        self.join_gap = int(join_gap)
        self.reset()

    def reset(self) -> None:
        self.in_gesture = False
        self.start: int | None = None
        self.on_count = 0
        self.off_count = 0
        self.fragment: tuple[int, int] | None = None  # a short segment that a near one may continue

    def step(self, label: int, index: int) -> Segment | None:
        """Feed the label of frame ``index``; returns a segment when one closes."""
        if not self.in_gesture:
            self.on_count = self.on_count + 1 if label else 0
            if self.on_count >= self.start_threshold:
                self.in_gesture = True
                self.start = index - self.start_threshold + 1
                self.off_count = 0
                if self.fragment is not None and self.start - self.fragment[1] <= self.join_gap:
                    self.start = self.fragment[0]
                self.fragment = None
            elif self.fragment is not None and index - self.start_threshold + 1 - self.fragment[1] > self.join_gap:
                self.fragment = None  # too far for any new segment to continue it
            return None
        self.off_count = self.off_count + 1 if not label else 0
        if self.off_count >= self.end_threshold:
            end = index - self.end_threshold + 1
            start = self.start
            self.in_gesture = False
            self.start = None
            self.on_count = 0
            self.off_count = 0
            if end - start >= self.min_length:
                return Segment(start, end, detected=index)
            self.fragment = (start, end) if self.join_gap > 0 else None
        return None

    @property
    def earliest_start(self) -> int | None:
        """The first frame the open segment (or a fragment it may continue) can start at."""
        return self.fragment[0] if self.fragment is not None else self.start

    def segments(self, labels: np.ndarray) -> list[Segment]:
        """All segments of a whole label sequence (from a fresh state)."""
        self.reset()
        out = []
        for i, lab in enumerate(np.asarray(labels)):
            seg = self.step(int(lab), i)
            if seg is not None:
                out.append(seg)
        return out
