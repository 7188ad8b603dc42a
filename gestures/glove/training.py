"""A simulated surgeon's training session and gesture library (seed 000 §2.3, as ``bench hals``).

The training session is a 10 s rest recording, which sets the energy thresholds of the
segmenter, then ``repetitions`` repetitions of each gesture (with the training session's sensor
glitches), segmented by energy; the library is trained on those segments.  The procedure the
library later serves is another session (:meth:`Surgeon.new_session`): another day.

:func:`prompted_records` is the one prompted-repetition loop (perform each gesture
``repetitions`` times, segment by energy, label every segment with the prompted gesture): the
training session, the pooled library of other surgeons and a new surgeon's calibration
repetitions (``bench hals --new-surgeon``) all record through it.
"""

from __future__ import annotations

from gestures.glove.features import FEATURE_NAMES, RELEVANCE
from gestures.glove.simulator import GESTURES, Surgeon

__all__ = ["prompted_records", "rest_recording_and_segmenter", "rest_segmenter", "train_surgeon_library"]

#: seconds of still hand recorded to set the segmenter's energy thresholds
REST_SECONDS = 10.0


def rest_segmenter(surgeon: Surgeon, seconds: float = REST_SECONDS):
    """An :class:`~gestures.hals.EnergySegmenter` whose thresholds come from a rest recording
    of ``surgeon`` (the recording is made now, so it is part of the surgeon's session)."""
    return rest_recording_and_segmenter(surgeon, seconds)[1]


def rest_recording_and_segmenter(surgeon: Surgeon, seconds: float = REST_SECONDS):
    """``(rest features (T, D), segmenter)``: the rest recording made now and the segmenter it sets;
    a new surgeon's calibration also keeps the recording, as that day's rest posture
    (:mod:`gestures.hals.day_shift`)."""
    from gestures.hals import EnergySegmenter

    rest = surgeon.rest_recording(seconds).features
    return rest, EnergySegmenter(rate_hz=surgeon.difficulty.rate_hz).fit(rest)


def prompted_records(surgeon: Surgeon, segmenter, repetitions: int, glitches: bool = True,
                     gestures=GESTURES) -> tuple[list, list]:
    """``(records, labels)``: ``surgeon`` performs each of ``gestures`` ``repetitions`` times in a
    row (gesture order), each run segmented by energy with ``segmenter``; every segment is
    labelled with the prompted gesture.  ``glitches``: the training session's sensor errors."""
    X, y = [], []
    for g in gestures:
        rec = surgeon.perform([g] * repetitions, glitches=glitches)
        for seg in segmenter.segment(rec.features):
            X.append(rec.features[seg.start:seg.end])
            y.append(g)
    return X, y


def train_surgeon_library(surgeon: Surgeon, repetitions: int = 30, random_state: int = 0, gestures=GESTURES):
    """``(library, segmenter)`` trained on a training session of ``surgeon``."""
    from gestures.hals import GestureLibrary

    segmenter = rest_segmenter(surgeon)
    X, y = prompted_records(surgeon, segmenter, repetitions, glitches=True, gestures=gestures)
    library = GestureLibrary(relevance=RELEVANCE, feature_names=FEATURE_NAMES, random_state=random_state).fit(X, y)
    return library, segmenter
