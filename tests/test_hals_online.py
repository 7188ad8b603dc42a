"""Recognition confidence (eq. (9)), the online update (eq. (10)-(11)) and SARSA (eq. (12))."""

import copy
import itertools

import numpy as np
import pytest

from gestures.errors import EmptyLibraryError, GestureError, InvalidSampleError, UnknownGestureError
from gestures.hals import FixedWeight, GestureLibrary, NoUpdate, OnlineRecogniser, SarsaWeight
from gestures.hals.confidence import ci_group, confidence_index
from gestures.hals.hmm import GestureHMM, banded_transmat, neighbour_smoothing, train_hmm
from gestures.hals.online_update import blend, record_matrices, updated_model
from tests.hals_synthetic import RELEVANCE, dataset, record


# -- eq. (9) ------------------------------------------------------------------------------------
def test_confidence_index_by_hand():
    # P_max = -100, P_2 = -150: (P_2 - P_max) / (2 P_max) = (-50) / (-200) = 0.25
    assert confidence_index([-150.0, -100.0, -400.0]) == pytest.approx(0.25)
    # P_2 = -350: (-250) / (-200) = 1.25 -> min(., 1) = 1
    assert confidence_index([-100.0, -350.0]) == 1.0
    # P_2 = 3 P_max is exactly the full-confidence point: (-200) / (-200) = 1
    assert confidence_index([-100.0, -300.0]) == pytest.approx(1.0)
    # a tie gives no confidence; a lone gesture full confidence
    assert confidence_index([-80.0, -80.0]) == 0.0
    assert confidence_index([-80.0]) == 1.0
    # -240 vs -300: 60 / 480 = 0.125, whatever the order of the gestures
    assert confidence_index([-300.0, -240.0]) == pytest.approx(0.125)


def test_ci_groups_of_eq18():
    assert [ci_group(v) for v in (0.0, 0.49, 0.5, 0.79, 0.8, 1.0)] == [0, 0, 1, 1, 2, 2]


# -- eq. (10)-(11) --------------------------------------------------------------------------------
def test_blend_by_hand():
    u_old = np.array([[0.8, 0.2], [0.3, 0.7]])
    u_new = np.array([[0.5, 0.5], [0.1, 0.9]])
    # (1 - 0.4) U_old + 0.4 U_new: 0.6*0.8 + 0.4*0.5 = 0.68, 0.6*0.2 + 0.4*0.5 = 0.32,
    #                               0.6*0.3 + 0.4*0.1 = 0.22, 0.6*0.7 + 0.4*0.9 = 0.78
    assert np.allclose(blend(u_old, u_new, 0.4), [[0.68, 0.32], [0.22, 0.78]])
    v_old, v_new = np.array([[0.5, 0.3, 0.2]]), np.array([[0.1, 0.1, 0.8]])
    # 0.6*0.5 + 0.4*0.1 = 0.34, 0.6*0.3 + 0.4*0.1 = 0.22, 0.6*0.2 + 0.4*0.8 = 0.44
    assert np.allclose(blend(v_old, v_new, 0.4), [[0.34, 0.22, 0.44]])
    with pytest.raises(GestureError):
        blend(u_old, u_new, 1.5)


def test_record_matrices_are_the_expected_counts_of_the_record():
    """U_new, V_new equal posterior-weighted counts, checked by enumerating every state path."""
    hmm = GestureHMM(np.array([0.7, 0.3]), np.array([[0.6, 0.4], [0.2, 0.8]]),
                     np.array([[0.5, 0.4, 0.1], [0.1, 0.3, 0.6]]))
    x = np.array([0, 2, 1])
    trans, emit = np.zeros((2, 2)), np.zeros((2, 3))
    for path in itertools.product(range(2), repeat=3):
        w = hmm.startprob[path[0]] * hmm.emissionprob[path[0], x[0]]
        for t in range(1, 3):
            w *= hmm.transmat[path[t - 1], path[t]] * hmm.emissionprob[path[t], x[t]]
        for t in range(3):
            emit[path[t], x[t]] += w
        for t in range(1, 3):
            trans[path[t - 1], path[t]] += w
    u_ref = trans / trans.sum(axis=1, keepdims=True)
    v_ref = emit / emit.sum(axis=1, keepdims=True)
    u_new, v_new = record_matrices(hmm, x)
    assert np.allclose(u_new, u_ref) and np.allclose(v_new, v_ref)


