"""Adapting a trained IMU recogniser to a new user: calibration, online context, forgetting."""

import numpy as np
import pytest

from gestures.errors import GestureError, TrainingDataError
from gestures.imu.adaptation import UserAdaptation
from gestures.imu.preprocessing import FeatureExtractor
from gestures.imu.simulator import simulate_session
from gestures.imu.streaming import StreamingRecogniser
from tests.imu_helpers import POPULATION, small_model

NEW_USER = 2  # small_model() is trained on users 0 and 1


def _calibration(reps=2):
    return simulate_session(NEW_USER, 10000, POPULATION, commands=list(range(5)) * reps)


def _own_class_log_likelihood(model, session):
    """Mean per-frame log-likelihood of each prompted gesture under its own command's HMM."""
    V = FeatureExtractor(model.rate_hz, model.frame).transform(session.samples)
    sym = model.lower_.symbols(V)
    lower = model.lower_
    return np.mean([lower.window_log_likelihoods(sym[g.start:g.end])[list(lower.classes_).index(g.command)]
                    / (g.end - g.start) for g in session.segments])


def test_calibration_fits_the_lower_hmms_to_the_new_user_and_leaves_the_shared_model_alone():
    model = small_model()
    before = model.lower_.emissionprob_.copy()
    cal = _calibration()
    # the emission rule on its own: with the codebook moved too the symbols change, and
    # likelihoods over two different codebooks are not comparable
    adaptation = UserAdaptation(model, codebook_relevance=None).calibrate(cal.samples, cal.segments)
    other = simulate_session(NEW_USER, 10001, POPULATION, commands=list(range(5)) * 2)  # unseen gestures
    assert _own_class_log_likelihood(adaptation.model_, other) > _own_class_log_likelihood(model, other)
    np.testing.assert_array_equal(model.lower_.emissionprob_, before)
    np.testing.assert_allclose(adaptation.model_.lower_.emissionprob_.sum(axis=2), 1.0)
    assert adaptation.calibrated_gestures_ == 10


def _quantisation_error(model, session):
    """Mean distance (standardised units) of the session's gesture frames to their nearest centroid."""
    lower = model.lower_
    V = FeatureExtractor(model.rate_hz, model.frame).transform(session.samples)
    frames = np.concatenate([np.arange(g.start, g.end) for g in session.segments])
    Z = (V[frames] - lower.mean_) / lower.scale_
    return float(np.mean(np.min(np.linalg.norm(Z[:, None, :] - lower.centroids_[None], axis=2), axis=1)))


def test_calibration_moves_the_codebook_to_the_new_users_gestures_and_keeps_it_for_the_others():
    model = small_model()
    trained = model.lower_.centroids_.copy()
    cal = _calibration()
    adaptation = UserAdaptation(model).calibrate(cal.samples, cal.segments)
    other = simulate_session(NEW_USER, 10001, POPULATION, commands=list(range(5)) * 2)  # unseen gestures
    assert _quantisation_error(adaptation.model_, other) < _quantisation_error(model, other)
    np.testing.assert_array_equal(model.lower_.centroids_, trained)      # the shared model is untouched
    # a centroid no calibration frame is nearest to keeps its place (symbol k keeps its meaning)
    V = FeatureExtractor(model.rate_hz, model.frame).transform(cal.samples)
    frames = np.concatenate([np.arange(g.start, g.end) for g in cal.segments])
    unused = np.setdiff1d(np.arange(len(trained)), model.lower_.symbols(V[frames]))
    np.testing.assert_array_equal(adaptation.model_.lower_.centroids_[unused], trained[unused])
    assert len(unused) < len(trained)
    # calibrating again starts from the trained codebook, not from the moved one
    again = adaptation.model_.lower_.centroids_.copy()
    adaptation.calibrate(cal.samples, cal.segments)
    np.testing.assert_allclose(adaptation.model_.lower_.centroids_, again)


def test_without_codebook_relevance_calibration_adapts_the_emissions_only():
    model = small_model()
    cal = _calibration()
    adaptation = UserAdaptation(model, codebook_relevance=None).calibrate(cal.samples, cal.segments)
    np.testing.assert_array_equal(adaptation.model_.lower_.centroids_, model.lower_.centroids_)
    assert not np.array_equal(adaptation.model_.lower_.emissionprob_, model.lower_.emissionprob_)
    with pytest.raises(GestureError, match="codebook_relevance"):
        UserAdaptation(model, codebook_relevance=0.0)


