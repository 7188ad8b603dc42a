"""The gesture library estimator: fit / predict / predict_proba / score on N-D sequences."""

import numpy as np
import pytest
from hmmlearn.hmm import CategoricalHMM

from gestures.errors import (EmptyLibraryError, FeatureCountError, InvalidSampleError,
                             SegmentTooShortError, TrainingDataError)
from gestures.hals import GestureLibrary
from gestures.hals.hmm import banded_transmat
from tests.hals_synthetic import RELEVANCE, dataset


@pytest.fixture(scope="module")
def library():
    X, y = dataset(0, 12)
    return GestureLibrary(relevance=RELEVANCE, random_state=0).fit(X, y)


def snapshot(lib):
    return {g: (m.startprob.copy(), m.transmat.copy(), m.emissionprob.copy())
            for g, m in lib.models_.items()}


def same(a, b):
    return a.keys() == b.keys() and all(
        all(np.array_equal(x, y) for x, y in zip(a[g], b[g])) for g in a)


def test_fit_returns_self_and_learns_one_five_state_model_per_gesture(library):
    assert list(library.classes_) == ["lift", "pinch", "wave"]
    assert all(m.n_states == 5 for m in library.models_.values())
    assert library.n_symbols_ == int(np.prod(library.cluster_counts_))
    assert all(m.emissionprob.shape == (5, library.n_symbols_) for m in library.models_.values())


def test_held_out_records_are_recognised(library):
    X, y = dataset(99, 10)           # another seed: records never seen in training
    assert library.score(X, y) >= 0.95
    proba = library.predict_proba(X)
    assert np.allclose(proba.sum(axis=1), 1.0)
    assert np.array_equal(library.classes_[proba.argmax(axis=1)], library.predict(X))
    assert library.score_samples(X).shape == (30, 3)


def test_transitions_stay_banded_after_baum_welch(library):
    band = banded_transmat(5) > 0
    for m in library.models_.values():
        assert np.all(m.transmat[~band] == 0.0)
        assert np.allclose(m.transmat.sum(axis=1), 1.0)


def test_forward_log_likelihood_matches_hmmlearn(library):
    X, _ = dataset(5, 1)
    symbols = library.encode(X[0])
    for g, m in library.models_.items():
        ref = CategoricalHMM(n_components=5, n_features=library.n_symbols_)
        ref.startprob_, ref.transmat_, ref.emissionprob_ = m.startprob, m.transmat, m.emissionprob
        assert m.log_likelihood(symbols) == pytest.approx(ref.score(symbols[:, None]))


def test_emission_floor_keeps_unseen_tags_finite(library):
    m = library.models_["lift"]
    assert m.emissionprob.min() >= library.emission_floor * 0.5
    unseen = np.arange(library.n_symbols_)          # every tag, seen or not
    assert np.isfinite(m.log_likelihood(unseen))


def test_bad_records_raise_specific_errors_and_change_nothing(library):
    before = snapshot(library)
    good = dataset(7, 1)[0][0]
    nan = good.copy()
    nan[4, 1] = np.nan
    with pytest.raises(InvalidSampleError):
        library.predict([nan])
    with pytest.raises(InvalidSampleError):
        library.recognise(np.full_like(good, np.inf))
    with pytest.raises(FeatureCountError):
        library.recognise(good[:, :2])
    with pytest.raises(SegmentTooShortError):
        library.recognise(good[:3])
    with pytest.raises(InvalidSampleError):
        library.recognise(np.zeros(5))
    assert same(before, snapshot(library))


def test_empty_library_refuses_to_recognise():
    with pytest.raises(EmptyLibraryError):
        GestureLibrary().predict([np.zeros((20, 3))])


def test_failed_refit_leaves_the_trained_library_intact(library):
    before = snapshot(library)
    X, y = dataset(3, 3)
    with pytest.raises(TrainingDataError):
        library.fit(X, y[:-1])
    X[4] = X[4].copy()
    X[4][0, 0] = np.nan
    with pytest.raises(InvalidSampleError):
        library.fit(X, y)
    with pytest.raises(TrainingDataError):
        library.fit([], [])
    with pytest.raises(TrainingDataError):    # nothing moves above a huge threshold
        library.__class__(relevance=np.full(3, 100.0)).fit(*dataset(3, 3))
    assert same(before, snapshot(library))


def test_scikit_learn_contract(library):
    from sklearn.base import clone
    fresh = clone(library)
    a, b = fresh.get_params(), library.get_params()
    assert a.keys() == b.keys() and np.array_equal(a.pop("relevance"), b.pop("relevance"))
    assert a == b
    assert not hasattr(fresh, "models_")          # learned state ends in _ and is not cloned
    assert fresh.set_params(n_iter=5).n_iter == 5


def test_relevance_defaults_from_a_rest_recording():
    X, y = dataset(1, 6)
    rest = np.random.default_rng(0).normal(0, 0.02, size=(300, 3))
    lib = GestureLibrary().fit(X, y, rest=rest)
    assert np.allclose(lib.relevance_, 10 * rest.std(axis=0))
    assert lib.score(*dataset(50, 5)) >= 0.9
