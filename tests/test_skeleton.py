"""Seed 003 pieces: view-invariant normalisation, Laban features, Algorithm 1, banded HMMs,
the still-frame spotter."""

from __future__ import annotations

import numpy as np
import pytest

from gestures.discrete_hmm import DiscreteHMMRecogniser, resample_sequence
from gestures.errors import FeatureCountError, InvalidSampleError, TimestampError, UnknownGestureError
from gestures.skeleton.features import N_FEATURES, lma_features, normalise
from gestures.skeleton.joints import J, N_CHANNELS
from gestures.skeleton.simulator import COMMANDS, make_user, simulate_gesture, simulate_stream
from gestures.skeleton.streaming import StillnessSpotter


def _moved(frames, yaw=0.7, pitch=0.2, shift=(0.5, -1.0, 2.0), scale=1.3):
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    R = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]]) @ np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    P = frames.reshape(len(frames), -1, 3)
    return (scale * P @ R.T + np.array(shift)).reshape(len(frames), -1)


def test_normalisation_removes_where_the_user_stands_how_big_and_from_where_seen():
    frames = simulate_gesture("salute", 0, 0).frames
    assert np.allclose(normalise(frames), normalise(_moved(frames)), atol=1e-9)
    first = normalise(frames)[0]
    assert np.allclose(0.5 * (first[J["hip_l"]] + first[J["hip_r"]]), 0.0)
    assert np.isclose(np.linalg.norm(first[J["neck"]]), 1.0, atol=0.05)  # hips-neck is the unit
    assert first[J["hip_l"], 0] > 0 and abs(first[J["hip_l"], 1]) < 1e-9  # x' runs right hip -> left hip


def test_laban_features_are_view_invariant_and_see_a_squat():
    frames = simulate_gesture("sit_down", 1, 0).frames
    F = lma_features(frames)
    assert F.shape == (len(frames), N_FEATURES) and np.all(np.isfinite(F))
    assert np.allclose(F, lma_features(_moved(frames)), atol=1e-6)
    hip_height = F[:, 4]
    assert hip_height.min() < 0.8 * hip_height[0]  # the hips go down in a squat
    knee = F[:, 2]
    assert knee.min() < np.radians(140) < knee[0]  # and the knee bends


def test_skeleton_frames_with_a_wrong_joint_count_are_refused():
    with pytest.raises(FeatureCountError):
        lma_features(np.zeros((10, N_CHANNELS - 3)))
    with pytest.raises(InvalidSampleError):
        normalise(np.zeros((10, N_CHANNELS)))  # all joints at one point: no axes


def test_simulated_users_differ_and_recordings_are_reproducible():
    assert make_user(0).height_m != make_user(1).height_m
    a, b = simulate_gesture("stop", 2, 3, seed=4), simulate_gesture("stop", 2, 3, seed=4)
    assert np.array_equal(a.frames, b.frames) and a.frames.shape[1] == N_CHANNELS
    with pytest.raises(UnknownGestureError):
        simulate_gesture("jump", 0, 0)


def test_algorithm1_drops_repeated_frames_then_samples_T_frames():
    f = np.array([[0.0], [0.0], [0.0], [1.0], [2.0], [2.0], [3.0]])
    out = resample_sequence(f, 7, eps=0.1)  # kept: 0, 1, 2, 3 -> 7 evenly spaced samples
    assert out.shape == (7, 1)
    assert np.allclose(out[:, 0], np.linspace(0.0, 3.0, 7))
    assert resample_sequence(f, 60).shape == (60, 1)


def test_banded_left_right_hmms_keep_their_band_through_baum_welch():
    rng = np.random.default_rng(1)
    X = [np.cumsum(rng.normal(k, 1.0, size=(30, 2)), axis=0) for k in (0, 0, 0, 1, 1, 1) for _ in range(2)]
    y = ["a"] * 6 + ["b"] * 6
    m = DiscreteHMMRecogniser(n_states=5, n_symbols=6, band=2, n_iter=10).fit(X, y)
    A = m.trans_
    i, j = np.indices(A.shape[1:])
    outside = (j < i) | (j > i + 1)
    assert np.all(A[:, outside] == 0.0)
    assert np.all(m.start_[:, 1:] == 0.0)
    assert m.emit_.min() >= 1e-3 * 0.99  # floored, so no symbol is impossible
    assert m.score(X, y) == 1.0



def test_discrete_hmm_scores_every_sequence_as_hmmlearn_scores_it_under_each_class():
    rng = np.random.default_rng(2)
    X = [np.cumsum(rng.normal(k, 1.0, size=(int(rng.integers(12, 30)), 2)), axis=0) for k in (0, 1) for _ in range(5)]
    y = ["a"] * 5 + ["b"] * 5
    for resample_to in (None, 20):   # sequences of several lengths, and all of one
        m = DiscreteHMMRecogniser(n_states=4, n_symbols=6, n_iter=5, resample_to=resample_to).fit(X, y)
        ll = m.log_likelihoods(X)
        symbols = m._symbols(X, m.mean_, m.scale_, m.kmeans_)
        for row, o in zip(ll, symbols):
            assert row == pytest.approx([h.score(o[:, None]) for h in m.hmms_], rel=1e-10)


class _Echo:
    """A stand-in recogniser that only records what the spotter hands it."""

    n_channels_ = N_CHANNELS
    classes_ = np.array(["gesture"])

    def __init__(self):
        self.seen = []

    def predict_proba(self, X):
        self.seen.append(X[0])
        return np.ones((1, 1))


def test_spotter_cuts_each_gesture_between_still_stretches():
    # gestures without a held pose: a hold longer than 25 frames would itself read as an end
    stream = simulate_stream(["move_forward", "stand_up", "move_backward"], user=3, session=0)
    spotter = StillnessSpotter(_Echo())
    events = []
    for t, f in zip(stream.times, stream.frames):
        events += spotter.push(t, f)
    events += spotter.flush()
    assert len(events) == 3
    for e, (_, start, end) in zip(events, stream.truth):
        assert e.segment.start <= start + 3 and e.segment.end >= end - 3  # covers the gesture
        assert e.start <= stream.times[start] + 0.15 and e.end >= stream.times[end - 1] - 0.15
        assert 25 / 30 - 0.1 < e.latency < 1.2  # waits for the 25 still frames


def test_spotter_refuses_bad_samples_and_clocks_and_changes_nothing():
    stream = simulate_stream(["stop"], user=0, session=1)
    spotter = StillnessSpotter(_Echo())
    for t, f in zip(stream.times[:40], stream.frames[:40]):
        spotter.push(t, f)
    state = (spotter._n, spotter._still_run, spotter._armed)
    bad = stream.frames[40].copy()
    bad[5] = np.nan
    with pytest.raises(InvalidSampleError):
        spotter.push(stream.times[40], bad)
    with pytest.raises(FeatureCountError):
        spotter.push(stream.times[40], stream.frames[40][:-1])
    with pytest.raises(TimestampError):
        spotter.push(stream.times[39], stream.frames[40])
    assert (spotter._n, spotter._still_run, spotter._armed) == state


def test_the_eight_commands_of_section_iv():
    assert set(COMMANDS) == {"move_forward", "move_backward", "turn_left", "turn_right", "stand_up", "sit_down",
                             "salute", "stop"}
