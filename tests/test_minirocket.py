"""MiniRocket's length policy: how sequences of other lengths are brought to one length, and
the ``"auto"`` choice made by cross-validation on the training data only."""

from __future__ import annotations

import numpy as np
import pytest

from gestures.errors import TrainingDataError
from gestures.modern.minirocket import pad_to_length, resample_to_length
from tests.recogniser_entries import HAVE_AEON, wave_data

needs_aeon = pytest.mark.skipif(not HAVE_AEON, reason="needs aeon (the bench extra)")


def test_padding_appends_zeros_and_keeps_the_samples_as_recorded():
    x = np.arange(6.0).reshape(3, 2) + 1.0
    out = pad_to_length(x, 5)
    np.testing.assert_array_equal(out[:3], x)
    np.testing.assert_array_equal(out[3:], 0.0)


def test_padding_resamples_a_longer_sequence_down_instead_of_cutting_it():
    x = np.linspace(0.0, 1.0, 20)[:, None]
    out = pad_to_length(x, 10)
    np.testing.assert_allclose(out, resample_to_length(x, 10))
    assert out[-1, 0] == 1.0


@needs_aeon
def test_auto_chooses_the_policy_with_the_better_cross_validated_training_accuracy():
    from gestures.modern import MiniRocketRecogniser

    X, y = wave_data()   # lengths 28-39
    m = MiniRocketRecogniser(n_kernels=84, cv=3).fit(X, y)
    scores = m.length_policy_scores_
    assert set(scores) == {"resample", "pad"} and all(0.0 <= s <= 1.0 for s in scores.values())
    assert m.length_policy_ == ("pad" if scores["pad"] > scores["resample"] else "resample")
    assert m.length_policy == "auto"   # the parameter is left as given


@needs_aeon
def test_auto_on_series_of_one_length_resamples_without_cross_validating():
    from gestures.modern import MiniRocketRecogniser

    X, y = wave_data()
    X = [resample_to_length(x, 30) for x in X]
    m = MiniRocketRecogniser(n_kernels=84).fit(X, y)
    assert (m.length_policy_, m.length_policy_scores_) == ("resample", {})


@needs_aeon
def test_a_fixed_policy_is_used_as_given_and_padding_appends_zeros_to_each_series():
    from gestures.modern import MiniRocketRecogniser

    X, y = wave_data()
    pad = MiniRocketRecogniser(n_kernels=84, length_policy="pad").fit(X, y)
    assert pad.length_policy_ == "pad" and pad.length_policy_scores_ == {}
    batch = pad._batch(X[:1], pad.length_)
    assert batch.shape == (1, 3, pad.length_) and np.all(batch[0, :, len(X[0]):] == 0.0)


@pytest.mark.parametrize("params, match", [({"length_policy": "stretch"}, "length_policy"),
                                           ({"cv": 1}, "cv"), ({"cv": True}, "cv")])
def test_a_bad_policy_setting_is_refused_and_leaves_the_recogniser_unfitted(params, match):
    from gestures.modern import MiniRocketRecogniser

    X, y = wave_data()
    m = MiniRocketRecogniser(n_kernels=84, **params)
    with pytest.raises(TrainingDataError, match=match):
        m.fit(X, y)
    assert not hasattr(m, "classes_") and not hasattr(m, "length_policy_")
