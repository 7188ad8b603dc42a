"""A library calibrated to a new surgeon, and SARSA rewarded by the CI gain of its update."""

import copy

import numpy as np
import pytest

from gestures.errors import GestureError, InvalidSampleError, UnknownGestureError
from gestures.hals import GestureLibrary, OnlineRecogniser, SarsaWeight
from gestures.hals.calibration import aligned_library, calibrate_library, calibration_weight, hand_offsets
from gestures.hals.confidence import confidence_index
from tests.hals_synthetic import RELEVANCE, dataset


@pytest.fixture(scope="module")
def trained():
    X, y = dataset(0, 10)
    return GestureLibrary(relevance=RELEVANCE, random_state=0).fit(X, y)


def _stretched(X, factor=1.35):
    """The same gestures made larger, as by another surgeon."""
    return [x * factor for x in X]


def test_running_weights_average_the_library_and_the_records():
    assert [calibration_weight(k) for k in (1, 2, 3)] == pytest.approx([1 / 2, 1 / 3, 1 / 4])
    assert calibration_weight(4, 0.5) == 0.5
    with pytest.raises(GestureError, match="running"):
        calibration_weight(1, "fast")
    with pytest.raises(GestureError, match=r"\(0, 1\]"):
        calibration_weight(1, 1.5)


def test_calibration_pulls_each_gesture_towards_the_surgeons_records_in_a_copy(trained):
    X, y = dataset(3, 3)
    X = _stretched(X)
    before = {g: trained.model(g).emissionprob.copy() for g in trained.classes_}
    adapted = calibrate_library(trained, X, y, schedule="running")
    test, ty = dataset(4, 3)
    test = _stretched(test)
    own = lambda lib: np.mean([lib.log_likelihoods(x)[list(lib.classes_).index(g)] for x, g in zip(test, ty)])  # noqa: E731
    assert own(adapted) > own(trained)
    for g in trained.classes_:
        np.testing.assert_array_equal(trained.model(g).emissionprob, before[g])


def test_bad_calibration_records_are_refused_before_anything_is_learnt(trained):
    X, y = dataset(3, 1)
    with pytest.raises(UnknownGestureError, match="knows"):
        calibrate_library(trained, X, ["lift", "wave", "scalpel"])
    broken = [x.copy() for x in X]
    broken[2][5, 0] = np.nan
    with pytest.raises(InvalidSampleError):
        calibrate_library(trained, broken, y)


def test_gain_reward_is_the_rise_in_ci_the_update_caused():
    pol = SarsaWeight(alpha=0.3, gamma=0.9, epsilon_start=0.0, epsilon_after=0.0, reward="gain", random_state=0)
    pol.q_[2] = [0.0, 0.0, 0.0, 0.5, 0.0]
    pol.choose(0.9, "grabbing")                      # (2, 3) waits for the next grabbing
    pol.choose(0.95, "grabbing", baseline=0.85)      # the update raised its CI by 0.1:
    # Q = 0.5 + 0.3 * (0.1 + 0.9 * 0.5 - 0.5) = 0.5 + 0.3 * 0.05 = 0.515
    assert pol.q_[2, 3] == pytest.approx(0.515)
    pol.choose(0.9, "grabbing")                      # no baseline (never updated): no reward
    assert pol.q_[2, 3] == pytest.approx(0.515)
    with pytest.raises(GestureError, match="per_gesture"):
        SarsaWeight(reward="gain", per_gesture=False)
    with pytest.raises(GestureError, match="reward"):
        SarsaWeight(reward="speed")


def test_the_online_recogniser_scores_the_next_record_with_the_model_before_the_update(trained):
    X, y = dataset(5, 4)
    lift = [x for x, g in zip(X, y) if g == "lift"]
    calls = []

    class Recording(SarsaWeight):
        def choose(self, ci, gesture=None, baseline=None):
            calls.append((ci, gesture, baseline))
            return 0.6

    lib = copy.deepcopy(trained)
    before = copy.deepcopy(lib.model("lift"))
    online = OnlineRecogniser(lib, Recording(reward="gain", random_state=0))
    online.recognise(lift[0])
    second = online.recognise(lift[1])               # confirms the first: lift updated with p = 0.6
    online.confirm()
    assert calls[0][2] is None
    ll = dict(second.recognition.log_likelihoods)
    ll["lift"] = before.log_likelihood(second.recognition.symbols)
    assert calls[1][1] == "lift" and calls[1][2] == pytest.approx(confidence_index(list(ll.values())))


