"""Adapting the gesture spotter's output bias to a new user (gestures/imu/spot_adaptation.py)."""

import copy
from dataclasses import replace

import numpy as np
import pytest

from gestures.errors import GestureError, TrainingDataError
from gestures.imu.adaptation import UserAdaptation
from gestures.imu.persistence import load_recogniser, save_recogniser
from gestures.imu.simulator import simulate_session
from gestures.imu.spot_adaptation import MIN_BATCH_WEIGHT, SpotterAdaptation
from gestures.imu.spotting import GestureSpotter
from tests.imu_helpers import POPULATION, small_model

NEW_USER = 2  # small_model() is trained on users 0 and 1


def _frames(rng, n, level):
    """Toy spotting features: rest around 0, gesture frames around ``level`` (3 features)."""
    return rng.normal(0.0, 0.5, (n, 3)) + level


def _toy_spotter():
    rng = np.random.default_rng(0)
    X = np.vstack([_frames(rng, 400, 0.0), _frames(rng, 400, 2.0)])
    y = np.r_[np.zeros(400), np.ones(400)]
    return GestureSpotter(n_hidden=4, epochs=200, max_restarts=0).fit(X, y)


def _weak_user(rng, level=1.0):
    """A user whose gestures lie nearer the rest than the trained users' (level 2)."""
    X = np.vstack([_frames(rng, 300, 0.0), _frames(rng, 300, level)])
    return X, np.r_[np.zeros(300), np.ones(300)]


def test_calibration_on_a_weak_user_lowers_the_threshold_and_finds_more_of_their_gesture_frames():
    trained = _toy_spotter()
    spotter = copy.deepcopy(trained)
    X, y = _weak_user(np.random.default_rng(1))
    adaptation = SpotterAdaptation(spotter, forgetting=0.05).calibrate(X, y)
    assert adaptation.offset_ > 0.3
    assert spotter.b2_ == pytest.approx(trained.b2_ + adaptation.offset_)
    test, truth = _weak_user(np.random.default_rng(2))
    gest = truth == 1
    assert spotter.predict(test)[gest].mean() > trained.predict(test)[gest].mean() + 0.05
    assert spotter.score(test, truth) > trained.score(test, truth)


def test_calibration_on_a_strong_user_raises_the_threshold():
    spotter = _toy_spotter()
    X, y = _weak_user(np.random.default_rng(1), level=3.5)
    rng = np.random.default_rng(3)
    X[:300] = rng.normal(0.0, 0.5, (300, 3)) + 0.8   # and restless between gestures
    assert SpotterAdaptation(spotter, forgetting=0.05).calibrate(X, y).offset_ < -0.3


def test_the_prior_keeps_the_trained_threshold_when_the_evidence_is_weak():
    spotter = _toy_spotter()
    X, y = _weak_user(np.random.default_rng(1))
    free = SpotterAdaptation(copy.deepcopy(spotter), forgetting=0.05).calibrate(X, y).offset_
    tight = SpotterAdaptation(copy.deepcopy(spotter), forgetting=0.05, prior_sd=0.01).calibrate(X, y).offset_
    assert abs(tight) < 0.05 < abs(free)


def test_online_batches_fade_with_the_forgetting_rate_and_are_dropped_when_negligible():
    rng = np.random.default_rng(4)
    slow = SpotterAdaptation(_toy_spotter(), forgetting=0.05)
    fast = SpotterAdaptation(_toy_spotter(), forgetting=1.0)
    weak_g, strong_g = _frames(rng, 100, 1.0), _frames(rng, 100, 3.5)
    rest = _frames(rng, 100, 0.0)
    for a in (slow, fast):
        for _ in range(5):
            a.observe(weak_g, rest)    # a weak user first ...
        a.observe(strong_g, rest)      # ... who then waves strongly once
    # total forgetting: only the last command counts; slow forgetting still remembers the weak ones
    assert fast.info()["online_batches"] == 1
    assert slow.info()["online_batches"] == 6
    assert slow.offset_ > fast.offset_
    n = int(np.ceil(np.log(MIN_BATCH_WEIGHT) / np.log(0.95))) + 2
    for _ in range(n):
        slow.observe(strong_g, rest)
    # the batches kept are those whose weight 0.95**age is still >= MIN_BATCH_WEIGHT: ages 0..89
    assert slow.info()["online_batches"] == int(np.floor(np.log(MIN_BATCH_WEIGHT) / np.log(0.95))) + 1 == 90


