"""MiniRocket (Dempster, Schmidt & Webb 2021) under the shared recogniser contract.

MiniRocket convolves each series with a fixed family of short kernels at many dilations and
keeps the proportion of positive values of each output; a ridge classifier with
cross-validated regularisation learns on those features.  It is among the most accurate
time-series classifiers of the UCR/UEA benchmarks for a fraction of their cost.

Any channel count; any length.  MiniRocket needs one length ``L`` for all series (``length``;
``None``: the longest training length, at least 9, MiniRocket's shortest kernel span, so that
no training sequence loses samples).  How a sequence of another length is brought to ``L`` is
the ``length_policy``:

* ``"resample"``: linear interpolation over normalised time, so a gesture performed faster or
  slower is stretched to the same span (what a stream's spotted segments need);
* ``"pad"``: zeros appended after the last sample (the convention of aeon's and the UEA
  archive's unequal-length benchmarks), keeping the samples and their rate as recorded; a
  sequence longer than ``L`` is resampled down to ``L`` (nothing is cut off);
* ``"auto"`` (default): the one of the two with the higher stratified ``cv``-fold
  cross-validated accuracy on the training data only; a tie, training series all of one length
  (both policies then see the same training data) or a class with fewer than 2 series (no
  stratified split) give ``"resample"``, the recogniser's behaviour before the policy existed.

The choice is learned state: ``length_policy_`` (and ``length_policy_scores_``, the
cross-validated accuracies, empty when no cross-validation ran) and is saved in the model file.
aeon is an optional dependency, imported when the recogniser is fitted.
"""

from __future__ import annotations

import numpy as np

from gestures.base import SequenceRecogniser
from gestures.errors import MissingDependencyError, TrainingDataError

__all__ = ["MiniRocketRecogniser", "MissingDependencyError", "resample_to_length", "pad_to_length",
           "LENGTH_POLICIES"]

_MIN_LENGTH = 9
_PROBES = 4   # training series kept to check a saved transform (gestures/modern/persistence.py)
#: the policies a fitted recogniser can hold (``"auto"`` chooses one of them when fitting)
LENGTH_POLICIES = ("resample", "pad")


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


def pad_to_length(x: np.ndarray, length: int) -> np.ndarray:
    """``(T, D)`` -> ``(length, D)``: zeros after the last sample; a longer sequence is
    resampled down to ``length`` instead of being cut."""
    T = len(x)
    if T >= length:
        return resample_to_length(x, length)
    return np.vstack([x, np.zeros((length - T, x.shape[1]))])


_TO_LENGTH = {"resample": resample_to_length, "pad": pad_to_length}


class MiniRocketRecogniser(SequenceRecogniser):
    """MiniRocket features + ``RidgeClassifierCV``; ``predict_proba`` is the softmax of the
    ridge decision values.

    Parameters: ``n_kernels`` (MiniRocket's feature count, rounded by it to a multiple of 84),
    ``length`` (the common length, see the module), ``length_policy`` (``"auto"``,
    ``"resample"`` or ``"pad"``, see the module), ``cv`` (folds of the ``"auto"`` choice),
    ``random_state`` (MiniRocket's kernel biases and the folds of the ``"auto"`` choice).
    """

    def __init__(self, n_kernels: int = 10000, length: int | None = None, length_policy: str = "auto",
                 cv: int = 5, random_state: int = 0):
        self.n_kernels = n_kernels
        self.length = length
        self.length_policy = length_policy
        self.cv = cv
        self.random_state = random_state

    def _batch(self, sequences, length: int, policy: str | None = None) -> np.ndarray:
        to_length = _TO_LENGTH[policy or self.length_policy_]
        return np.stack([to_length(s, length).T for s in sequences])  # (n, D, L)

    def _check_params(self) -> None:
        if self.length is not None and int(self.length) < _MIN_LENGTH:
            raise TrainingDataError(f"length must be None or at least {_MIN_LENGTH}, got {self.length}")
        if int(self.n_kernels) < 84:
            raise TrainingDataError(f"n_kernels must be at least 84, got {self.n_kernels}")
        if self.length_policy not in ("auto",) + LENGTH_POLICIES:
            raise TrainingDataError(f"length_policy must be 'auto', 'resample' or 'pad', got {self.length_policy!r}")
        if isinstance(self.cv, bool) or not isinstance(self.cv, (int, np.integer)) or self.cv < 2:
            raise TrainingDataError(f"cv must be a whole number of folds >= 2, got {self.cv!r}")

    def _train(self, sequences, y_index, L: int, policy: str):
        """(rocket, scaler, ridge, batch) fitted on ``sequences`` brought to ``L`` by ``policy``."""
        from sklearn.linear_model import RidgeClassifierCV
        from sklearn.preprocessing import StandardScaler

        X = self._batch(sequences, L, policy)
        rocket = _aeon_minirocket()(n_kernels=int(self.n_kernels), random_state=self.random_state).fit(X)
        F = rocket.transform(X)
        scaler = StandardScaler(with_mean=True).fit(F)
        ridge = RidgeClassifierCV(alphas=np.logspace(-3, 3, 10)).fit(scaler.transform(F), y_index)
        return rocket, scaler, ridge, X

    def _choose_policy(self, sequences, y_index, L: int) -> tuple[str, dict]:
        """The ``"auto"`` choice and the cross-validated accuracy of each policy (training data only)."""
        if self.length_policy != "auto":
            return self.length_policy, {}
        counts = np.bincount(y_index)
        if len({len(s) for s in sequences}) == 1 or counts.min() < 2:
            return "resample", {}
        from sklearn.model_selection import StratifiedKFold

        folds = StratifiedKFold(n_splits=int(min(self.cv, counts.min())), shuffle=True,
                                random_state=self.random_state).split(np.zeros(len(y_index)), y_index)
        hits = dict.fromkeys(LENGTH_POLICIES, 0)
        for train, test in folds:
            for policy in LENGTH_POLICIES:
                rocket, scaler, ridge, _ = self._train([sequences[i] for i in train], y_index[train], L, policy)
                F = scaler.transform(rocket.transform(self._batch([sequences[i] for i in test], L, policy)))
                hits[policy] += int(np.sum(ridge.predict(F) == y_index[test]))
        scores = {p: hits[p] / len(y_index) for p in LENGTH_POLICIES}
        return ("pad" if scores["pad"] > scores["resample"] else "resample"), scores

    def _fit(self, sequences, y_index) -> None:
        self._check_params()
        _aeon_minirocket()
        L = int(self.length) if self.length is not None else max(_MIN_LENGTH, max(len(s) for s in sequences))
        policy, scores = self._choose_policy(sequences, y_index, L)
        rocket, scaler, ridge, X = self._train(sequences, y_index, L, policy)
        self.length_, self.length_policy_, self.length_policy_scores_ = L, policy, scores
        self.rocket_, self.scaler_, self.ridge_ = rocket, scaler, ridge
        # a few training series, brought to L: a model file checks its rebuilt transform on them
        self.probe_ = X[:_PROBES].astype(np.float32)

    def _predict_proba(self, sequences) -> np.ndarray:
        F = self.scaler_.transform(self.rocket_.transform(self._batch(sequences, self.length_)))
        dec = self.ridge_.decision_function(F)
        if dec.ndim == 1:
            dec = np.stack([-dec, dec], axis=1)
        dec = dec - dec.max(axis=1, keepdims=True)
        return np.exp(dec * 5.0)  # ridge margins are around +-1; 5 spreads them into probabilities
