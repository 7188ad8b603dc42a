"""The forward-backward pass of the online update agrees with hmmlearn's public API, and no
module of therblig depends on hmmlearn's private modules."""

from pathlib import Path

import numpy as np
import pytest
from hmmlearn.hmm import CategoricalHMM

from gestures.hals.forward import backward_scaling, forward_scaling, posteriors, xi_sum
from gestures.hals.hmm import GestureHMM


def _random_hmm(rng, n_states, n_symbols, banded):
    start = rng.dirichlet(np.ones(n_states))
    trans = rng.dirichlet(np.ones(n_states), size=n_states)
    if banded:
        trans *= np.abs(np.subtract.outer(range(n_states), range(n_states))) <= 1
        trans /= trans.sum(axis=1, keepdims=True)
    return start, trans, rng.dirichlet(np.ones(n_symbols), size=n_states)


@pytest.mark.parametrize("n_states, banded", [(5, True), (3, False), (20, False)])
def test_forward_and_posteriors_equal_hmmlearns_score_and_predict_proba(n_states, banded):
    rng = np.random.default_rng(n_states)
    for _ in range(10):
        start, trans, emis = _random_hmm(rng, n_states, 12, banded)
        symbols = rng.integers(0, 12, int(rng.integers(2, 200)))
        ref = CategoricalHMM(n_components=n_states, n_features=12, implementation="scaling")
        ref.startprob_, ref.transmat_, ref.emissionprob_ = start, trans, emis
        frameprob = np.ascontiguousarray(emis[:, symbols].T)
        logprob, fwd, scaling = forward_scaling(start, trans, frameprob)
        assert logprob == ref.score(symbols[:, None])                 # bit for bit
        gamma = posteriors(fwd, backward_scaling(trans, frameprob, scaling))
        np.testing.assert_array_equal(gamma, ref.predict_proba(symbols[:, None]))
        assert GestureHMM(start, trans, emis).log_likelihood(symbols) == pytest.approx(logprob, rel=1e-12)


def test_expected_transitions_equal_the_unscaled_definition():
    rng = np.random.default_rng(3)
    start, trans, emis = _random_hmm(rng, 4, 6, False)
    symbols = rng.integers(0, 6, 12)
    fp = emis[:, symbols].T
    alpha = [start * fp[0]]
    for t in range(1, len(fp)):
        alpha.append((alpha[-1] @ trans) * fp[t])
    beta = [np.ones(4)]
    for t in range(len(fp) - 1, 0, -1):
        beta.insert(0, trans @ (fp[t] * beta[0]))
    p = alpha[-1].sum()
    expected = sum(np.outer(alpha[t], fp[t + 1] * beta[t + 1]) * trans for t in range(len(fp) - 1)) / p
    logprob, fwd, scaling = forward_scaling(start, trans, np.ascontiguousarray(fp))
    xi = xi_sum(fwd, trans, backward_scaling(trans, fp, scaling), fp)
    np.testing.assert_allclose(xi, expected, rtol=1e-10)
    assert logprob == pytest.approx(np.log(p), rel=1e-12)


def test_no_module_imports_hmmlearns_private_modules():
    root = Path(__file__).resolve().parents[1]
    offenders = [str(p.relative_to(root)) for folder in ("gestures", "benchmarks", "scenes", "planners",
                                                        "behaviours", "skills", "therblig", "common")
                 for p in (root / folder).rglob("*.py")
                 if "hmmlearn._" in p.read_text(encoding="utf-8") or "from hmmlearn import _" in p.read_text(encoding="utf-8")]
    assert offenders == []