def test_update_keeps_the_banded_topology_and_a_floor():
    v = np.full((5, 6), 1 / 6)
    hmm = GestureHMM(np.eye(5)[0], banded_transmat(5), v)
    new = updated_model(hmm, np.array([0, 0, 1, 1, 2, 2, 3]), 0.5, emission_floor=1e-3)
    band = banded_transmat(5) > 0
    assert np.all(new.transmat[~band] == 0) and np.allclose(new.transmat.sum(1), 1)
    assert np.allclose(new.emissionprob.sum(1), 1) and new.emissionprob.min() >= 1e-3 * 0.99
    assert not np.allclose(new.emissionprob, v)
    assert updated_model(hmm, np.array([0, 1]), 0.0, 1e-3).emissionprob is not hmm.emissionprob


# -- neighbouring tags ---------------------------------------------------------------------------
# Two features with 2 and 3 clusters: tag t = d1 + 2 d2 (0-based).  All of V on tag 2 = (0, 1).
# With weight 0.2 each tag keeps 0.8 of itself and takes 0.2 x the mean of its neighbours:
#   tag 2 (0,1): 0.8;  tag 0 (0,0): 0.2 x 1/2 = 0.1;  tag 4 (0,2): 0.1;
#   tag 3 (1,1): neighbours 2, 1, 5 -> 0.2 x 1/3;  tags 1 (1,0) and 5 (1,2): 0.
# Sum 1.0667; normalised: [0.09375, 0, 0.75, 0.0625, 0.09375, 0].
SMOOTHED_ON_TAG_2 = [0.09375, 0.0, 0.75, 0.0625, 0.09375, 0.0]


def test_neighbour_smoothing_by_hand():
    v = np.zeros((1, 6))
    v[0, 2] = 1.0
    out = neighbour_smoothing(v, [2, 3], 0.2)
    assert np.allclose(out, [SMOOTHED_ON_TAG_2])
    assert neighbour_smoothing(v, [2, 3], 0.0) is v


def test_trained_emissions_are_smoothed_towards_neighbouring_tags():
    records = [np.full(20, 2)] * 3
    plain = train_hmm(records, 6, counts=[2, 3], neighbour_weight=0.0)
    smoothed = train_hmm(records, 6, counts=[2, 3], neighbour_weight=0.2)
    visited = plain.emissionprob[:, 2] > 0.5
    assert visited.any()
    assert np.allclose(plain.emissionprob[visited], np.eye(6)[2], atol=1e-3)
    assert np.allclose(smoothed.emissionprob[visited], SMOOTHED_ON_TAG_2, atol=1e-3)


# -- eq. (12) -----------------------------------------------------------------------------------
def test_sarsa_update_by_hand():
    pol = SarsaWeight(alpha=0.3, gamma=0.9, epsilon_start=0.0, epsilon_after=0.0, random_state=0)
    pol.q_[2] = [0.0, 0.0, 0.5, 0.0, 0.0]
    pol.q_[1] = [0.0, 0.0, 0.0, 0.0, 0.2]
    # CI 0.9 -> group [0.8, 1]; greedy action 2 -> p = 0.4; nothing to reward yet
    assert pol.choose(0.9) == 0.4
    assert pol.q_[2, 2] == 0.5
    # CI 0.6 -> group [0.5, 0.8); greedy action 4 -> p = 0.6; reward r = 0.6 for (2, 2):
    # Q = 0.5 + 0.3 * (0.6 + 0.9 * 0.2 - 0.5) = 0.5 + 0.3 * 0.28 = 0.584
    assert pol.choose(0.6) == 0.6
    assert pol.q_[2, 2] == pytest.approx(0.584)
    # CI 0.3 -> group [0, 0.5), all Q zero (random tie-break); reward 0.3 for (1, 4):
    # Q = 0.2 + 0.3 * (0.3 + 0.9 * 0 - 0.2) = 0.2 + 0.03 = 0.23
    pol.choose(0.3)
    assert pol.q_[1, 4] == pytest.approx(0.23)
    assert pol.decisions_ == 3 and [h[1] for h in pol.history_] == [2, 1, 0]


