"""The shared recogniser contract, held by the seed-002/003 recognisers and MiniRocket."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone

from gestures.errors import (FeatureCountError, InvalidSampleError, NotFittedError, SegmentTooShortError,
                             TrainingDataError)
from tests.recogniser_entries import ENTRIES

IDS = [e[0] for e in ENTRIES]


@pytest.fixture(scope="module", params=ENTRIES, ids=IDS)
def fitted(request):
    name, make, data = request.param
    X, y = data()
    return name, make, data, make().fit(X, y), X, y


def test_fit_returns_self_and_predicts_one_known_label_per_sequence(fitted):
    _, make, data, model, X, y = fitted
    pred = model.predict(X)
    assert pred.shape == (len(X),)
    assert set(pred) <= set(y)
    assert list(model.classes_) == sorted(set(y))
    assert model.score(X, y) >= 0.8  # its own training data, well separated


def test_proba_rows_sum_to_one_in_class_order(fitted):
    _, _, _, model, X, _ = fitted
    p = model.predict_proba(X[:4])
    assert p.shape == (4, len(model.classes_))
    assert np.allclose(p.sum(axis=1), 1.0) and np.all(p >= 0)
    assert list(model.classes_[np.argmax(p, axis=1)]) == list(model.predict(X[:4]))


def test_integer_labels_come_back_as_integers(fitted):
    _, make, data, _, _, _ = fitted
    X, y = data()
    code = {c: 10 * i + 3 for i, c in enumerate(sorted(set(y)))}
    model = make().fit(X, [code[c] for c in y])
    pred = model.predict(X)
    assert all(isinstance(p, (int, np.integer)) for p in pred)
    assert set(int(p) for p in pred) <= set(code.values())


def test_clone_and_get_params_round_trip(fitted):
    _, make, _, model, X, _ = fitted
    twin = clone(model)
    assert twin.get_params() == make().get_params()
    with pytest.raises(NotFittedError):
        twin.predict(X[:1])


def _same(model, X, before):
    assert np.allclose(model.predict_proba(X[:3]), before)


@pytest.mark.parametrize("bad", ["nan", "channels", "short", "empty", "one_2d_array"])
def test_bad_input_at_prediction_is_refused_and_changes_nothing(fitted, bad):
    _, _, _, model, X, _ = fitted
    before = model.predict_proba(X[:3])
    x = X[0].copy()
    if bad == "nan":
        x[len(x) // 2, 0] = np.nan
        args, err = [x], InvalidSampleError
    elif bad == "channels":
        args, err = [np.hstack([x, x[:, :1]])], FeatureCountError
    elif bad == "short":
        args, err = [x[:model._min_length() - 1]], SegmentTooShortError
    elif bad == "empty":
        args, err = [], InvalidSampleError
    else:
        args, err = x, InvalidSampleError
    for method in (model.predict, model.predict_proba):
        with pytest.raises(err):
            method(args)
    _same(model, X, before)


def test_bad_training_data_is_refused_and_leaves_the_fitted_model_as_it_was(fitted):
    _, _, _, model, X, y = fitted
    before = model.predict_proba(X[:3])
    bad = [x.copy() for x in X]
    bad[1][0, 0] = np.nan
    with pytest.raises(InvalidSampleError):
        model.fit(bad, y)
    with pytest.raises(TrainingDataError):
        model.fit(X, y[:-1])
    with pytest.raises(TrainingDataError):
        model.fit(X, [y[0]] * len(y))  # one class only
    with pytest.raises(InvalidSampleError):
        model.fit([], [])
    _same(model, X, before)


@pytest.mark.parametrize("entry", [e for e in ENTRIES if e[0] != "laban-hmm"], ids=lambda e: e[0])
def test_any_sensor_one_channel_data_and_mixed_lengths(entry):
    name, make, data = entry
    X, y = data()
    one = [x[:, -1:] for x in X]  # one informative channel
    model = make().fit(one, y)
    assert model.n_channels_ == 1
    assert model.score(one, y) >= 0.6
    with pytest.raises(FeatureCountError):
        model.predict([X[0]])