def test_bad_spotter_calibration_is_refused_and_changes_nothing():
    spotter = _toy_spotter()
    bias = spotter.b2_
    adaptation = SpotterAdaptation(spotter, forgetting=0.05)
    X, y = _weak_user(np.random.default_rng(1))
    with pytest.raises(TrainingDataError, match="both"):
        adaptation.calibrate(X, np.ones(len(X)))
    with pytest.raises(TrainingDataError, match="labels"):
        adaptation.calibrate(X, y[:-1])
    assert spotter.b2_ == bias and adaptation.offset_ == 0.0
    with pytest.raises(GestureError, match="forgetting"):
        SpotterAdaptation(spotter, forgetting=-0.1)
    with pytest.raises(GestureError, match="prior_sd"):
        SpotterAdaptation(spotter, forgetting=0.1, prior_sd=0.0)
    with pytest.raises(GestureError, match="not fitted"):
        SpotterAdaptation(GestureSpotter(), forgetting=0.1)


def test_user_calibration_adapts_a_private_spotter_and_leaves_the_shared_one_alone():
    model = small_model()
    bias = model.spotter_.b2_
    cal = simulate_session(NEW_USER, 10000, POPULATION, commands=list(range(5)) * 2)
    adapted = UserAdaptation(model).calibrate(cal.samples, cal.segments)
    assert adapted.spotting_.offset_ != 0.0
    assert adapted.model_.spotter_.b2_ == pytest.approx(bias + adapted.spotting_.offset_)
    assert model.spotter_.b2_ == bias
    kept = UserAdaptation(model, adapt_spotter=False).calibrate(cal.samples, cal.segments)
    assert kept.model_.spotter_.b2_ == bias


def test_a_saved_adapted_recogniser_keeps_its_spotter_offset(tmp_path):
    model = small_model()
    cal = simulate_session(NEW_USER, 10000, POPULATION, commands=list(range(5)) * 2)
    adapted = UserAdaptation(model).calibrate(cal.samples, cal.segments)
    assert abs(adapted.spotting_.offset_) > 1e-3
    path = save_recogniser(adapted.model_, tmp_path / "user2.npz")
    loaded = load_recogniser(path)
    # the file holds the network's float32 bias: the offset survives to float32 precision
    assert loaded.spotter_.b2_ == pytest.approx(adapted.model_.spotter_.b2_, abs=1e-6)
    assert loaded.spotter_.b2_ != pytest.approx(model.spotter_.b2_, abs=1e-4)


def test_a_calibration_recording_without_rest_is_refused_before_anything_moves():
    model = small_model()
    cal = simulate_session(NEW_USER, 10000, POPULATION, commands=list(range(5)))
    first, last = cal.segments[0].start, cal.segments[-1].end
    # each prompted gesture runs on to the next one's start, so no rest frame is left
    ends = [s.start for s in cal.segments[1:]] + [last]
    cropped = [replace(s, start=s.start - first, end=e - first) for s, e in zip(cal.segments, ends)]
    adaptation = UserAdaptation(model)
    codebook = adaptation.model_.lower_.centroids_.copy()
    with pytest.raises(TrainingDataError, match="no rest between its prompted gestures"):
        adaptation.calibrate(cal.samples[first:last], cropped)
    assert adaptation.spotting_.offset_ == 0.0
    np.testing.assert_array_equal(adaptation.model_.lower_.centroids_, codebook)