def test_sarsa_rewards_a_choice_with_the_next_record_of_the_same_gesture():
    pol = SarsaWeight(alpha=0.3, gamma=0.9, epsilon_start=0.0, epsilon_after=0.0, random_state=0)
    pol.q_[2] = [0.0, 0.0, 0.0, 0.5, 0.0]     # [0.8, 1]: greedy p = 0.5
    pol.q_[1] = [0.0, 0.0, 0.0, 0.0, 0.2]     # [0.5, 0.8): greedy p = 0.6
    assert pol.choose(0.9, "grabbing") == 0.5          # (2, 3) waits for the next grabbing
    # A forceps in between does not reward the grabbing choice (its model was not touched).
    assert pol.choose(0.6, "forceps") == 0.6           # (1, 4) waits for the next forceps
    assert pol.q_[2, 3] == 0.5 and pol.q_[1, 4] == 0.2
    # The next grabbing has CI 0.85 -> group 2, greedy action 3; reward 0.85 for (2, 3):
    # Q = 0.5 + 0.3 * (0.85 + 0.9 * 0.5 - 0.5) = 0.5 + 0.3 * 0.8 = 0.74
    assert pol.choose(0.85, "grabbing") == 0.5
    assert pol.q_[2, 3] == pytest.approx(0.74)
    assert pol.q_[1, 4] == 0.2                          # forceps still waiting
    # The next forceps has CI 0.7 -> group 1, greedy action 4; reward 0.7 for (1, 4):
    # Q = 0.2 + 0.3 * (0.7 + 0.9 * 0.2 - 0.2) = 0.2 + 0.3 * 0.68 = 0.404
    assert pol.choose(0.7, "forceps") == 0.6
    assert pol.q_[1, 4] == pytest.approx(0.404)


def test_sarsa_literal_reading_rewards_with_the_next_record_of_any_gesture():
    pol = SarsaWeight(alpha=0.3, gamma=0.9, epsilon_start=0.0, epsilon_after=0.0,
                      per_gesture=False, random_state=0)
    pol.q_[2] = [0.0, 0.0, 0.0, 0.5, 0.0]
    pol.q_[1] = [0.0, 0.0, 0.0, 0.0, 0.2]
    pol.choose(0.9, "grabbing")
    # Q = 0.5 + 0.3 * (0.6 + 0.9 * 0.2 - 0.5) = 0.584, although the record is a forceps
    pol.choose(0.6, "forceps")
    assert pol.q_[2, 3] == pytest.approx(0.584)


def test_the_online_recogniser_tells_the_policy_which_gesture_it_updates(trained):
    X, y = dataset(5, 4)
    seen = []

    class Recording(FixedWeight):
        def choose(self, ci, gesture=None):
            seen.append(gesture)
            return super().choose(ci, gesture)

    online = OnlineRecogniser(copy.deepcopy(trained), Recording(0.5))
    labels = [online.recognise(x).label for x in X[:4]]
    online.confirm()
    assert seen == labels


def test_epsilon_is_04_for_twenty_gestures_then_02():
    pol = SarsaWeight(random_state=1)
    assert pol.epsilon == 0.4 and pol.alpha == 0.3 and pol.gamma == 0.9
    assert pol.weights == (0.2, 0.3, 0.4, 0.5, 0.6)
    for _ in range(20):
        pol.choose(0.9)
    assert pol.epsilon == 0.2


def test_epsilon_greedy_explores_at_the_stated_rate():
    pol = SarsaWeight(epsilon_start=0.4, switch_after=10**9, random_state=3)
    pol.q_[2] = [0.0, 0.0, 0.0, 10.0, 0.0]   # greedy p = 0.5
    picks = [pol._act(2) for _ in range(4000)]
    non_greedy = np.mean(np.array(picks) != 3)
    assert 0.28 < non_greedy < 0.36            # 0.4 * 4/5 = 0.32


