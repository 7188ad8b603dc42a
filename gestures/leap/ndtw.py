"""N-dimensional DTW nearest-neighbour recogniser with GRT's null rejection (seed 002 §5).

Every channel is standardised with the training data's mean and spread; the distance is the
multi-channel DTW of dtaidistance (squared Euclidean between samples inside, square root of
the path's sum; optional Sakoe-Chiba band ``window`` as a fraction of the longer sequence).
A sequence is given the class of its nearest template.

Templates (``templates``): ``"all"`` keeps every training sequence (1-NN); ``"medoid"`` keeps
one per class, the sequence with the smallest summed distance to the others of its class (GRT's
``DTW`` chooses its class template this way), which is much faster to answer.

Null rejection as in GRT: each class's threshold is ``mean + null_rejection_coeff * std`` of
its training distances (``"all"``: each training sequence's distance to its nearest other of
the same class, leave one out; ``"medoid"``: the template's distances to its class).  With
``null_rejection`` on, a sequence farther from its nearest template than that class's threshold
is answered ``null_label``.  ``predict_proba`` follows GRT: ``1 / distance`` to each class's
nearest template, normalised.
"""

from __future__ import annotations

import numpy as np

from gestures.base import SequenceRecogniser
from gestures.errors import TrainingDataError

__all__ = ["NDDTWRecogniser"]


def _window(window, a: int, b: int):
    if window is None:
        return None
    return max(1, int(np.ceil(float(window) * max(a, b))))


class NDDTWRecogniser(SequenceRecogniser):
    """1-NN by N-dimensional DTW with per-class null-rejection thresholds (GRT)."""

    def __init__(self, window: float | None = None, templates: str = "all", null_rejection: bool = False,
                 null_rejection_coeff: float = 3.0, null_label=None, standardise: bool = True):
        self.window = window
        self.templates = templates
        self.null_rejection = null_rejection
        self.null_rejection_coeff = null_rejection_coeff
        self.null_label = null_label
        self.standardise = standardise

    def _distances(self, queries: list[np.ndarray], templates: list[np.ndarray]) -> np.ndarray:
        from dtaidistance import dtw_ndim

        nq = len(queries)
        longest = max(len(s) for s in queries + templates)
        M = dtw_ndim.distance_matrix_fast(queries + templates, block=((0, nq), (nq, nq + len(templates))),
                                          window=_window(self.window, longest, longest), parallel=False)
        return np.asarray(M)[:nq, nq:]

    def _prepare(self, sequences, mean=None, scale=None):
        mean = self.mean_ if mean is None else mean
        scale = self.scale_ if scale is None else scale
        return [np.ascontiguousarray((s - mean) / scale, dtype=np.double) for s in sequences]

    def _fit(self, sequences, y_index) -> None:
        if self.templates not in ("all", "medoid"):
            raise TrainingDataError(f"templates must be 'all' or 'medoid', got {self.templates!r}")
        if self.window is not None and not 0.0 < float(self.window) <= 1.0:
            raise TrainingDataError(f"window must be None or a fraction in (0, 1], got {self.window}")
        frames = np.concatenate(sequences)
        mean = frames.mean(axis=0) if self.standardise else np.zeros(frames.shape[1])
        scale = frames.std(axis=0) if self.standardise else np.ones(frames.shape[1])
        scale = np.where(scale < 1e-12, 1.0, scale)
        seqs = self._prepare(sequences, mean, scale)
        K = int(y_index.max()) + 1
        templates, t_labels, thr = [], [], np.zeros(K)
        for k in range(K):
            idx = np.flatnonzero(y_index == k)
            cls = [seqs[i] for i in idx]
            D = self._distances(cls, cls) if len(cls) > 1 else np.zeros((1, 1))
            if self.templates == "all":
                templates += cls
                t_labels += [k] * len(cls)
                if len(cls) > 1:
                    np.fill_diagonal(D, np.inf)
                    d = D.min(axis=1)
                else:
                    d = np.zeros(1)
            else:
                m = int(np.argmin(D.sum(axis=1)))
                templates.append(cls[m])
                t_labels.append(k)
                d = np.delete(D[m], m) if len(cls) > 1 else np.zeros(1)
            thr[k] = d.mean() + float(self.null_rejection_coeff) * d.std()
        self.mean_, self.scale_ = mean, scale
        self.templates_, self.template_labels_, self.thresholds_ = templates, np.array(t_labels), thr

    def class_distances(self, sequences_checked) -> np.ndarray:
        D = self._distances(self._prepare(sequences_checked), self.templates_)
        K = len(self.thresholds_)
        return np.stack([D[:, self.template_labels_ == k].min(axis=1) for k in range(K)], axis=1)

    def _predict_proba(self, sequences) -> np.ndarray:
        d = self.class_distances(sequences)
        return 1.0 / (d + 1e-9)

    def predict(self, X) -> np.ndarray:
        sequences = self._checked(X)
        d = self.class_distances(sequences)
        k = np.argmin(d, axis=1)
        labels = self.classes_[k]
        if not self.null_rejection:
            return labels
        out = labels.astype(object)
        out[d[np.arange(len(k)), k] > self.thresholds_[k]] = self.null_label
        return out
