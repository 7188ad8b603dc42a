"""Lower HMMs of seed 001 §2.2.2: K-means symbols and one discrete HMM per gesture.

The 9-D observation vectors ``V`` (eq. 3) are standardised and quantised into ``n_symbols``
K-means symbols.  Each gesture has a discrete HMM of ``n_states`` states trained by Baum-Welch
(hmmlearn ``CategoricalHMM``) on sliding windows of its training segments.  A segment is
recognised window by window (``window`` symbols moving ``step``): each window votes for the
HMM of highest likelihood (forward algorithm, eq. 4-5) and the segment's decision is the
majority vote (ties go to the larger summed log-likelihood).

Nothing here depends on the sensor: the vectors may have any number of channels (fixed by
``fit``) and the labels may be any hashable values (given back as given); windows are counted
in samples, so a stream at another rate than the seed's 150 Hz keeps the seed's 1 s windows
with ``window=round(1.0 * rate)``, ``step=round(0.2 * rate)`` (:func:`windows_for_rate`).
"""

from __future__ import annotations

import numpy as np
from hmmlearn.hmm import CategoricalHMM
from sklearn.cluster import KMeans

from gestures.base import SequenceRecogniser, batch_items, check_sequence
from gestures.errors import (FeatureCountError, GestureError, InvalidSampleError, NotFittedError,
                             TrainingDataError, UnknownCommandError)
from gestures.hmm_forward import forward_log_likelihood, forward_log_likelihoods_any_length

__all__ = ["LowerHMMClassifier", "window_bounds", "windows_for_rate", "forward_log_likelihood"]

#: the seed's windows (§3.3): 150 frames moving 30 at 150 Hz, i.e. 1 s moving 0.2 s
WINDOW_S = 1.0
STEP_S = 0.2


def window_bounds(length: int, window: int, step: int) -> list[tuple[int, int]]:
    """Windows ``[a, b)`` over a segment: every ``step`` frames, plus one flush with the end.

    A segment shorter than one window is one window.
    """
    if length <= 0:
        return []
    if length <= window:
        return [(0, length)]
    bounds = [(a, a + window) for a in range(0, length - window + 1, step)]
    if bounds[-1][1] != length:
        bounds.append((length - window, length))
    return bounds


def windows_for_rate(rate_hz: float) -> dict:
    """``{"window": ..., "step": ...}`` in samples for the seed's 1 s windows moving 0.2 s at
    ``rate_hz`` (150 Hz gives the defaults 150 and 30); at least one sample each."""
    from gestures.imu.preprocessing import window_samples

    return {"window": window_samples(WINDOW_S, rate_hz), "step": window_samples(STEP_S, rate_hz)}


def _positive_int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise GestureError(f"{name} must be a whole number >= 1, got {value!r}")
    return int(value)