def test_an_online_spotting_stream_teaches_segments_as_gesture_and_the_rest_as_rest():
    model = small_model()
    adaptation = UserAdaptation(model, online_spotting=True, min_posterior=0.0)
    seen = []
    original = adaptation.spotting_.observe

    def record(gesture, rest):
        seen.append((len(gesture), len(rest)))
        original(gesture, rest)

    adaptation.spotting_.observe = record
    test = simulate_session(NEW_USER, 7, POPULATION)
    events = adaptation.stream().run(test.timestamps, test.samples)
    assert len(seen) == len(events) > 0
    for (n_gesture, n_rest), e in zip(seen, events):
        assert n_gesture == e.segment.end - e.segment.start      # every frame of the segment
    assert all(n_rest > 0 for _, n_rest in seen[1:])             # the rests between gestures
    assert adaptation.spotting_.info()["online_batches"] == len(events)


def test_soft_context_counts_the_filters_expected_transitions():
    adaptation = UserAdaptation(small_model(), online_lower=False, soft_context=True)
    sure = adaptation._expected_transitions(np.eye(5)[2], np.eye(5)[0])
    np.testing.assert_allclose(sure, np.outer(np.eye(5)[2], np.eye(5)[0]))  # sure of both: one count
    tie = adaptation._expected_transitions(np.array([0.5, 0.5, 0, 0, 0]), np.array([0, 0, 0.4, 0.6, 0]))
    assert tie.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(tie.sum(axis=0), [0, 0, 0.4, 0.6, 0], atol=1e-12)  # columns: the posterior
    assert tie[0, 2] > 0 and tie[1, 2] > 0 and tie[0, 3] > 0 and tie[1, 3] > 0
    adaptation.observe(2)
    adaptation.observe(0, posterior=np.array([0.7, 0.3, 0, 0, 0]), previous_belief=np.eye(5)[2])
    np.testing.assert_allclose(adaptation.transition_counts_[2, :2], [0.7, 0.3])


# -- the online spotting stream's labelled frames (loose ends of stop 13) ---------------------

def _indexed_stream(n_frames):
    """An online-spotting stream whose kept spotting rows are their own frame index."""
    stream = UserAdaptation(small_model(), online_spotting=True).stream()
    stream.spot.history.clear()
    stream.spot.history.extend(np.full(3, f, dtype=float) for f in range(n_frames))
    stream.frame = n_frames - 1
    return stream


def test_rest_leaves_out_every_segment_the_spotter_opened_and_the_margin_around_it():
    from gestures.base import Segment
    from gestures.imu.spot_adaptation import REST_MARGIN_S

    stream = _indexed_stream(1500)
    margin = int(round(REST_MARGIN_S * stream.rate_hz))        # 45 frames
    stream._rest_from = 100                                    # just after a taught segment
    stream._spans.extend([(300, 400), (700, 760)])             # a rejected segment, a dropped fragment
    gesture, rest = stream._spotting_frames(Segment(1000, 1300))
    np.testing.assert_array_equal(gesture[:, 0], np.arange(1000, 1300))
    expected = [f for f in range(100, 1000 - margin)
                if not (300 - margin <= f < 400 + margin or 700 - margin <= f < 760 + margin)]
    np.testing.assert_array_equal(rest[:, 0], expected)        # the rest before them is kept
    assert stream._rest_from == 1300 + margin


def test_a_rejected_segment_teaches_nothing_and_does_not_move_the_rest():
    from gestures.imu.adaptation import SETTLE_S

    stream = UserAdaptation(small_model(), online_spotting=True, min_posterior=0.0).stream()
    taught = []
    stream.adaptation.spotting_.observe = lambda gesture, rest: taught.append(len(gesture))
    stream._rejection = lambda *args: "rejected by the test"
    test = simulate_session(NEW_USER, 7, POPULATION)
    assert stream.run(test.timestamps, test.samples) == []
    assert taught == [] and len(stream.rejected) > 0
    assert stream._rest_from == int(round(SETTLE_S * stream.rate_hz))   # where a fresh stream's rest begins


