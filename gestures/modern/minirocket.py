"""MiniRocket (Dempster, Schmidt & Webb 2021) under the shared recogniser contract.

MiniRocket convolves each series with a fixed family of short kernels at many dilations and
keeps the proportion of positive values of each output; a ridge classifier with
cross-validated regularisation learns on those features.  It is among the most accurate
time-series classifiers of the UCR/UEA benchmarks for a fraction of their cost.

Any channel count; any length: every sequence is resampled linearly to ``length`` samples
(``None``: the longest training length, at least 9, MiniRocket's shortest kernel span, so that
no training sequence loses samples), so
sequences of different lengths (and a stream's spotted segments) all fit.  aeon is an optional
dependency, imported when the recogniser is fitted.
"""

from __future__ import annotations

import numpy as np

from gestures.base import SequenceRecogniser
from gestures.errors import MissingDependencyError, TrainingDataError

__all__ = ["MiniRocketRecogniser", "MissingDependencyError", "resample_to_length"]

_MIN_LENGTH = 9
_PROBES = 4   # training series kept to check a saved transform (gestures/modern/persistence.py)


def _aeon_minirocket():
    try:
        from aeon.transformations.collection.convolution_based import MiniRocket
    except ImportError:  # pragma: no cover - exercised only without aeon
        raise MissingDependencyError("MiniRocketRecogniser needs aeon: pip install therblig[bench]") from None
    return MiniRocket


def resample_to_length(x: np.ndarray, length: int) -> np.ndarray:
    """``(T, D)`` -> ``(length, D)`` by linear interpolation over normalised time."""
    T = len(x)
    if T == length:
        return x
    if T == 1:
        return np.repeat(x, length, axis=0)
    src = np.linspace(0.0, 1.0, T)
    dst = np.linspace(0.0, 1.0, length)
    return np.stack([np.interp(dst, src, x[:, j]) for j in range(x.shape[1])], axis=1)


class MiniRocketRecogniser(SequenceRecogniser):
    """MiniRocket features + ``RidgeClassifierCV``; ``predict_proba`` is the softmax of the
    ridge decision values.

    Parameters: ``n_kernels`` (MiniRocket's feature count, rounded by it to a multiple of 84),
    ``length`` (resampling length, see the module), ``random_state``.
    """

    def __init__(self, n_kernels: int = 10000, length: int | None = None, random_state: int = 0):
        self.n_kernels = n_kernels
        self.length = length
        self.random_state = random_state

    def _batch(self, sequences, length: int) -> np.ndarray:
        return np.stack([resample_to_length(s, length).T for s in sequences])  # (n, D, L)

    def _fit(self, sequences, y_index) -> None:
        from sklearn.linear_model import RidgeClassifierCV
        from sklearn.preprocessing import StandardScaler

        MiniRocket = _aeon_minirocket()
        if self.length is not None and int(self.length) < _MIN_LENGTH:
            raise TrainingDataError(f"length must be None or at least {_MIN_LENGTH}, got {self.length}")
        if int(self.n_kernels) < 84:
            raise TrainingDataError(f"n_kernels must be at least 84, got {self.n_kernels}")
        L = int(self.length) if self.length is not None else max(_MIN_LENGTH, max(len(s) for s in sequences))
        X = self._batch(sequences, L)
        rocket = MiniRocket(n_kernels=int(self.n_kernels), random_state=self.random_state).fit(X)
        F = rocket.transform(X)
        scaler = StandardScaler(with_mean=True).fit(F)
        ridge = RidgeClassifierCV(alphas=np.logspace(-3, 3, 10)).fit(scaler.transform(F), y_index)
        self.length_, self.rocket_, self.scaler_, self.ridge_ = L, rocket, scaler, ridge
        # a few training series, resampled: a model file checks its rebuilt transform on them
        self.probe_ = X[:_PROBES].astype(np.float32)

    def _predict_proba(self, sequences) -> np.ndarray:
        F = self.scaler_.transform(self.rocket_.transform(self._batch(sequences, self.length_)))
        dec = self.ridge_.decision_function(F)
        if dec.ndim == 1:
            dec = np.stack([-dec, dec], axis=1)
        dec = dec - dec.max(axis=1, keepdims=True)
        return np.exp(dec * 5.0)  # ridge margins are around +-1; 5 spreads them into probabilities
