"""The one forward pass of the discrete-HMM recognisers agrees with hmmlearn's public score."""

import numpy as np
import pytest
from hmmlearn.hmm import CategoricalHMM

from gestures.hmm_forward import forward_log_likelihood, forward_log_likelihood_pairwise

BOTH = pytest.mark.parametrize("forward", [forward_log_likelihood, forward_log_likelihood_pairwise],
                               ids=["sequential", "pairwise"])


def _random_hmm(rng, n_states, n_symbols, banded):
    start = rng.random(n_states)
    trans = rng.random((n_states, n_states))
    if banded:
        trans = np.triu(trans) * (np.abs(np.subtract.outer(range(n_states), range(n_states))) <= 1)
    emit = rng.random((n_states, n_symbols)) + 1e-3
    return (start / start.sum(), trans / trans.sum(axis=1, keepdims=True),
            emit / emit.sum(axis=1, keepdims=True))


@BOTH
@pytest.mark.parametrize("n_states,banded,length", [(5, True, 150), (5, False, 151), (20, False, 150),
                                                    (5, True, 1), (5, True, 2), (5, True, 3)])
def test_every_models_log_likelihood_equals_hmmlearns_score(forward, n_states, banded, length):
    rng = np.random.default_rng(n_states + banded + length)
    models = [_random_hmm(rng, n_states, 30, banded) for _ in range(3)]
    symbols = rng.integers(0, 30, size=length)
    ours = forward(symbols, *(np.stack(p) for p in zip(*models)))
    for (start, trans, emit), value in zip(models, ours):
        ref = CategoricalHMM(n_components=n_states, n_features=30, implementation="scaling")
        ref.startprob_, ref.transmat_, ref.emissionprob_ = start, trans, emit
        assert value == pytest.approx(ref.score(symbols[:, None]), rel=1e-12)


def test_the_pairwise_product_does_not_underflow_on_a_long_record_of_floored_emissions():
    rng = np.random.default_rng(3)
    start, trans, emit = _random_hmm(rng, 5, 400, True)
    emit = np.maximum(emit * 0 + 1e-4, emit)
    emit /= emit.sum(axis=1, keepdims=True)
    symbols = rng.integers(0, 400, size=2000)              # log-likelihood ~ -12 000
    args = (symbols, start[None], trans[None], emit[None])
    assert forward_log_likelihood_pairwise(*args)[0] == pytest.approx(forward_log_likelihood(*args)[0], rel=1e-12)


@BOTH
def test_a_record_impossible_under_a_model_scores_minus_infinity_for_it_alone(forward):
    start = np.array([[1.0, 0.0], [0.5, 0.5]])
    trans = np.array([[[1.0, 0.0], [0.0, 1.0]], [[0.5, 0.5], [0.5, 0.5]]])
    emit = np.array([[[1.0, 0.0], [0.0, 1.0]], [[0.5, 0.5], [0.5, 0.5]]])
    ll = forward(np.array([0, 1, 1]), start, trans, emit)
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


def test_a_models_pairwise_score_is_the_same_bits_alone_or_with_others():
    rng = np.random.default_rng(11)
    models = [_random_hmm(rng, 5, 40, True) for _ in range(3)]
    symbols = rng.integers(0, 40, size=173)
    together = forward_log_likelihood_pairwise(symbols, *(np.stack(p) for p in zip(*models)))
    for k, (start, trans, emit) in enumerate(models):
        alone = forward_log_likelihood_pairwise(symbols, start[None], trans[None], emit[None])
        assert alone[0] == together[k]
