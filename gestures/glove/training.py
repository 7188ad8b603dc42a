"""A simulated surgeon's training session and gesture library (seed 000 §2.3, as ``bench hals``).

The training session is a 10 s rest recording, which sets the energy thresholds of the
segmenter, then ``repetitions`` repetitions of each gesture (with the training session's sensor
glitches), segmented by energy; the library is trained on those segments.  The procedure the
library later serves is another session (:meth:`Surgeon.new_session`): another day.
"""

from __future__ import annotations

from gestures.glove.features import FEATURE_NAMES, RELEVANCE
from gestures.glove.simulator import GESTURES, Surgeon

__all__ = ["train_surgeon_library"]


def train_surgeon_library(surgeon: Surgeon, repetitions: int = 30, random_state: int = 0, gestures=GESTURES):
    """``(library, segmenter)`` trained on a training session of ``surgeon``."""
    from gestures.hals import EnergySegmenter, GestureLibrary

    segmenter = EnergySegmenter(rate_hz=surgeon.difficulty.rate_hz).fit(surgeon.rest_recording(10.0).features)
    X, y = [], []
    for g in gestures:
        rec = surgeon.perform([g] * repetitions, glitches=True)
        for seg in segmenter.segment(rec.features):
            X.append(rec.features[seg.start:seg.end])
            y.append(g)
    library = GestureLibrary(relevance=RELEVANCE, feature_names=FEATURE_NAMES, random_state=random_state).fit(X, y)
    return library, segmenter
