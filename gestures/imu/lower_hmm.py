"""Lower HMMs of seed 001 §2.2.2: K-means symbols and one discrete HMM per gesture.

The 9-D observation vectors ``V`` (eq. 3) are standardised and quantised into ``n_symbols``
K-means symbols.  Each gesture has a discrete HMM of ``n_states`` states trained by Baum-Welch
(hmmlearn ``CategoricalHMM``) on sliding windows of its training segments.  A segment is
recognised window by window (``window`` symbols moving ``step``): each window votes for the
HMM of highest likelihood (forward algorithm, eq. 4-5) and the segment's decision is the
majority vote (ties go to the larger summed log-likelihood).
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator
from hmmlearn.hmm import CategoricalHMM
from sklearn.cluster import KMeans

from gestures.errors import GestureError, NotFittedError, UnknownCommandError
from gestures.hmm_forward import forward_log_likelihood  # noqa: F401  (also re-exported)

__all__ = ["LowerHMMClassifier", "window_bounds", "forward_log_likelihood"]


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


class LowerHMMClassifier(BaseEstimator):
    """Gesture segments (each an array (n, 9) of ``V`` vectors) -> gesture class.

    Parameters are those of §2.2.2 and §3.3: 20 symbols, 20 states, windows of 150 frames
    moving 30.  ``emission_floor`` keeps a symbol that a gesture never emitted in training
    from scoring minus infinity.  ``max_kmeans_frames`` subsamples the frames K-means sees.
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
    def fit(self, X: list[np.ndarray], y) -> "LowerHMMClassifier":
        X = [self._check_segment(x) for x in X]
        y = np.asarray(y, dtype=int)
        if len(X) != len(y) or len(X) == 0:
            raise GestureError(f"fit needs as many segments as labels, got {len(X)} and {len(y)}")
        self.classes_ = np.unique(y)
        if len(self.classes_) < 2:
            raise GestureError("fit needs segments of at least two gestures")
        frames = np.vstack(X)
        self.mean_ = frames.mean(axis=0)
        self.scale_ = frames.std(axis=0) + 1e-9
        rng = np.random.default_rng(self.random_state)
        if len(frames) > self.max_kmeans_frames:
            frames = frames[rng.choice(len(frames), self.max_kmeans_frames, replace=False)]
        km = KMeans(n_clusters=self.n_symbols, n_init=3, random_state=self.random_state)
        km.fit((frames - self.mean_) / self.scale_)
        self.centroids_ = km.cluster_centers_
        C, N, M = len(self.classes_), self.n_states, self.n_symbols
        self.startprob_ = np.zeros((C, N))
        self.transmat_ = np.zeros((C, N, N))
        self.emissionprob_ = np.zeros((C, N, M))
        for c, cls in enumerate(self.classes_):
            # Whole training segments (not the overlapping windows: same data, 5x cheaper).
            # A recognition window starts at any phase of a gesture, so the start
            # distribution stays uniform and only A and B are learned.
            seqs = [self.symbols(x) for x, label in zip(X, y) if label == cls]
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
            self.emissionprob_[c] = emission / emission.sum(axis=1, keepdims=True)
            self.startprob_[c] = np.full(N, 1.0 / N)
            trans = np.maximum(hmm.transmat_, 1e-12)
            self.transmat_[c] = trans / trans.sum(axis=1, keepdims=True)
        return self

    # -- recognition ---------------------------------------------------------------------
    def _check_fitted(self) -> None:
        if not hasattr(self, "centroids_"):
            raise NotFittedError("the lower HMMs are not fitted; call fit() or load a model")

    @staticmethod
    def _check_segment(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.ndim != 2 or x.shape[1] != 9 or len(x) == 0:
            raise GestureError(f"a segment must be a non-empty array of 9-D vectors (n, 9), got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise GestureError("a segment holds NaN or infinite values")
        return x

    def symbols(self, x: np.ndarray) -> np.ndarray:
        """The K-means symbol of every vector (nearest centroid)."""
        self._check_fitted()
        z = (np.atleast_2d(x) - self.mean_) / self.scale_
        d = ((z[:, None, :] - self.centroids_[None, :, :]) ** 2).sum(axis=2)
        return np.argmin(d, axis=1)

    def window_log_likelihoods(self, symbols: np.ndarray) -> np.ndarray:
        """(C,) log-likelihood of one window of symbols under every gesture's HMM."""
        self._check_fitted()
        s = np.asarray(symbols, dtype=int)
        if s.size == 0 or s.min() < 0 or s.max() >= self.n_symbols:
            raise UnknownCommandError(f"symbols must lie in 0..{self.n_symbols - 1}")
        return forward_log_likelihood(s, self.startprob_, self.transmat_, self.emissionprob_)

    def segment_log_likelihoods(self, x: np.ndarray) -> np.ndarray:
        """(n_windows, C) log-likelihoods of the sliding windows over a segment."""
        sym = self.symbols(self._check_segment(x))
        return np.array([self.window_log_likelihoods(sym[a:b])
                         for a, b in window_bounds(len(sym), self.window, self.step)])

    def decide(self, window_ll: np.ndarray) -> tuple[int, np.ndarray]:
        """Majority decision over windows -> (class index into ``classes_``, vote shares)."""
        window_ll = np.atleast_2d(window_ll)
        votes = np.bincount(np.argmax(window_ll, axis=1), minlength=len(self.classes_)).astype(float)
        best = np.flatnonzero(votes == votes.max())
        winner = int(best[np.argmax(window_ll.sum(axis=0)[best])])
        return winner, votes / votes.sum()

    def predict_proba(self, X: list[np.ndarray]) -> np.ndarray:
        """(n_segments, C) share of windows voting for each gesture."""
        self._check_fitted()
        return np.array([self.decide(self.segment_log_likelihoods(x))[1] for x in X])

    def predict(self, X: list[np.ndarray]) -> np.ndarray:
        self._check_fitted()
        return np.array([self.classes_[self.decide(self.segment_log_likelihoods(x))[0]] for x in X])

    def score(self, X: list[np.ndarray], y) -> float:
        """Segment accuracy."""
        return float(np.mean(self.predict(X) == np.asarray(y)))