def test_recognised_transitions_reshape_the_context_and_fade_with_the_forgetting_rate():
    model = small_model()
    slow = UserAdaptation(model, forgetting=0.05, online_lower=False)
    prior = slow.model_.upper_.transmat_.copy()
    for cmd in [0, 1] * 20:             # this user goes forward -> backward -> forward ...
        slow.observe(cmd)
    A = slow.model_.upper_.transmat_
    assert A[0, 1] > prior[0, 1] + 0.3 and A[1, 0] > prior[1, 0] + 0.3
    np.testing.assert_array_equal(model.upper_.transmat_, prior)
    forgetful = UserAdaptation(model, forgetting=1.0, online_lower=False)
    for cmd in [0, 1] * 20 + [0, 2]:    # total forgetting: only the last transition is remembered
        forgetful.observe(cmd)
    np.testing.assert_allclose(forgetful.transition_counts_[0], [0, 0, 1, 0, 0])
    forgetful.new_session()             # no transition across sessions
    forgetful.observe(4)
    assert forgetful.transition_counts_[2, 4] == 0


def test_an_adaptive_stream_decides_first_and_learns_afterwards():
    model = small_model()
    test = simulate_session(NEW_USER, 7, POPULATION)
    plain = StreamingRecogniser(model).run(test.timestamps, test.samples)
    adaptation = UserAdaptation(model, min_posterior=0.0)
    adaptive = adaptation.stream().run(test.timestamps, test.samples)
    assert len(adaptive) > 0
    assert adaptive[0].label == plain[0].label and adaptive[0].confidence == pytest.approx(plain[0].confidence)
    assert adaptation.observed_commands_ == len(adaptive) and adaptation.taught_gestures_ == len(adaptive)


def test_bad_calibration_input_is_refused_and_changes_nothing():
    adaptation = UserAdaptation(small_model())
    before = adaptation.model_.lower_.emissionprob_.copy()
    codebook = adaptation.model_.lower_.centroids_.copy()
    cal = _calibration(reps=1)
    with pytest.raises(TrainingDataError, match="finite"):
        adaptation.calibrate(cal.samples[:, :3], cal.segments)
    with pytest.raises(TrainingDataError, match="outside the recording"):
        adaptation.calibrate(cal.samples[:100], cal.segments)
    with pytest.raises(TrainingDataError, match="at least one"):
        adaptation.calibrate(cal.samples, [])
    with pytest.raises(GestureError, match="iterations"):
        adaptation.calibrate(cal.samples, cal.segments, iterations=0)
    np.testing.assert_array_equal(adaptation.model_.lower_.emissionprob_, before)
    np.testing.assert_array_equal(adaptation.model_.lower_.centroids_, codebook)
    with pytest.raises(GestureError, match="forgetting"):
        UserAdaptation(small_model(), forgetting=1.5)


# -- when the adaptation runs: after the event, before the next sample's work (stop 15) -------

def test_the_event_is_handed_out_before_the_adaptation_from_it_runs():
    adaptation = UserAdaptation(small_model(), min_posterior=0.0)
    stream = adaptation.stream()
    test = simulate_session(NEW_USER, 7, POPULATION)
    learnt_at_event, learnt_next_sample, owed_at_event, n_events = [], [], [], 0
    waiting = False
    for t, x in zip(test.timestamps, test.samples):
        if waiting:    # the sample after an event: the adaptation runs first in it
            original = stream.features.step

            def step(sample, original=original):
                learnt_next_sample.append(adaptation.observed_commands_)
                stream.features.step = original
                return original(sample)

            stream.features.step = step
        transitions = adaptation.model_.upper_.transmat_.copy()
        events = stream.push(t, x)
        waiting = bool(events)
        for _ in events:
            learnt_at_event.append(adaptation.observed_commands_)
            owed_at_event.append(stream.adaptation_owed)
            # the event was decided, and handed out, by the model as it was
            np.testing.assert_array_equal(adaptation.model_.upper_.transmat_, transitions)
            n_events += 1
    assert n_events >= 3
    assert learnt_at_event == list(range(n_events))           # every earlier command, not this one
    assert owed_at_event == [True] * n_events
    assert learnt_next_sample[: n_events - 1] == list(range(1, n_events))  # done before that sample's work
    stream.flush()
    assert adaptation.observed_commands_ == n_events == stream.adaptations   # each learnt from once
    assert adaptation.transition_counts_.sum() > 0


