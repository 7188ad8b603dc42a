"""Issue 13, "any sensor": the glove library and the IMU lower layer on data that is not their own.

Other channel counts, other rates, one channel, short recordings, labels of any hashable type;
and every kind of bad input gets its own error from the shared root with nothing changed.
"""

from __future__ import annotations

import time
from functools import lru_cache

import numpy as np
import pytest

from common.errors import TherbligError
from gestures.errors import (AlphabetTooLargeError, FeatureCountError, InvalidSampleError,
                             SampleRateError, SegmentTooShortError, TrainingDataError)
from gestures.hals import GestureLibrary
from gestures.imu.isolated import IsolatedImuRecogniser
from gestures.imu.lower_hmm import LowerHMMClassifier, windows_for_rate
from gestures.imu.preprocessing import FeatureExtractor, LowPass, signal_cutoff


def _bumps(seed: int, per_class: int, channels: int, length=(30, 45), labels=("a", "b", "c")):
    """Noisy bumps: class k moves channel k % channels up, down, or up-down-up."""
    rng = np.random.default_rng(seed)
    X, y = [], []
    for _ in range(per_class):
        for k, lab in enumerate(labels):
            n = int(rng.integers(*length))
            t = np.linspace(0, 1, n)
            shape = [np.sin(np.pi * t) ** 2, -np.sin(np.pi * t) ** 2, np.sin(3 * np.pi * t)][k % 3]
            x = rng.normal(0, 0.05, (n, channels))
            x[:, k % channels] += rng.uniform(0.8, 1.2) * shape
            X.append(x)
            y.append(lab)
    return X, y


def _small_lower(**kw):
    return LowerHMMClassifier(n_symbols=6, n_states=4, n_iter=5, n_restarts=1, window=20, step=5, **kw)


@lru_cache(maxsize=None)
def _library():
    X, y = _bumps(0, 5, 3)
    return GestureLibrary(min_length=8, n_iter=8).fit(X, y), X, y


# -- the glove library -------------------------------------------------------------------------
def test_glove_library_defaults_on_glove_like_data_are_unchanged():
    """Pinned before issue 13's changes: same alphabet, same predictions, same scores."""
    from tests.hals_synthetic import RELEVANCE, dataset

    X, y = dataset(0, 6)
    X_test, _ = dataset(1, 2)
    lib = GestureLibrary(relevance=RELEVANCE, n_iter=10).fit(X, y)
    assert lib.cluster_counts_.tolist() == [4, 4, 3] and lib.selected_features_.tolist() == [0, 2, 1]
    assert lib.predict(X_test).tolist() == ["lift", "wave", "pinch", "lift", "wave", "pinch"]
    np.testing.assert_allclose(lib.score_samples(X_test[:2]),
                               [[-49.6691, -366.4308, -381.3479], [-176.1109, -175.7736, -28.2036]], atol=1e-3)


def test_an_alphabet_above_the_cap_is_refused_at_once_naming_its_size_and_what_to_set():
    lib, X, y = _library()
    before = lib.predict_proba(X[:3])
    X12, y12 = _bumps(1, 3, 12, labels=tuple("abcdefghijkl"))
    t0 = time.process_time()
    with pytest.raises(AlphabetTooLargeError, match=r"max_tags=65536.*max_per_gesture") as err:
        lib.set_params(k_min=8, k_max=8, max_per_gesture=2).fit(X12, y12)
    assert time.process_time() - t0 < 5.0          # refused before any HMM is trained
    assert "tags" in str(err.value) and isinstance(err.value, TherbligError)
    lib.set_params(k_min=2, k_max=4, max_per_gesture=2)
    np.testing.assert_array_equal(lib.predict_proba(X[:3]), before)   # nothing changed


def test_raising_max_tags_or_lowering_k_max_lets_the_same_data_train():
    X, y = _bumps(2, 3, 4)
    with pytest.raises(AlphabetTooLargeError):
        GestureLibrary(max_tags=4, n_iter=3).fit(X, y)
    lib = GestureLibrary(max_tags=16, k_max=2, n_iter=3).fit(X, y)
    assert lib.n_symbols_ <= 16 and lib.score(X, y) >= 0.9


