"""The lower layer of seed 001 on isolated raw recordings of any IMU at any rate.

:class:`IsolatedImuRecogniser` is the preprocessing of §2.2.1 (low-pass, moving-mean
deviation, optionally the gravity frame: :class:`~gestures.imu.preprocessing.FeatureExtractor`)
followed by the lower HMMs of §2.2.2 (:class:`~gestures.imu.lower_hmm.LowerHMMClassifier`),
as one estimator of the shared contract.  It is for a user who brings recordings that are
already cut into gestures -- from another wrist sensor, at another rate, with other labels --
and needs neither spotting nor the upper HMM's command context (for those, train
:class:`~gestures.imu.recogniser.ImuRecogniser` on continuous sessions).

The rate-dependent settings follow ``rate_hz``: the cut-off (5 Hz, or 0.4 x the rate on
streams slower than 12.5 Hz), the 100 ms moving mean, and the lower layer's 1 s windows moving
0.2 s (:func:`~gestures.imu.lower_hmm.windows_for_rate`) unless ``lower`` is given.
"""

from __future__ import annotations

import numpy as np
from sklearn.base import clone

from gestures.base import SequenceRecogniser
from gestures.errors import GestureError
from gestures.imu.lower_hmm import LowerHMMClassifier, windows_for_rate
from gestures.imu.preprocessing import FRAMES, MEAN_WINDOW_S, FeatureExtractor, check_rate, signal_cutoff

__all__ = ["IsolatedImuRecogniser"]


class IsolatedImuRecogniser(SequenceRecogniser):
    """Raw IMU recordings ``(T, channels)`` at ``rate_hz`` -> gesture label.

    Parameters
    ----------
    rate_hz : the recordings' sampling rate (150 Hz: the project's wrist IMU).
    frame : ``"gravity"`` (vectors turned so that the forearm's vertical is ``z``; needs the
        accelerometer first and a multiple of 3 channels) or ``"sensor"`` (any channel count).
    cutoff_hz : low-pass cut-off; ``None`` derives it from the rate (see the module).
    mean_window_s : the moving mean of the deviation vector (100 ms).
    lower : an unfitted :class:`LowerHMMClassifier` (cloned); ``None``: the seed's settings
        with its windows converted to samples at ``rate_hz``.

    Learned state: ``lower_`` (the fitted lower HMMs over the observation vectors),
    ``classes_``, ``n_channels_``.
    """

    def __init__(self, rate_hz: float = 150.0, frame: str = "gravity", cutoff_hz: float | None = None,
                 mean_window_s: float = MEAN_WINDOW_S, lower: LowerHMMClassifier | None = None):
        self.rate_hz = rate_hz
        self.frame = frame
        self.cutoff_hz = cutoff_hz
        self.mean_window_s = mean_window_s
        self.lower = lower

    def _features(self, channels: int) -> FeatureExtractor:
        return FeatureExtractor(self.rate_hz, self.frame, self.cutoff_hz, self.mean_window_s, channels=channels)

    def fit(self, X, y) -> "IsolatedImuRecogniser":
        # settings first: an impossible rate or cut-off is refused before any work
        rate = check_rate(self.rate_hz)
        signal_cutoff(rate, self.cutoff_hz)
        if self.frame not in FRAMES:
            raise GestureError(f"frame must be one of {FRAMES}, got {self.frame!r}")
        if self.lower is not None and not isinstance(self.lower, LowerHMMClassifier):
            raise GestureError(f"lower must be a LowerHMMClassifier, got {type(self.lower).__name__}")
        return super().fit(X, y)

    def _fit(self, sequences: list[np.ndarray], y_index: np.ndarray) -> None:
        features = self._features(sequences[0].shape[1])
        V = [self._vectors(features, x) for x in sequences]
        lower = clone(self.lower) if self.lower is not None else LowerHMMClassifier(**windows_for_rate(self.rate_hz))
        lower.fit(V, y_index)
        self.lower_ = lower

    @staticmethod
    def _vectors(features: FeatureExtractor, x: np.ndarray) -> np.ndarray:
        features.reset()     # every recording starts a stream
        return features.transform(x)

    def _predict_proba(self, sequences: list[np.ndarray]) -> np.ndarray:
        features = self._features(self.n_channels_)
        return self.lower_.predict_proba([self._vectors(features, x) for x in sequences])

    def predict(self, X) -> np.ndarray:
        """The lower layer's majority decision of each recording (ties by likelihood)."""
        sequences = self._checked(X)
        features = self._features(self.n_channels_)
        index = self.lower_.predict([self._vectors(features, x) for x in sequences])
        return self.classes_[np.asarray(index, dtype=int)]