class LowerHMMClassifier(SequenceRecogniser):
    """Gesture segments (each an array ``(n, D)`` of observation vectors, ``D`` = 9 for the
    ``V`` of eq. 3) -> gesture class, under the shared recogniser contract.

    Parameters are those of §2.2.2 and §3.3: 20 symbols, 20 states, windows of 150 frames
    moving 30 (1 s moving 0.2 s at the seed's 150 Hz; see :func:`windows_for_rate` for other
    rates).  ``emission_floor`` keeps a symbol that a gesture never emitted in training
    from scoring minus infinity.  ``max_kmeans_frames`` subsamples the frames K-means sees;
    ``n_restarts`` Baum-Welch runs per gesture, the most likely kept.

    Learned state: ``classes_`` (the labels, sorted), ``n_channels_``, ``mean_``/``scale_``
    (standardisation), ``centroids_`` (K-means symbols), ``startprob_``, ``transmat_``,
    ``emissionprob_`` (one HMM per class, in ``classes_`` order).
    """

    def __init__(self, n_symbols: int = 20, n_states: int = 20, window: int = 150, step: int = 30,
                 n_iter: int = 20, emission_floor: float = 1e-3, max_kmeans_frames: int = 40000,
                 n_restarts: int = 3, random_state: int = 0):
        self.n_restarts = n_restarts
        self.n_symbols = n_symbols
        self.n_states = n_states
        self.window = window
        self.step = step
        self.n_iter = n_iter
        self.emission_floor = emission_floor
        self.max_kmeans_frames = max_kmeans_frames
        self.random_state = random_state

    # -- fitting -------------------------------------------------------------------------
    def fit(self, X, y) -> "LowerHMMClassifier":
        for name in ("n_symbols", "n_states", "window", "step", "n_iter", "n_restarts", "max_kmeans_frames"):
            _positive_int(getattr(self, name), name)
        if self.n_symbols < 2:
            raise GestureError(f"n_symbols must be at least 2, got {self.n_symbols}")
        if not 0.0 < float(self.emission_floor) < 1.0:
            raise GestureError(f"emission_floor must lie in (0, 1), got {self.emission_floor!r}")
        try:
            n = len(X)
        except TypeError:
            raise InvalidSampleError("X must be a list of (n, D) segments") from None
        try:
            m = len(y)
        except TypeError:
            raise TrainingDataError("y must be a sequence of labels") from None
        if n == 0:
            raise InvalidSampleError("X is empty: give at least one segment of each gesture")
        if n != m:
            raise TrainingDataError(f"fit needs as many segments as labels, got {n} and {m}")
        if len(set(_hashable(v) for v in y)) < 2:
            raise TrainingDataError("fit needs segments of at least two gestures")
        frames = sum(len(check_sequence(x, what=f"segment {i}")) for i, x in enumerate(X))
        if frames < self.n_symbols:
            raise TrainingDataError(f"n_symbols={self.n_symbols} K-means symbols need at least as many training "
                                    f"vectors; the segments hold {frames}: set a lower n_symbols")
        return super().fit(X, y)

    def _fit(self, X: list[np.ndarray], y: np.ndarray) -> None:
        frames = np.vstack(X)
        mean = frames.mean(axis=0)
        scale = frames.std(axis=0) + 1e-9
        rng = np.random.default_rng(self.random_state)
        if len(frames) > self.max_kmeans_frames:
            frames = frames[rng.choice(len(frames), self.max_kmeans_frames, replace=False)]
        km = KMeans(n_clusters=self.n_symbols, n_init=3, random_state=self.random_state)
        km.fit((frames - mean) / scale)
        centroids = km.cluster_centers_
        C, N, M = int(y.max()) + 1, self.n_states, self.n_symbols
        startprob, transmat, emissionprob = np.zeros((C, N)), np.zeros((C, N, N)), np.zeros((C, N, M))
        for c in range(C):
            # Whole training segments (not the overlapping windows: same data, 5x cheaper).
            # A recognition window starts at any phase of a gesture, so the start
            # distribution stays uniform and only A and B are learned.
            seqs = [_nearest(x, mean, scale, centroids) for x, label in zip(X, y) if label == c]
            data, lengths = np.concatenate(seqs)[:, None], [len(w) for w in seqs]
            best_ll, hmm = -np.inf, None
            for restart in range(self.n_restarts):  # Baum-Welch finds local optima: keep the best
                cand = CategoricalHMM(n_components=N, n_features=M, n_iter=self.n_iter, tol=1e-3,
                                      random_state=self.random_state + 101 * c + restart, init_params="te",
                                      params="te", implementation="scaling")
                cand.startprob_ = np.full(N, 1.0 / N)
                cand.fit(data, lengths=lengths)
                ll = cand.score(data, lengths=lengths)
                if ll > best_ll:
                    best_ll, hmm = ll, cand
            emission = np.maximum(hmm.emissionprob_, self.emission_floor)
            emissionprob[c] = emission / emission.sum(axis=1, keepdims=True)
            startprob[c] = np.full(N, 1.0 / N)
            trans = np.maximum(hmm.transmat_, 1e-12)
            transmat[c] = trans / trans.sum(axis=1, keepdims=True)
        # commit the learned state only now that everything succeeded
        self.mean_, self.scale_, self.centroids_ = mean, scale, centroids
        self.startprob_, self.transmat_, self.emissionprob_ = startprob, transmat, emissionprob

    # -- recognition ---------------------------------------------------------------------
    def _check_fitted(self) -> None:
        if not hasattr(self, "centroids_"):
            raise NotFittedError("the lower HMMs are not fitted; call fit() or load a model")

    def _width(self) -> int:
        return int(np.shape(self.mean_)[0])   # a loaded model knows its width from its scaler

    def _check_segment(self, x: np.ndarray, what: str = "segment") -> np.ndarray:
        self._check_fitted()
        width = self._width()
        try:
            return check_sequence(x, width, 1, what=what)
        except FeatureCountError:
            shape = np.shape(x)
            raise FeatureCountError(f"{what} must be an array (n, {width}) of the {width}-channel vectors the "
                                    f"lower HMMs were fitted on, got shape {shape}") from None

    def _checked(self, X) -> list[np.ndarray]:
        self._check_fitted()
        return [self._check_segment(x, f"segment {i}") for i, x in enumerate(batch_items(X, "segment", "(n, D)"))]

    def _symbols(self, x: np.ndarray) -> np.ndarray:
        return _nearest(x, self.mean_, self.scale_, self.centroids_)

    def symbols(self, x: np.ndarray) -> np.ndarray:
        """The K-means symbol of every vector (nearest centroid)."""
        self._check_fitted()
        return self._symbols(x)

    def window_log_likelihoods(self, symbols: np.ndarray) -> np.ndarray:
        """(C,) log-likelihood of one window of symbols under every gesture's HMM."""
        self._check_fitted()
        s = np.asarray(symbols, dtype=int)
        if s.size == 0 or s.min() < 0 or s.max() >= self.n_symbols:
            raise UnknownCommandError(f"symbols must lie in 0..{self.n_symbols - 1}")
        return forward_log_likelihood(s, self.startprob_, self.transmat_, self.emissionprob_)

    def segment_log_likelihoods(self, x: np.ndarray) -> np.ndarray:
        """(n_windows, C) log-likelihoods of the sliding windows over a segment."""
        return self._window_ll(self._check_segment(x))

    def decide(self, window_ll: np.ndarray) -> tuple[int, np.ndarray]:
        """Majority decision over windows -> (class index into ``classes_``, vote shares)."""
        window_ll = np.atleast_2d(window_ll)
        votes = np.bincount(np.argmax(window_ll, axis=1), minlength=len(self.classes_)).astype(float)
        best = np.flatnonzero(votes == votes.max())
        winner = int(best[np.argmax(window_ll.sum(axis=0)[best])])
        return winner, votes / votes.sum()

    def _window_ll(self, x: np.ndarray) -> np.ndarray:
        return self._windows_ll([x])[0]

    def _windows_ll(self, segments: list[np.ndarray]) -> list[np.ndarray]:
        """(n_windows, C) log-likelihoods of every segment's windows: the symbols of all segments
        in one call, and every window of one length (of all segments) in one forward pass."""
        symbols = self._symbols(np.concatenate(segments))
        windows, owner = [], []
        start = 0
        for n, x in enumerate(segments):
            sym = symbols[start:start + len(x)]
            start += len(x)
            for a, b in window_bounds(len(sym), self.window, self.step):
                windows.append(sym[a:b])
                owner.append(n)
        ll = forward_log_likelihoods_any_length(windows, self.startprob_, self.transmat_, self.emissionprob_)
        owner = np.array(owner)
        return [ll[owner == n] for n in range(len(segments))]

    def _predict_proba(self, X: list[np.ndarray]) -> np.ndarray:
        return np.array([self.decide(w)[1] for w in self._windows_ll(X)])

    def predict_proba(self, X) -> np.ndarray:
        """(n_segments, C) share of windows voting for each gesture."""
        return self._predict_proba(self._checked(X))

    def predict(self, X) -> np.ndarray:
        """The majority decision of each segment (labels as given to ``fit``)."""
        segments = self._checked(X)
        return self.classes_[[self.decide(w)[0] for w in self._windows_ll(segments)]]

    def score(self, X, y) -> float:
        """Segment accuracy."""
        pred = self.predict(X).tolist()
        y = list(y)
        if len(y) != len(pred):
            raise TrainingDataError(f"{len(y)} labels for {len(pred)} segments")
        return float(np.mean([p == t for p, t in zip(pred, y)]))


def _hashable(label):
    try:
        hash(label)
    except TypeError:
        raise TrainingDataError(f"label {label!r} is not hashable") from None
    return label.item() if isinstance(label, np.generic) else label


def _nearest(x, mean, scale, centroids) -> np.ndarray:
    """The index of the nearest centroid of every standardised vector."""
    z = (np.atleast_2d(x) - mean) / scale
    chunk = 20_000   # frames per step: the (frames, centroids, channels) differences stay small
    return np.concatenate([np.argmin(((z[i:i + chunk, None, :] - centroids[None, :, :]) ** 2).sum(axis=2), axis=1)
                           for i in range(0, max(len(z), 1), chunk)])
