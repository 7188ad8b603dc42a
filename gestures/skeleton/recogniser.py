"""Seed 003's recogniser: Laban features, Algorithm 1 resampling, K-means symbols, one banded
left-right discrete HMM per gesture."""

from __future__ import annotations

import numpy as np

from gestures.base import SequenceRecogniser
from gestures.discrete_hmm import DiscreteHMMRecogniser
from gestures.skeleton.features import lma_features
from gestures.skeleton.joints import N_CHANNELS

__all__ = ["LabanHMMRecogniser"]


class LabanHMMRecogniser(SequenceRecogniser):
    """Skeleton sequences ``(T, 57)`` -> command, as in seed 003 §III-IV.

    Each sequence is normalised to the user's own frame and size (eq. 1-4) and described frame
    by frame by 27 Laban features (eq. 5-8, :func:`~gestures.skeleton.features.lma_features`);
    the feature sequence is resampled to ``T`` frames (Algorithm 1), quantised into
    ``n_symbols`` K-means symbols and scored by one left-right banded discrete HMM per class
    (:class:`~gestures.discrete_hmm.DiscreteHMMRecogniser`, which holds everything learnt, as
    ``hmm_``).  Parameters are those of seed 003 §IV where it gives them (T = 60, 12 symbols);
    the number of states and the band are this implementation's choice.  The features are
    not standardised before K-means: they already share units (hip-to-neck lengths, radians,
    unit-vector components), and standardising would inflate the noise of a nearly constant
    feature (the torso normal of a gesture made with the arms only) to the weight of the
    informative ones (measured: 0.82 against 1.00 accuracy on held-out simulated users).
    """

    min_length = 2

    def __init__(self, T: int = 60, n_symbols: int = 12, n_states: int = 8, band: int = 3,
                 resample_eps: float = 0.05, n_iter: int = 20, smooth: int = 5, random_state: int = 0):
        self.T = T
        self.n_symbols = n_symbols
        self.n_states = n_states
        self.band = band
        self.resample_eps = resample_eps
        self.n_iter = n_iter
        self.smooth = smooth
        self.random_state = random_state

    def features(self, sequences) -> list[np.ndarray]:
        """The Laban feature sequence of each skeleton sequence."""
        return [lma_features(s, smooth=self.smooth) for s in sequences]

    def _hmm(self) -> DiscreteHMMRecogniser:
        return DiscreteHMMRecogniser(n_states=self.n_states, n_symbols=self.n_symbols, topology="left-right",
                                     band=self.band, resample_to=self.T, resample_eps=self.resample_eps,
                                     n_iter=self.n_iter, standardise=False, random_state=self.random_state)

    def _fit(self, sequences, y_index) -> None:
        from gestures.errors import FeatureCountError

        if sequences[0].shape[1] != N_CHANNELS:
            raise FeatureCountError(f"skeleton frames must have {N_CHANNELS} channels (19 joints x 3); "
                                    f"got {sequences[0].shape[1]}")
        hmm = self._hmm().fit(self.features(sequences), y_index)  # labels as indices; classes_ set by fit
        self.hmm_ = hmm

    def _predict_proba(self, sequences) -> np.ndarray:
        return self.hmm_.predict_proba(self.features(sequences))

    def fit_features(self, features, y) -> "LabanHMMRecogniser":
        """Fit on Laban feature sequences already computed by :meth:`features` (what ``fit``
        does after extracting them); for evaluations that reuse one extraction across folds."""
        hmm = self._hmm().fit(features, y)
        self.hmm_ = hmm
        self.classes_ = hmm.classes_
        self.n_channels_ = N_CHANNELS
        return self

    def predict_features(self, features) -> np.ndarray:
        """Predict from Laban feature sequences (see :meth:`fit_features`)."""
        if not hasattr(self, "hmm_"):
            from gestures.errors import NotFittedError
            raise NotFittedError("LabanHMMRecogniser is not fitted: call fit first")
        return self.hmm_.predict(features)
