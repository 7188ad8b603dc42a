import numpy as np
import pytest
from hmmlearn.hmm import CategoricalHMM

from gestures.errors import GestureError, NotFittedError, UnknownCommandError
from gestures.imu.lower_hmm import LowerHMMClassifier, forward_log_likelihood, window_bounds
from gestures.imu.recogniser import session_frames
from tests.imu_helpers import session, small_model


def test_windows_of_150_move_by_30_and_the_last_is_flush_with_the_end():
    assert window_bounds(100, 150, 30) == [(0, 100)]
    assert window_bounds(150, 150, 30) == [(0, 150)]
    assert window_bounds(240, 150, 30) == [(0, 150), (30, 180), (60, 210), (90, 240)]
    assert window_bounds(250, 150, 30)[-2:] == [(90, 240), (100, 250)]


def test_forward_recursion_equals_hmmlearn():
    rng = np.random.default_rng(0)
    hmm = CategoricalHMM(n_components=4, n_features=6, random_state=0, init_params="")
    hmm.startprob_ = rng.dirichlet(np.ones(4))
    hmm.transmat_ = rng.dirichlet(np.ones(4), size=4)
    hmm.emissionprob_ = rng.dirichlet(np.ones(6), size=4)
    obs = rng.integers(0, 6, size=80)
    ours = forward_log_likelihood(obs, hmm.startprob_[None], hmm.transmat_[None], hmm.emissionprob_[None])
    assert ours[0] == pytest.approx(hmm.score(obs[:, None]), rel=1e-9)


def test_twenty_symbols_twenty_states_and_floored_emissions():
    lower = small_model().lower_
    assert lower.centroids_.shape == (20, 9)
    assert lower.emissionprob_.shape == (5, 20, 20)
    assert lower.emissionprob_.min() >= 1e-3 * 0.9  # floored then renormalised
    # a window made of one symbol no gesture ever showed still scores finitely
    assert np.all(np.isfinite(lower.window_log_likelihoods(np.full(150, 7))))


def test_held_out_ground_truth_segments_are_recognised():
    lower = small_model().lower_
    X, y = [], []
    for s in (session(0, 3), session(1, 3)):  # sessions no layer was trained on
        V, _ = session_frames(s.samples, 150.0)
        X += [V[g.start:g.end] for g in s.segments]
        y += [g.command for g in s.segments]
    assert lower.score(X, y) > 0.8
    proba = lower.predict_proba(X[:5])
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    assert lower.classes_[np.argmax(proba, axis=1)].tolist() == lower.predict(X[:5]).tolist()


def test_majority_vote_breaks_ties_by_likelihood():
    lower = small_model().lower_
    # one window each for gestures 0 and 1; summed log-likelihoods -6 and -5: gesture 1 wins
    ll = np.array([[-1.0, -5, -9, -9, -9], [-5, 0.0, -9, -9, -9]])
    winner, votes = lower.decide(ll)
    assert winner == 1 and votes[0] == votes[1] == pytest.approx(0.5)


def test_bad_input_is_refused():
    with pytest.raises(NotFittedError):
        LowerHMMClassifier().predict([np.zeros((10, 9))])
    with pytest.raises(GestureError, match=r"\(n, 9\)"):
        small_model().lower_.predict([np.zeros((10, 6))])
    with pytest.raises(GestureError, match="NaN"):
        small_model().lower_.predict([np.full((10, 9), np.nan)])
    with pytest.raises(UnknownCommandError):
        small_model().lower_.window_log_likelihoods(np.array([0, 20]))
    with pytest.raises(GestureError, match="two gestures"):
        LowerHMMClassifier().fit([np.zeros((10, 9))], [0])


def test_default_behaviour_on_the_projects_9d_150hz_vectors_is_pinned():
    """Predictions and scores of the small model on held-out sessions, recorded before the lower
    layer took any channel count, rate and label (issue 13): the IMU benchmark's figures stay
    comparable."""
    lower = small_model().lower_
    X = []
    for s in (session(0, 3), session(1, 3)):
        V, _ = session_frames(s.samples, 150.0)
        X += [V[g.start:g.end] for g in s.segments]
    assert lower.predict(X).tolist() == [0, 0, 2, 0, 2, 1, 2, 3, 2, 1, 2, 1, 2, 0, 3, 2, 0, 2, 0, 4,
                                         1, 2, 0, 4, 2, 0, 3, 2, 3, 0, 2, 1, 3, 2, 4, 2, 4, 1, 2, 4]
    np.testing.assert_allclose([lower.segment_log_likelihoods(x).sum() for x in X[:6]],
                               [-12838.0747, -22264.6854, -14911.5791, -10728.7617, -22988.0917, -16131.8869],
                               atol=1e-3)
    np.testing.assert_allclose(V[::500].sum(axis=1)[:6],
                               [9.522957, 10.428886, 9.658843, 9.830329, 6.90479, 9.727554], atol=1e-5)


def test_the_windows_of_a_batch_of_segments_score_as_each_window_alone():
    from gestures.imu.lower_hmm import LowerHMMClassifier, window_bounds
    from tests.recogniser_entries import wave_data

    X, y = wave_data()   # 3 channels, 28-39 samples: windows of 20 moving 5, and a flush one
    lower = LowerHMMClassifier(n_symbols=6, n_states=4, n_iter=5, n_restarts=1, window=20, step=5).fit(X, y)
    for x, batch in zip(X, lower._windows_ll(X)):
        sym = lower.symbols(x)
        alone = [lower.window_log_likelihoods(sym[a:b]) for a, b in window_bounds(len(x), 20, 5)]
        np.testing.assert_allclose(batch, alone, rtol=1e-12)
    assert list(lower.predict(X)) == [lower.classes_[lower.decide(lower.segment_log_likelihoods(x))[0]] for x in X]
