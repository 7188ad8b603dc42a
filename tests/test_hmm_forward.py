"""The one forward pass of the discrete-HMM recognisers agrees with hmmlearn's public score."""

import numpy as np
import pytest
from hmmlearn.hmm import CategoricalHMM

from gestures.hmm_forward import forward_log_likelihood


def _random_hmm(rng, n_states, n_symbols, banded):
    start = rng.random(n_states)
    trans = rng.random((n_states, n_states))
    if banded:
        trans = np.triu(trans) * (np.abs(np.subtract.outer(range(n_states), range(n_states))) <= 1)
    emit = rng.random((n_states, n_symbols)) + 1e-3
    return (start / start.sum(), trans / trans.sum(axis=1, keepdims=True),
            emit / emit.sum(axis=1, keepdims=True))


@pytest.mark.parametrize("n_states,banded", [(5, True), (5, False), (20, False)])
def test_every_models_log_likelihood_equals_hmmlearns_score(n_states, banded):
    rng = np.random.default_rng(n_states + banded)
    models = [_random_hmm(rng, n_states, 30, banded) for _ in range(3)]
    symbols = rng.integers(0, 30, size=150)
    ours = forward_log_likelihood(symbols, *(np.stack(p) for p in zip(*models)))
    for (start, trans, emit), value in zip(models, ours):
        ref = CategoricalHMM(n_components=n_states, n_features=30, implementation="scaling")
        ref.startprob_, ref.transmat_, ref.emissionprob_ = start, trans, emit
        assert value == pytest.approx(ref.score(symbols[:, None]), rel=1e-12)


def test_a_record_impossible_under_a_model_scores_minus_infinity_for_it_alone():
    start = np.array([[1.0, 0.0], [0.5, 0.5]])
    trans = np.array([[[1.0, 0.0], [0.0, 1.0]], [[0.5, 0.5], [0.5, 0.5]]])
    emit = np.array([[[1.0, 0.0], [0.0, 1.0]], [[0.5, 0.5], [0.5, 0.5]]])
    ll = forward_log_likelihood(np.array([0, 1, 1]), start, trans, emit)
    assert ll[0] == -np.inf
    assert ll[1] == pytest.approx(3 * np.log(0.5))


@pytest.mark.parametrize("n_states,banded", [(5, True), (20, False)])
def test_a_batch_of_records_scores_each_as_the_single_record_pass_does(n_states, banded):
    from gestures.hmm_forward import forward_log_likelihoods

    rng = np.random.default_rng(7 + n_states)
    params = [np.stack(p) for p in zip(*(_random_hmm(rng, n_states, 12, banded) for _ in range(4)))]
    records = rng.integers(0, 12, size=(9, 37))
    batch = forward_log_likelihoods(records, *params)
    assert batch.shape == (9, 4)
    for row, o in zip(batch, records):
        np.testing.assert_allclose(row, forward_log_likelihood(o, *params), rtol=1e-13, atol=0)


def test_a_batch_keeps_minus_infinity_for_the_impossible_record_only():
    from gestures.hmm_forward import forward_log_likelihoods

    start = np.array([[1.0, 0.0], [0.5, 0.5]])
    trans = np.array([[[1.0, 0.0], [0.0, 1.0]], [[0.5, 0.5], [0.5, 0.5]]])
    emit = np.array([[[1.0, 0.0], [0.0, 1.0]], [[0.5, 0.5], [0.5, 0.5]]])
    ll = forward_log_likelihoods(np.array([[0, 1, 1], [0, 0, 0]]), start, trans, emit)
    assert ll[0, 0] == -np.inf and ll[1, 0] == 0.0
    np.testing.assert_allclose(ll[:, 1], 3 * np.log(0.5))