def test_map_calibration_pools_the_repetitions_and_does_not_depend_on_their_order(trained):
    X, y = dataset(3, 3)
    X = _stretched(X)
    adapted = calibrate_library(trained, X, y, schedule="map")
    shuffled = calibrate_library(trained, X[::-1], y[::-1], schedule="map")
    test, ty = dataset(4, 3)
    test = _stretched(test)
    own = lambda lib: np.mean([lib.log_likelihoods(x)[list(lib.classes_).index(g)] for x, g in zip(test, ty)])  # noqa: E731
    assert own(adapted) > own(trained)
    for g in trained.classes_:
        np.testing.assert_allclose(adapted.model(g).emissionprob, shuffled.model(g).emissionprob, atol=1e-12)
        np.testing.assert_allclose(adapted.model(g).emissionprob.sum(axis=1), 1.0)
        assert np.all(adapted.model(g).emissionprob >= trained.emission_floor * 0.99)


def test_map_relevance_sets_how_far_the_surgeon_pulls_the_library(trained):
    X, y = dataset(3, 3)
    X = _stretched(X)
    moved = {}
    for r in (1.0, 1000.0):
        lib = calibrate_library(trained, X, y, schedule="map", relevance=r)
        moved[r] = sum(np.abs(lib.model(g).emissionprob - trained.model(g).emissionprob).sum()
                       for g in trained.classes_)
    assert moved[1.0] > 5 * moved[1000.0] > 0
    with pytest.raises(GestureError, match="relevance"):
        calibrate_library(trained, X, y, schedule="map", relevance=0.0)
    with pytest.raises(GestureError, match="pools"):
        calibration_weight(1, "map")


def _shifted(X, shift=(0.3, -0.25, 0.2)):
    """The same gestures made by a hand whose every channel sits ``shift`` away (another
    surgeon's resting posture, a glove calibrated otherwise)."""
    return [x + np.asarray(shift) for x in X]


def test_an_aligned_library_encodes_a_record_as_the_library_encodes_it_moved_by_the_offsets(trained):
    X, _ = dataset(7, 2)
    offsets = np.linspace(-0.2, 0.3, len(trained.selected_features_))
    aligned = aligned_library(trained, offsets)
    moved = np.zeros(trained.n_features_in_)
    moved[trained.selected_features_] = offsets
    for x in X:
        np.testing.assert_array_equal(aligned.encode(x), trained.encode(x + moved))
    np.testing.assert_allclose(aligned.feature_medians_[:, trained.selected_features_],
                               trained.feature_medians_[:, trained.selected_features_] - offsets)
    assert not np.array_equal(trained.encode(X[0]), trained.encode(X[0] + moved))   # the library is unchanged


def test_alignment_finds_the_new_hands_offset_and_recovers_its_gestures(trained):
    shift = np.array([0.3, -0.25, 0.2])
    X, y = dataset(3, 2)
    got = hand_offsets(trained, _shifted(X, shift), y)
    np.testing.assert_allclose(got, -shift[trained.selected_features_], atol=0.08)
    test, ty = dataset(4, 4)
    test = _shifted(test, shift)
    assert trained.score(test, ty) < 0.7                         # the other hand breaks the library
    assert aligned_library(trained, got).score(test, ty) == 1.0   # the offsets alone repair it
    assert calibrate_library(trained, _shifted(X, shift), y).score(test, ty) == 1.0


def test_alignment_needs_the_training_medians_and_says_how_to_do_without(trained):
    X, y = dataset(3, 1)
    older = copy.deepcopy(trained)
    older.feature_medians_ = None            # as loaded from a file saved before they existed
    with pytest.raises(GestureError, match="align=False"):
        calibrate_library(older, X, y)
    calibrate_library(older, X, y, align=False)
    with pytest.raises(GestureError, match="offsets"):
        aligned_library(trained, [0.1])


def test_one_gesture_made_otherwise_moves_the_median_offset_less_than_the_mean(trained):
    X, y = dataset(3, 2)
    odd = np.array([0.6, 0.0, 0.0])          # one gesture's records sit further away (two pinches, not one)
    moved = [x + odd if g == "wave" else x for x, g in zip(X, y)]
    plain = {rule: hand_offsets(trained, X, y, rule) for rule in ("median", "mean")}
    odd_gap = {rule: hand_offsets(trained, moved, y, rule) - plain[rule] for rule in ("median", "mean")}
    first = list(trained.selected_features_).index(0)
    assert odd_gap["mean"][first] == pytest.approx(-0.2, abs=0.02)        # a third of the odd gesture
    assert abs(odd_gap["median"][first]) < abs(odd_gap["mean"][first]) / 2
    with pytest.raises(GestureError, match="median"):
        calibrate_library(trained, X, y, offsets="mode")
