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

``predict`` finds the nearest template without computing every distance, and answers exactly
what the full distance matrix would (``tests/test_leap.py`` pins that): the templates are
visited in increasing order of an exact lower bound of their squared DTW distance (the larger
of LB_Kim -- the first and the last samples are always paired -- and LB_Keogh over all
channels: every query sample is paired with some template sample inside the band, so it costs
at least its squared distance to the band's per-channel envelope; for series of different
lengths the band is widened by the largest length difference, which keeps the bound exact);
a template whose bound exceeds the best distance so far cannot be nearer and is skipped, and
every distance is computed with dtaidistance's early abandoning (``max_dist`` just above the
best so far: an abandoned template is farther than it).  Templates tied at the best distance
still go to the first class, as with the full matrix.  For short series (fewer than
:data:`SEARCH_CELLS` cells per template pair) the bounds cost more than the distances they
save, and ``predict`` takes the full matrix; both give the same answer.
"""

from __future__ import annotations

import numpy as np

from gestures.base import SequenceRecogniser
from gestures.errors import TrainingDataError

__all__ = ["NDDTWRecogniser"]


_MARGIN = 1e-9   # relative slack of the bounds against rounding: a skip is certain, never close
#: query samples x band width per template pair from which ``predict`` searches with bounds: below
#: it one distance costs less than a query's bounds in numpy, and the compiled full matrix is
#: cheaper (set from timings of short and long series, see docs/recognisers.md)
SEARCH_CELLS = 3000


def _dtw_cc():
    """dtaidistance's compiled DTW (what ``dtw_ndim.distance_fast`` calls, without its per-call
    argument handling, which costs more than a short distance)."""
    from dtaidistance import dtw

    dtw._check_library(raise_exception=True)
    return dtw.dtw_cc


def _envelopes(templates: list[np.ndarray], length: int, reach: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Per template the lowest and highest value of every channel within ``reach`` samples of each
    query position ``0 .. length-1`` (``None``: anywhere): ``(n, length, D)`` each.  Positions past
    a template's end see its last ``reach`` samples (what the band lets them pair with)."""
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    lo, hi = [], []
    for t in templates:
        if reach is None or reach >= max(len(t), length):
            lo.append(np.broadcast_to(t.min(axis=0), (length, t.shape[1])))
            hi.append(np.broadcast_to(t.max(axis=0), (length, t.shape[1])))
            continue
        ext = np.vstack([t, np.repeat(t[-1:], max(0, length - len(t)), axis=0)])
        lo.append(minimum_filter1d(ext, 2 * reach + 1, axis=0, mode="nearest")[:length])
        hi.append(maximum_filter1d(ext, 2 * reach + 1, axis=0, mode="nearest")[:length])
    return np.stack(lo), np.stack(hi)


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

    def _nearest(self, queries: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """(class index, distance) of every query's nearest template: the answer of ``argmin``
        over ``class_distances``, by the search of the module docstring when distances are
        costly, else from the full distance matrix."""
        T, labels = self.templates_, self.template_labels_
        longest = max(len(s) for s in queries + T)
        window = _window(self.window, longest, longest)
        lengths = np.array([len(t) for t in T])
        q_lengths = np.array([len(q) for q in queries])
        band = lengths.mean() if window is None else min(lengths.mean(), 2 * window - 1)
        if q_lengths.mean() * band < SEARCH_CELLS:
            D = self._distances(queries, T)
            d = np.stack([D[:, labels == k].min(axis=1) for k in range(len(self.thresholds_))], axis=1)
            k = np.argmin(d, axis=1)
            return k, d[np.arange(len(k)), k]
        distance = _dtw_cc().distance_ndim
        q_len = int(q_lengths.max())
        # dtaidistance's band: |i - j| < window + |len(q) - len(t)|
        reach = None if window is None else window - 1 + int(np.abs(lengths[:, None] - q_lengths[None, :]).max())
        lo, hi = _envelopes(T, q_len, reach)
        firsts, lasts = np.stack([t[0] for t in T]), np.stack([t[-1] for t in T])
        single = lengths == 1
        out_k, out_d = np.empty(len(queries), dtype=int), np.empty(len(queries))
        for n, q in enumerate(queries):
            r = len(q)
            over = np.maximum(q[None] - hi[:, :r], 0.0)
            under = np.maximum(lo[:, :r] - q[None], 0.0)
            keogh = (over * over).sum(axis=(1, 2)) + (under * under).sum(axis=(1, 2))
            kim = ((q[0] - firsts) ** 2).sum(axis=1)
            if r > 1:
                kim = kim + np.where(single, 0.0, ((q[-1] - lasts) ** 2).sum(axis=1))
            bound = np.maximum(keogh, kim)
            best, best_k = np.inf, -1
            for j in np.argsort(bound, kind="stable").tolist():
                if bound[j] > best * best * (1.0 + _MARGIN):
                    break         # this bound and every later one: farther than the best
                limit = best * (1.0 + _MARGIN) if best < np.inf and best > 0 else 0.0
                d = distance(q, T[j], window=window or 0, max_dist=limit)
                k = int(labels[j])
                if d < best or (d == best and k < best_k):
                    best, best_k = d, k
            out_k[n], out_d[n] = best_k, best
        return out_k, out_d

    def predict(self, X) -> np.ndarray:
        sequences = self._checked(X)
        k, d_best = self._nearest(self._prepare(sequences))
        labels = self.classes_[k]
        if not self.null_rejection:
            return labels
        out = labels.astype(object)
        out[d_best > self.thresholds_[k]] = self.null_label
        return out
