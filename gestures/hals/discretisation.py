"""X-means discretisation with hysteresis (seed 000 §2.3.1 step 3, Fig. 6).

Each selected feature is clustered on its own (1-D): K-means for every k in
``[k_min, k_max]``, the k with the best Calinski-Harabasz score wins (the X-means criterion of
the paper).  Centres are sorted, so symbol 0 is the lowest value.

Hysteresis ("areas of non-actuation", Fig. 6): around each decision boundary (the midpoint of
two neighbouring centres) lies a band of half-width ``hysteresis`` x half the gap between the
centres.  A sample inside a band keeps the previous symbol; outside every band it takes the
nearest centre.  This is a Schmitt trigger between neighbouring centres, so noise near a
boundary does not make the symbol flicker.
"""

from __future__ import annotations

import numpy as np
from sklearn.cluster import KMeans
from sklearn.metrics import calinski_harabasz_score
from threadpoolctl import threadpool_limits

from gestures.errors import TrainingDataError


class XMeansDiscretiser:
    """1-D discretiser; ``fit`` finds the centres C, ``transform`` gives d_x[k] in 0..c-1."""

    def __init__(self, k_min: int = 2, k_max: int = 4, hysteresis: float = 0.2,
                 sample_size: int = 3000, random_state: int | None = 0):
        self.k_min = k_min
        self.k_max = k_max
        self.hysteresis = hysteresis
        self.sample_size = sample_size
        self.random_state = random_state

    def fit(self, values) -> "XMeansDiscretiser":
        v = np.asarray(values, dtype=float).reshape(-1)
        if not 0.0 <= self.hysteresis < 1.0:
            raise TrainingDataError("hysteresis must lie in [0, 1)")
        rng = np.random.default_rng(self.random_state)
        if len(v) > self.sample_size:
            v = rng.choice(v, self.sample_size, replace=False)
        distinct = len(np.unique(v))
        if distinct < 2:
            raise TrainingDataError("a selected feature never changes: nothing to discretise")
        best = None
        for k in range(self.k_min, min(self.k_max, distinct - 1 if distinct > 2 else 2) + 1):
            # One thread: for a few thousand 1-D points OpenMP start-up costs more than it saves.
            with threadpool_limits(1):
                km = KMeans(n_clusters=k, n_init=3, random_state=self.random_state).fit(v[:, None])
            if len(np.unique(km.labels_)) < 2:
                continue
            score = calinski_harabasz_score(v[:, None], km.labels_)
            if best is None or score > best[0]:
                best = (score, np.sort(km.cluster_centers_.ravel()))
        if best is None:
            raise TrainingDataError("K-means found fewer than two clusters in a selected feature")
        self.ch_score_, self.centres_ = best
        self.n_clusters_ = len(self.centres_)
        mids = (self.centres_[1:] + self.centres_[:-1]) / 2.0
        half = self.hysteresis * np.diff(self.centres_) / 2.0
        self.boundaries_ = mids
        self.band_low_ = mids - half
        self.band_high_ = mids + half
        return self

    def transform(self, values) -> np.ndarray:
        """Symbols d_x[k] of a 1-D series, with hysteresis along time."""
        v = np.asarray(values, dtype=float).reshape(-1)
        nearest = np.searchsorted(self.boundaries_, v)
        # The bands are disjoint and sorted: the only one that can hold v is the last one whose
        # lower edge lies below v (one search instead of comparing v with every band).
        below = np.searchsorted(self.band_low_, v)
        in_band = (below > 0) & (v < self.band_high_[np.maximum(below - 1, 0)])
        if not in_band.any():
            return nearest
        # Hold the last decisive symbol through a band (the first samples take the nearest).
        idx = np.where(in_band, 0, np.arange(len(v)))
        idx[0] = 0
        idx = np.maximum.accumulate(idx)
        return nearest[idx]
