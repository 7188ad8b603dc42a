"""End to end on the simulated glove: train on one session, stream a held-out session."""

import logging

import numpy as np
import pytest

from gestures.base import GestureEvent
from gestures.errors import FeatureCountError, FeatureSetMismatchError, InvalidSampleError
from gestures.glove import FEATURE_NAMES, RELEVANCE, glove_features
from gestures.glove.simulator import GESTURES, Surgeon
from gestures.hals import (EnergySegmenter, GestureLibrary, OnlineRecogniser, SarsaWeight,
                           StreamingRecogniser)

logging.getLogger("hmmlearn").setLevel(logging.ERROR)


@pytest.fixture(scope="module")
def surgeon_library():
    surgeon = Surgeon(21)
    seg = EnergySegmenter().fit(surgeon.rest_recording(8.0).features)
    X, y = [], []
    for g in GESTURES:
        rec = surgeon.perform([g] * 12, glitches=True)
        for s in seg.segment(rec.features):
            X.append(rec.features[s.start:s.end])
            y.append(g)
    lib = GestureLibrary(relevance=RELEVANCE, feature_names=FEATURE_NAMES).fit(X, y)
    surgeon.new_session()                       # the held-out day
    return surgeon, seg, lib


def test_held_out_glove_session_streams_into_timed_events(surgeon_library):
    surgeon, seg, lib = surgeon_library
    order = ["forceps", "grabbing", "scissors", "scissors", "grabbing", "forceps",
             "grabbing", "forceps", "scissors"]
    rec = surgeon.perform(order, unintended=False)
    stream = StreamingRecogniser(OnlineRecogniser(lib, SarsaWeight(random_state=0)), seg)
    events = []
    for k, frame in enumerate(rec.features):
        events += stream.push(k / rec.rate_hz, frame)
    events += stream.flush()
    assert len(events) == len(order) and all(isinstance(e, GestureEvent) for e in events)
    times = [(e.start, e.end) for e in events]
    assert all(e.segment.start_time == e.start and e.details["status"] in ("pending", "ok", "bad")
               for e in events)
    assert all(a < b for a, b in times) and all(b1 <= a2 for (_, b1), (a2, _) in
                                                zip(times, times[1:]))
    truth = [(a / rec.rate_hz, b / rec.rate_hz) for _, a, b in rec.events]
    for (a, b), (ta, tb) in zip(times, truth):
        assert abs(a - ta) < 0.5 and abs(b - tb) < 0.5
    correct = sum(e.label == g for e, g in zip(events, order))
    assert correct >= 8
    assert all(0.0 <= e.confidence <= 1.0 for e in events)


def test_raw_glove_frames_through_the_feature_function(surgeon_library):
    surgeon, seg, lib = surgeon_library
    rec = surgeon.perform(["scissors"], unintended=False)
    frames = rec.frames(surgeon.hand)          # (T, 5, 4, 4, 4) joint transforms T_ij^0
    stream = StreamingRecogniser(lib, seg, features=glove_features)
    events = [e for k, f in enumerate(frames) for e in stream.push(k / rec.rate_hz, f)] + stream.flush()
    assert [e.label for e in events] == ["scissors"]


def test_bad_frames_raise_and_leave_the_stream_unchanged(surgeon_library):
    surgeon, seg, lib = surgeon_library
    stream = StreamingRecogniser(lib, seg)
    rec = surgeon.rest_recording(1.0)
    for k, f in enumerate(rec.features[:10]):
        stream.push(k / rec.rate_hz, f)
    with pytest.raises(InvalidSampleError):
        stream.push(0.2, np.full(22, np.nan))
    with pytest.raises(FeatureCountError):
        stream.push(0.2, np.zeros(21))
    assert stream._k == 10 and stream.segmenter._k == 10
    stream.reset()
    assert stream._k == 0 and stream.segmenter._k == 0


def test_segmenter_for_another_feature_set_is_refused(surgeon_library):
    _, _, lib = surgeon_library
    other = EnergySegmenter().fit(np.random.default_rng(0).normal(size=(200, 5)))
    with pytest.raises(FeatureSetMismatchError):
        StreamingRecogniser(lib, other)
