"""Static posture classifiers over windows of samples: multiclass SVM, k-NN and ANBC.

A posture sample is a short ``(N, D)`` window of frames of any sensor's features (for the Leap
tracker, :func:`gestures.leap.features.posture_features`).  The window is pooled into one
``D``-vector (the median of its samples by default: robust to the few frames a tracker gets
wrong, where seed 002 smooths with a moving average, ``pool="mean"``), then classified.
"""

from __future__ import annotations

import numpy as np

from gestures.base import SequenceRecogniser
from gestures.errors import TrainingDataError

__all__ = ["SVMPostureRecogniser", "KNNPostureRecogniser", "ANBCRecogniser"]


def _softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


class _PooledRecogniser(SequenceRecogniser):
    """Shared pooling: every window becomes the mean or median of its samples."""

    pool = "median"

    def _pooled(self, sequences) -> np.ndarray:
        if self.pool not in ("mean", "median"):
            raise TrainingDataError(f"pool must be 'mean' or 'median', got {self.pool!r}")
        f = np.median if self.pool == "median" else np.mean
        return np.array([f(s, axis=0) for s in sequences])


class SVMPostureRecogniser(_PooledRecogniser):
    """Multiclass SVM (scikit-learn ``SVC``, RBF kernel, one-vs-one) on standardised pooled
    windows, seed 002's posture classifier.  ``predict_proba`` is the softmax of the
    one-vs-rest decision values (whose arg-max is the SVM's own decision)."""

    def __init__(self, C: float = 10.0, gamma: str | float = "scale", pool: str = "median"):
        self.C = C
        self.gamma = gamma
        self.pool = pool

    def _fit(self, sequences, y_index) -> None:
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import StandardScaler
        from sklearn.svm import SVC

        model = make_pipeline(StandardScaler(), SVC(C=self.C, gamma=self.gamma, decision_function_shape="ovr"))
        self.model_ = model.fit(self._pooled(sequences), y_index)

    def _predict_proba(self, sequences) -> np.ndarray:
        dec = self.model_.decision_function(self._pooled(sequences))
        if dec.ndim == 1:  # two classes: one signed margin
            dec = np.stack([-dec, dec], axis=1)
        return _softmax(dec)


class KNNPostureRecogniser(_PooledRecogniser):
    """k nearest neighbours (Euclidean, standardised pooled windows), seed 002's first baseline."""

    def __init__(self, n_neighbors: int = 5, pool: str = "median"):
        self.n_neighbors = n_neighbors
        self.pool = pool

    def _fit(self, sequences, y_index) -> None:
        from sklearn.neighbors import KNeighborsClassifier
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import StandardScaler

        if int(self.n_neighbors) < 1:
            raise TrainingDataError(f"n_neighbors must be at least 1, got {self.n_neighbors}")
        k = min(int(self.n_neighbors), len(sequences))
        model = make_pipeline(StandardScaler(), KNeighborsClassifier(n_neighbors=k))
        self.model_ = model.fit(self._pooled(sequences), y_index)
        self.n_classes_fit_ = int(y_index.max()) + 1

    def _predict_proba(self, sequences) -> np.ndarray:
        p = self.model_.predict_proba(self._pooled(sequences))
        return p + 1e-12  # a row of zeros cannot happen, but keep the normalisation safe


class ANBCRecogniser(_PooledRecogniser):
    """Adaptive Naive Bayes Classifier (Gillian, Knapp & O'Modhrain 2011; GRT's ``ANBC``).

    Per class ``k`` and channel ``j`` a Gaussian ``N(mu_kj, sigma_kj)``; a sample's score for a
    class is its weighted log-likelihood ``lambda_k(x) = sum_j w_kj log N(x_j; mu_kj, sigma_kj)``
    (weights 1 unless given per channel).  Per-class null rejection as in GRT: the class's
    threshold is ``mean - null_rejection_coeff * std`` of ``lambda_k`` over its own training
    samples; with ``null_rejection`` on, a sample scoring below its best class's threshold is
    answered ``null_label``.  ``predict_proba`` is the normalised likelihood over the classes.
    ``min_sigma`` floors each spread (a channel constant in one class would otherwise make
    every other value impossible).
    """

    def __init__(self, null_rejection: bool = False, null_rejection_coeff: float = 3.0, null_label=None,
                 weights=None, min_sigma: float = 1e-3, pool: str = "median"):
        self.null_rejection = null_rejection
        self.null_rejection_coeff = null_rejection_coeff
        self.null_label = null_label
        self.weights = weights
        self.min_sigma = min_sigma
        self.pool = pool

    def _loglik(self, x: np.ndarray, mu=None, sigma=None, w=None) -> np.ndarray:
        mu = self.mu_ if mu is None else mu
        sigma = self.sigma_ if sigma is None else sigma
        w = self.w_ if w is None else w
        z = (x[:, None, :] - mu[None]) / sigma[None]
        return np.sum(w[None] * (-0.5 * z * z - np.log(sigma[None]) - 0.5 * np.log(2 * np.pi)), axis=2)

    def _fit(self, sequences, y_index) -> None:
        x = self._pooled(sequences)
        K, D = int(y_index.max()) + 1, x.shape[1]
        if self.weights is None:
            w = np.ones((K, D))
        else:
            w = np.broadcast_to(np.asarray(self.weights, dtype=float), (K, D)).copy()
            if not np.all(np.isfinite(w)) or np.any(w < 0):
                raise TrainingDataError("ANBC weights must be finite and non-negative")
        mu = np.array([x[y_index == k].mean(axis=0) for k in range(K)])
        sigma = np.array([x[y_index == k].std(axis=0) for k in range(K)])
        sigma = np.maximum(sigma, float(self.min_sigma))
        ll = self._loglik(x, mu, sigma, w)
        own = ll[np.arange(len(x)), y_index]
        thr = np.array([own[y_index == k].mean() - float(self.null_rejection_coeff) * own[y_index == k].std()
                        for k in range(K)])
        self.mu_, self.sigma_, self.w_, self.thresholds_ = mu, sigma, w, thr

    def _predict_proba(self, sequences) -> np.ndarray:
        return _softmax(self._loglik(self._pooled(sequences)))

    def predict(self, X) -> np.ndarray:
        sequences = self._checked(X)
        ll = self._loglik(self._pooled(sequences))
        k = np.argmax(ll, axis=1)
        labels = self.classes_[k]
        if not self.null_rejection:
            return labels
        rejected = ll[np.arange(len(k)), k] < self.thresholds_[k]
        out = labels.astype(object)
        out[rejected] = self.null_label
        return out