def test_short_recordings_are_refused_naming_the_min_length_to_set_and_accepted_with_it():
    X, y = _bumps(3, 3, 2, length=(5, 12))
    shortest = min(len(x) for x in X)
    with pytest.raises(SegmentTooShortError, match=rf"GestureLibrary\(min_length={shortest}\)"):
        GestureLibrary().fit(X, y)
    lib = GestureLibrary(min_length=shortest, n_iter=3).fit(X, y)
    assert len(lib.predict(X)) == len(X)
    with pytest.raises(SegmentTooShortError, match=r"min_length=\d+"):
        lib.predict([X[0][: shortest - 1]])


def test_one_channel_recordings_may_be_one_dimensional_arrays():
    X, y = _bumps(4, 4, 1, labels=("up", "down"))
    lib = GestureLibrary(n_iter=5).fit([x[:, 0] for x in X], y)
    assert lib.n_channels_ == 1
    assert lib.predict([x[:, 0] for x in X]).tolist() == lib.predict(X).tolist()
    assert lib.score(X, y) >= 0.9


@pytest.mark.parametrize("labels", [(3, 7, 11), (("left", 1), ("right", 2), ("left", 2))],
                         ids=["integers", "tuples"])
def test_glove_library_gives_labels_back_as_given(labels):
    X, y = _bumps(5, 3, 3, labels=labels)
    lib = GestureLibrary(n_iter=5).fit(X, y)
    pred = lib.predict(X).tolist()
    assert set(pred) <= set(labels) and {type(p) for p in pred} == {type(labels[0])}
    assert lib.classes_.shape == (3,)
    assert lib.recognise(X[0]).label in labels


def test_glove_library_refuses_an_empty_list_and_bad_settings_with_its_own_errors():
    lib, X, _ = _library()
    for call in (lib.predict, lib.predict_proba, lib.score_samples):
        with pytest.raises(InvalidSampleError, match="empty"):
            call([])
    with pytest.raises(TrainingDataError, match="max_tags"):
        GestureLibrary(max_tags=1).fit(*_bumps(6, 2, 3))
    with pytest.raises(TrainingDataError, match="min_length"):
        GestureLibrary(min_length=0).fit(*_bumps(6, 2, 3))


# -- IMU preprocessing at any rate ---------------------------------------------------------------
def test_preprocessing_at_the_seed_rate_keeps_the_seed_constants():
    fe = FeatureExtractor()
    assert fe.cutoff_hz == 5.0 and fe.mean.window == 15 and fe.n_features == 9
    assert windows_for_rate(150.0) == {"window": 150, "step": 30}


def test_a_10_hz_stream_is_filtered_below_its_nyquist_frequency():
    assert signal_cutoff(10.0) == pytest.approx(4.0)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(100, 6))
    x[:, 2] += 9.81
    fe = FeatureExtractor(rate_hz=10.0)
    V = fe.transform(x)
    assert V.shape == (100, 9) and np.all(np.isfinite(V)) and fe.mean.window == 2
    live = FeatureExtractor(rate_hz=10.0)
    np.testing.assert_allclose(np.array([live.step(s) for s in x]), V, atol=1e-12)


def test_rates_and_cutoffs_that_cannot_work_are_refused_with_sample_rate_errors():
    for rate in (0.0, -5.0, float("nan"), "fast"):
        with pytest.raises(SampleRateError):
            FeatureExtractor(rate_hz=rate)
    with pytest.raises(SampleRateError, match="Nyquist"):
        FeatureExtractor(rate_hz=10.0, cutoff_hz=5.0)          # asked for, at Nyquist
    with pytest.raises(SampleRateError, match="Nyquist"):
        LowPass(8.0)                                            # the seed's 5 Hz asked explicitly
    with pytest.raises(SampleRateError, match="gravity_cutoff_hz"):
        FeatureExtractor(rate_hz=0.5)                           # 0.3 Hz posture filter above Nyquist


