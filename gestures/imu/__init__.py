"""Continuous wrist-IMU gesture recognition (seed 001): spotting network, lower and upper HMMs.

Pipeline: :mod:`simulator` (data) -> :mod:`preprocessing` (eq. 2-3) -> :mod:`spotting`
(eq. 1 and the two counters) -> :mod:`lower_hmm` (§2.2.2) -> :mod:`upper_hmm` (eq. 9-14);
:mod:`recogniser` trains and runs the layers together (:class:`ImuRecogniser`, the estimator),
:mod:`streaming` runs them sample by sample, :mod:`persistence` saves and loads a trained
recogniser.
"""

from gestures.imu.recogniser import ImuRecogniser, recognise_session, train_recogniser
from gestures.imu.simulator import COMMANDS, DIFFICULTY, simulate_session
from gestures.imu.streaming import StreamGap, StreamingRecogniser

__all__ = ["COMMANDS", "DIFFICULTY", "simulate_session", "ImuRecogniser", "train_recogniser",
           "recognise_session", "StreamingRecogniser", "StreamGap"]
