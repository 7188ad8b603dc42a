"""Feature fitting by dynamic time warping (seed 000 §2.3.1 step 1).

All N repetitions of a gesture are compared pairwise with multi-dimensional DTW (dtaidistance's
C implementation).  A repetition whose mean distance to all the others is an outlier (above
median + ``outlier_factor`` x 1.4826 MAD of those means) is dissimilar -- typically a sensor
error -- and removed, leaving M < N valid repetitions.  The mean over all others rather than
the distance to one reference keeps both styles of a gesture a surgeon performs two ways (one
or two pinches).  The medoid (smallest mean distance) is the reference for alignment.  The valid ones are warped onto the medoid's time axis, which gives the fixed
length K of W_g and, averaged, the gesture's template used by feature selection.

Features are divided by ``scale`` (per feature) first so that metres and radians weigh alike.
A DTW distance is divided by the square root of the summed lengths, so it reads as an RMS
difference per aligned sample whatever the durations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from dtaidistance import dtw, dtw_ndim

from gestures.errors import TrainingDataError


@dataclass
class DtwFit:
    """Result of fitting the repetitions of one gesture."""

    kept: np.ndarray        # indices of the M valid repetitions
    removed: np.ndarray     # indices of the dissimilar ones
    distances: np.ndarray   # (N, N) normalised DTW distances sigma_nm
    medoid: int
    aligned: np.ndarray     # (M, K, D) valid repetitions warped onto the medoid (unscaled)

    @property
    def template(self) -> np.ndarray:
        """Mean of the aligned valid repetitions, (K, D)."""
        return self.aligned.mean(axis=0)


def dtw_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Normalised N-D DTW distance of two (T, D) sequences (C path of dtaidistance)."""
    a = np.ascontiguousarray(a, dtype=np.double)
    b = np.ascontiguousarray(b, dtype=np.double)
    return float(dtw_ndim.distance_fast(a, b)) / np.sqrt(len(a) + len(b))


def dtw_distance_1d(a: np.ndarray, b: np.ndarray) -> float:
    """Normalised 1-D DTW distance of two series (C path of dtaidistance)."""
    a = np.ascontiguousarray(a, dtype=np.double)
    b = np.ascontiguousarray(b, dtype=np.double)
    return float(dtw.distance_fast(a, b)) / np.sqrt(len(a) + len(b))


def warp_onto(reference: np.ndarray, seq: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``seq`` resampled onto ``reference``'s time axis along the optimal DTW path."""
    ref_s = np.ascontiguousarray(reference / scale, dtype=np.double)
    seq_s = np.ascontiguousarray(seq / scale, dtype=np.double)
    _, paths = dtw_ndim.warping_paths_fast(ref_s, seq_s)
    path = np.asarray(dtw.best_path(paths))
    out = np.zeros_like(reference, dtype=float)
    counts = np.zeros(len(reference))
    np.add.at(out, path[:, 0], seq[path[:, 1]])
    np.add.at(counts, path[:, 0], 1.0)
    return out / counts[:, None]


def fit_repetitions(seqs: list[np.ndarray], scale: np.ndarray,
                    outlier_factor: float = 3.0) -> DtwFit:
    """Remove dissimilar repetitions and align the rest (needs at least 2 repetitions)."""
    if len(seqs) < 2:
        raise TrainingDataError(f"DTW fitting needs at least 2 repetitions; got {len(seqs)}")
    scale = np.asarray(scale, dtype=float)
    scaled = [np.ascontiguousarray(s / scale, dtype=np.double) for s in seqs]
    raw = dtw_ndim.distance_matrix_fast(scaled, parallel=False)
    raw = np.where(np.isfinite(raw), raw, raw.T)  # fill a triangle left as inf
    lengths = np.array([len(s) for s in seqs], dtype=float)
    dist = raw / np.sqrt(lengths[:, None] + lengths[None, :])
    np.fill_diagonal(dist, 0.0)
    mean_to_others = dist.sum(axis=1) / (len(seqs) - 1)
    medoid = int(np.argmin(mean_to_others))
    med = np.median(mean_to_others)
    mad = 1.4826 * np.median(np.abs(mean_to_others - med))
    limit = med + outlier_factor * max(mad, 0.05 * med)
    dissimilar = mean_to_others > limit
    dissimilar[medoid] = False
    kept = np.flatnonzero(~dissimilar)
    removed = np.flatnonzero(dissimilar)
    reference = seqs[medoid]
    aligned = np.stack([warp_onto(reference, seqs[i], scale) if i != medoid else reference
                        for i in kept])
    return DtwFit(kept, removed, dist, medoid, aligned)