def test_any_channel_count_in_the_sensor_frame_and_triples_in_the_gravity_frame():
    x = np.random.default_rng(1).normal(size=(40, 4))
    V = FeatureExtractor(rate_hz=50.0, frame="sensor", channels=4).transform(x)
    assert V.shape == (40, 7)                                   # 4 filtered + deviation of the first 3
    one = FeatureExtractor(rate_hz=50.0, frame="sensor", channels=1).transform(x[:, :1])
    assert one.shape == (40, 2)
    assert FeatureExtractor(rate_hz=50.0, channels=9).transform(np.tile(x[:, :3], 3)).shape == (40, 12)
    with pytest.raises(FeatureCountError, match="frame='sensor'"):
        FeatureExtractor(rate_hz=50.0, channels=4)
    with pytest.raises(FeatureCountError):
        FeatureExtractor(rate_hz=50.0, frame="sensor", channels=4).transform(x[:, :3])


# -- the IMU lower layer on any vectors -------------------------------------------------------------
def test_lower_hmms_take_any_channel_count_and_give_string_labels_back():
    X, y = _bumps(7, 4, 2, labels=("circle", "swipe", "tap"))
    lower = _small_lower().fit(X, y)
    assert lower.n_channels_ == 2 and lower.classes_.tolist() == ["circle", "swipe", "tap"]
    assert lower.score(X, y) >= 0.9
    assert {type(p) for p in lower.predict(X).tolist()} == {str}


def test_lower_hmms_refuse_bad_input_with_their_own_errors_and_change_nothing():
    X, y = _bumps(8, 3, 2)
    lower = _small_lower().fit(X, y)
    before = lower.predict_proba(X)
    bad_nan = X[1].copy()
    bad_nan[3, 0] = np.nan
    for bad, error in (([], InvalidSampleError), ([X[0], bad_nan], InvalidSampleError),
                       ([X[0], X[1][:, :1]], FeatureCountError), ([X[0], X[1][:0]], SegmentTooShortError)):
        with pytest.raises(error):
            lower.predict(bad)
    with pytest.raises(TrainingDataError, match="n_symbols"):
        lower.fit([x[:1] for x in X[:3]], y[:3])               # 3 vectors cannot make 6 symbols
    with pytest.raises(TrainingDataError):
        lower.fit(X, y[:-1])
    with pytest.raises(InvalidSampleError, match="empty"):
        lower.fit([], [])
    np.testing.assert_array_equal(lower.predict_proba(X), before)


def test_isolated_imu_recordings_at_10_hz_are_recognised():
    """Raw 6-channel accelerometer + gyroscope recordings at 10 Hz: waves along x, y or z."""
    rng = np.random.default_rng(9)
    X, y = [], []
    for _ in range(4):
        for axis, name in enumerate(("front-back", "left-right", "up-down")):
            n = int(rng.integers(40, 60))
            t = np.arange(n) / 10.0
            x = rng.normal(0, 0.1, (n, 6))
            x[:, 2] += 9.81
            x[:, axis] += 3.0 * np.sin(2 * np.pi * rng.uniform(0.8, 1.2) * t)
            x[:, 3 + axis] += 2.0 * np.cos(2 * np.pi * t)
            X.append(x)
            y.append(name)
    model = IsolatedImuRecogniser(rate_hz=10.0, lower=_small_lower()).fit(X[:9], y[:9])
    assert model.lower_.n_channels_ == 9
    assert model.score(X[9:], y[9:]) == 1.0
    with pytest.raises(SampleRateError):
        IsolatedImuRecogniser(rate_hz=10.0, cutoff_hz=6.0).fit(X, y)


def test_every_batch_call_refuses_a_bare_item_an_empty_list_and_a_non_list_alike():
    from gestures.base import batch_items

    with pytest.raises(InvalidSampleError, match=r"got one 2-D array \(wrap a single segment in a list\)"):
        batch_items(np.zeros((5, 3)), "segment", "(n, D)")
    with pytest.raises(InvalidSampleError, match="give at least one record"):
        batch_items([], "record")
    with pytest.raises(InvalidSampleError, match=r"list of \(H, W, 3\) images"):
        batch_items(7, "image", "(H, W, 3)", item_ndim=3)
    stacked = np.zeros((2, 5, 3))       # a 3-D array is a batch of two sequences
    assert [a.shape for a in batch_items(stacked)] == [(5, 3), (5, 3)]