def test_the_first_rest_of_a_stream_begins_after_the_features_settle():
    """At frame 0 the spotting features start from zero state, as after a gap."""
    from gestures.base import Segment
    from gestures.imu.adaptation import SETTLE_S
    from gestures.imu.spot_adaptation import REST_MARGIN_S

    stream = _indexed_stream(1500)
    settle, margin = int(round(SETTLE_S * stream.rate_hz)), int(round(REST_MARGIN_S * stream.rate_hz))
    gesture, rest = stream._spotting_frames(Segment(1000, 1300))
    np.testing.assert_array_equal(gesture[:, 0], np.arange(1000, 1300))   # gesture frames: all of them
    np.testing.assert_array_equal(rest[:, 0], np.arange(settle, 1000 - margin))


def test_after_a_reset_the_first_rest_begins_after_the_features_settle_again():
    from gestures.base import Segment
    from gestures.imu.adaptation import SETTLE_S
    from gestures.imu.spot_adaptation import REST_MARGIN_S

    stream = _indexed_stream(1500)
    settle, margin = int(round(SETTLE_S * stream.rate_hz)), int(round(REST_MARGIN_S * stream.rate_hz))
    stream._spotting_frames(Segment(1000, 1300))       # a taught command: the next rest begins after it
    stream.reset()                                     # a new session: frames count from 0 again
    stream.spot.history.extend(np.full(3, f, dtype=float) for f in range(1500))
    stream.frame = 1499
    _, rest = stream._spotting_frames(Segment(1000, 1300))
    np.testing.assert_array_equal(rest[:, 0], np.arange(settle, 1000 - margin))


def test_no_rest_is_taught_across_a_gap_in_the_stream():
    from gestures.imu.adaptation import SETTLE_S
    from gestures.imu.spot_adaptation import REST_MARGIN_S

    stream = UserAdaptation(small_model(), online_spotting=True, min_posterior=0.0).stream()
    rests = []
    stream.adaptation.spotting_.observe = lambda gesture, rest: rests.append((stream.frame, len(rest)))
    test = simulate_session(NEW_USER, 7, POPULATION)
    g = test.segments[3]
    lost = np.arange(g.start - 200, g.start - 170)             # 30 samples lost in the rest before gesture 3
    keep = np.setdiff1d(np.arange(test.segments[4].end + 300), lost)
    events = stream.run(test.timestamps[keep], test.samples[keep])
    assert len(stream.gaps) == 1
    gap_frame = int(np.searchsorted(keep, lost[-1] + 1))       # the first frame after the gap
    after = [(e, r) for e, (frame, r) in zip(events, rests) if frame > gap_frame]
    assert after, "a command after the gap"
    event, n_rest = after[0]
    settle, margin = int(round(SETTLE_S * stream.rate_hz)), int(round(REST_MARGIN_S * stream.rate_hz))
    assert n_rest <= max(0, event.segment.start - margin - (gap_frame + settle - 1))


def test_the_time_the_adaptation_takes_is_in_the_next_samples_compute_time_not_the_events():
    """The event is handed out first; the adaptation's cost is not hidden, it moves to the next
    sample (whose wall time the benchmark reports)."""
    import time as _time

    adaptation = UserAdaptation(small_model())
    original = adaptation.observe

    def slow_observe(*args, **kwargs):
        _time.sleep(0.2)     # far longer than a closing sample's own work, even on a loaded machine
        original(*args, **kwargs)

    adaptation.observe = slow_observe
    stream = adaptation.stream()
    test = simulate_session(NEW_USER, 7, POPULATION)
    events, next_sample_s, after_event = [], [], False
    for t, x in zip(test.timestamps, test.samples):
        t0 = _time.perf_counter()
        new = stream.push(t, x)
        if after_event:
            next_sample_s.append(_time.perf_counter() - t0)
        after_event = bool(new)
        events += new
    assert events and all(e.details["compute_s"] < 0.2 for e in events)
    assert all(e.latency < 0.2 + (e.details["detected_time"] - e.end) for e in events)
    assert len(next_sample_s) == len(events) and all(s >= 0.2 for s in next_sample_s)
    assert stream.last_adaptation_s >= 0.2