# -- the online recogniser ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def trained():
    X, y = dataset(0, 10)
    return GestureLibrary(relevance=RELEVANCE, random_state=0).fit(X, y)


def fresh(trained):
    import copy
    return copy.deepcopy(trained)


def params(lib):
    return {g: (m.transmat.copy(), m.emissionprob.copy()) for g, m in lib.models_.items()}


def unchanged(a, b):
    return all(np.array_equal(a[g][0], b[g][0]) and np.array_equal(a[g][1], b[g][1]) for g in a)


def test_confirmed_gesture_updates_only_its_own_model(trained):
    lib = fresh(trained)
    before = params(lib)
    online = OnlineRecogniser(lib, FixedWeight(0.5), min_confidence=0.0)
    out = online.recognise(record(np.random.default_rng(4), "wave"))
    assert out.status == "pending" and out.label == "wave"
    assert unchanged(before, params(lib))          # nothing applied before the confirmation
    online.confirm()
    assert out.status == "updated" and out.p == 0.5
    after = params(lib)
    assert not np.array_equal(before["wave"][1], after["wave"][1])
    assert unchanged({g: before[g] for g in ("lift", "pinch")},
                     {g: after[g] for g in ("lift", "pinch")})


def test_next_recognition_confirms_the_previous_one(trained):
    lib = fresh(trained)
    online = OnlineRecogniser(lib, FixedWeight(0.3), min_confidence=0.0)
    rng = np.random.default_rng(5)
    first = online.recognise(record(rng, "lift"))
    online.recognise(record(rng, "pinch"))
    assert first.status == "updated" and first.p == 0.3


def test_correction_means_p_zero_no_update_and_a_relabel(trained):
    lib = fresh(trained)
    before = params(lib)
    online = OnlineRecogniser(lib, FixedWeight(0.5), min_confidence=0.0)
    rng = np.random.default_rng(6)
    online.recognise(record(rng, "lift"))
    with pytest.raises(UnknownGestureError):
        online.correct("scalpel")
    out = online.correct("pinch")
    assert out.status == "corrected" and out.p == 0.0 and out.relabel == "pinch"
    online.confirm()                                   # nothing pending any more
    assert unchanged(before, params(lib))
    assert online.relabelled_[0][1] == "pinch"


def test_none_policy_never_updates(trained):
    lib = fresh(trained)
    before = params(lib)
    online = OnlineRecogniser(lib, NoUpdate(), min_confidence=0.0)
    rng = np.random.default_rng(7)
    for label in ("lift", "wave", "pinch"):
        online.recognise(record(rng, label))
    online.confirm()
    assert unchanged(before, params(lib))
    assert [o.status for o in online.log_] == ["kept"] * 3


def test_bad_results_are_reported_and_never_update(trained):
    lib = fresh(trained)
    before = params(lib)
    rng = np.random.default_rng(8)
    noisy = record(rng, "wave", noise=0.4)
    ci = lib.recognise(noisy).confidence
    assert ci < 0.99
    strict = OnlineRecogniser(lib, FixedWeight(0.5), min_confidence=ci + 0.01)
    out = strict.recognise(noisy)
    assert out.status == "bad" and "below" in out.reason
    stage = OnlineRecogniser(lib, FixedWeight(0.5), min_confidence=0.0)
    out = stage.recognise(record(rng, "lift"), valid_gestures={"wave"})
    assert out.status == "bad" and "not valid" in out.reason
    strict.confirm()
    stage.confirm()
    assert unchanged(before, params(lib))


def test_bad_input_leaves_the_online_state_alone(trained):
    lib = fresh(trained)
    online = OnlineRecogniser(lib, SarsaWeight(random_state=0), min_confidence=0.0)
    rng = np.random.default_rng(9)
    pending = online.recognise(record(rng, "lift"))
    with pytest.raises(InvalidSampleError):
        online.recognise(np.full((40, 3), np.nan))
    assert pending.status == "pending" and len(online.log_) == 1
    with pytest.raises(EmptyLibraryError):
        OnlineRecogniser(GestureLibrary())