def test_deferring_the_adaptation_leaves_every_decision_as_it_was():
    """Against a stream that adapts inside the closing sample (the design before stop 15)."""
    model = small_model()
    test = simulate_session(NEW_USER, 7, POPULATION)
    late = UserAdaptation(model, min_posterior=0.0)
    deferred = late.stream().run(test.timestamps, test.samples)
    early = UserAdaptation(model, min_posterior=0.0)
    stream = early.stream()
    at_once = []
    for t, x in zip(test.timestamps, test.samples):
        at_once += stream.push(t, x)
        stream.complete_adaptation()     # adapt in the closing sample, as before
    at_once += stream.flush()
    assert len(deferred) == len(at_once) > 0
    for a, b in zip(deferred, at_once):
        assert (a.label, a.details["lower_command"], a.segment.start, a.segment.end) == \
               (b.label, b.details["lower_command"], b.segment.start, b.segment.end)
        np.testing.assert_array_equal(a.details["posterior"], b.details["posterior"])
    np.testing.assert_array_equal(late.model_.upper_.transmat_, early.model_.upper_.transmat_)
    np.testing.assert_array_equal(late.model_.lower_.emissionprob_, early.model_.lower_.emissionprob_)
    assert late.taught_gestures_ == early.taught_gestures_ == len(deferred)


def _until_first_event(stream, session):
    for i, (t, x) in enumerate(zip(session.timestamps, session.samples)):
        if stream.push(t, x):
            return i
    raise AssertionError("no event in the session")


def test_a_reset_runs_the_owed_adaptation_once_and_then_starts_a_new_session():
    adaptation = UserAdaptation(small_model(), min_posterior=0.0)
    stream = adaptation.stream()
    _until_first_event(stream, simulate_session(NEW_USER, 7, POPULATION))
    assert stream.adaptation_owed and adaptation.observed_commands_ == 0
    stream.reset()
    assert not stream.adaptation_owed and adaptation.observed_commands_ == 1
    assert adaptation.taught_gestures_ == 1
    assert adaptation._last_command is None         # the next session's first command has no predecessor
    stream.flush()
    stream.reset()
    assert adaptation.observed_commands_ == 1 == stream.adaptations   # not twice


def test_a_gap_after_an_event_does_not_lose_or_double_its_adaptation():
    adaptation = UserAdaptation(small_model(), min_posterior=0.0)
    stream = adaptation.stream()
    test = simulate_session(NEW_USER, 7, POPULATION)
    i = _until_first_event(stream, test)
    stream.push(test.timestamps[i + 40], test.samples[i + 40])    # 39 samples lost
    assert len(stream.gaps) == 1
    assert not stream.adaptation_owed and adaptation.observed_commands_ == 1
    stream.push(test.timestamps[i + 41], test.samples[i + 41])
    stream.flush()
    assert adaptation.observed_commands_ == 1 == stream.adaptations


@pytest.mark.parametrize("bad", ["nan", "shape", "time"])
def test_a_refused_sample_after_an_event_leaves_its_adaptation_owed_and_the_model_unchanged(bad):
    from gestures.errors import NonFiniteSampleError, StreamError, TimestampError
    adaptation = UserAdaptation(small_model(), min_posterior=0.0)
    stream = adaptation.stream()
    test = simulate_session(NEW_USER, 7, POPULATION)
    i = _until_first_event(stream, test)
    emissions = adaptation.model_.lower_.emissionprob_.copy()
    t, x = test.timestamps[i + 1], test.samples[i + 1]
    if bad == "nan":
        sample, when, error = np.full(6, np.nan), t, NonFiniteSampleError
    elif bad == "shape":
        sample, when, error = x[:3], t, StreamError
    else:
        sample, when, error = x, test.timestamps[i], TimestampError
    with pytest.raises(error):
        stream.push(when, sample)
    assert stream.adaptation_owed and adaptation.observed_commands_ == 0 and stream.adaptations == 0
    np.testing.assert_array_equal(adaptation.model_.lower_.emissionprob_, emissions)
    stream.push(t, x)                               # the next good sample runs it, once
    assert not stream.adaptation_owed and adaptation.observed_commands_ == 1 == stream.adaptations
