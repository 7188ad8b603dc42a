"""The contract every gesture recogniser of therblig keeps (gestures/base.py), checked on each.

Each entry of :data:`ENTRIES` is a recogniser: a factory of the unfitted estimator, a builder of
a small generated data set (training X and y, fit keyword arguments, held-out X), a save and a
load function, and the three kinds of bad input with the error each must raise.  Every test
below runs on every entry.  **Adding a recogniser means adding one entry here**; if it passes,
it fits the rest of therblig (streams, files, benchmarks).

The data sets are tiny (seconds to fit): this checks the contract, not the accuracy; the
benchmarks measure that on held-out users.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Callable

import numpy as np
import pytest
from sklearn.base import clone

from gestures.errors import (FeatureCountError, GestureError, InvalidSampleError, ModelFileError,
                             SegmentTooShortError)


@dataclass
class Entry:
    name: str
    make: Callable[[], Any]                  # the unfitted recogniser
    data: Callable[[], tuple]                # (X_train, y_train, fit_kwargs, X_test)
    save: Callable[[Any, Any], Any]          # (model, path)
    load: Callable[[Any], Any]               # path -> model
    bad: dict = field(default_factory=dict)  # kind -> (make a bad item from a good one, error class)


# -- the glove library (gestures/hals) -------------------------------------------------------
@lru_cache(maxsize=None)
def _glove_data():
    from tests.hals_synthetic import dataset

    X, y = dataset(0, 6)
    X_test, _ = dataset(1, 2)
    return X, y, {}, X_test


def _glove():
    from gestures.hals import GestureLibrary
    from tests.hals_synthetic import RELEVANCE

    return GestureLibrary(relevance=RELEVANCE, n_iter=10)


def _glove_save(model, path):
    from gestures.hals import save_library

    save_library(path, model)


def _glove_load(path):
    from gestures.hals import load_library

    return load_library(path)[0]


# -- the wrist-IMU recogniser (gestures/imu) ------------------------------------------------
@lru_cache(maxsize=None)
def _imu_data():
    from gestures.imu.simulator import COMMANDS
    from tests.imu_helpers import session

    def recordings(sessions):
        X, y = [], []
        for s in sessions:
            for g in s.segments:
                X.append(s.samples[max(g.start - 30, 0):g.end + 30])
                y.append(COMMANDS[g.command])
        return X, y

    X, y = recordings([session(0, 0)])
    X_test, _ = recordings([session(1, 3)])
    return X, y, {}, X_test[:8]


def _imu():
    from gestures.imu.lower_hmm import LowerHMMClassifier
    from gestures.imu.recogniser import ImuRecogniser

    return ImuRecogniser(lower=LowerHMMClassifier(n_symbols=8, n_states=6, n_iter=5, n_restarts=1))


def _imu_save(model, path):
    from gestures.imu.persistence import save_recogniser

    save_recogniser(model, path)


def _imu_load(path):
    from gestures.imu.persistence import load_recogniser

    return load_recogniser(path)


# -- the hand-image recogniser (gestures/hand_images) ----------------------------------------
@lru_cache(maxsize=None)
def _hand_data():
    from gestures.hand_images.classes import HAND_SHAPES
    from gestures.hand_images.skin import GMMSkinModel
    from scenes.hand.dataset import make_subjects, render_dataset
    from scenes.hand.training import calibrate_images

    data = render_dataset(make_subjects(2, seed=3), 2, seed=5)
    rgb, mask = data["rgb"], data["mask"]
    skin_pixels = (rgb[mask][::7], rgb[~mask][::97])
    # keep the images whose hand a skin model of these pixels segments usably
    skin = GMMSkinModel(n_components=2, n_background_components=3).fit(*skin_pixels)
    _, _, ok = calibrate_images(skin, rgb)
    X = [rgb[i] for i in np.flatnonzero(ok)]
    y = [HAND_SHAPES[data["label"][i]] for i in np.flatnonzero(ok)]
    return X, y, {"skin_pixels": skin_pixels}, X[::3]


def _hand():
    from gestures.hand_images.cnn import CNNClassifier
    from gestures.hand_images.recogniser import HandImageRecogniser
    from gestures.hand_images.skin import GMMSkinModel

    return HandImageRecogniser(skin=GMMSkinModel(n_components=2, n_background_components=3),
                               cnn=CNNClassifier(epochs=2, test_views=()))


def _hand_save(model, path):
    model.save(path)


def _hand_load(path):
    from gestures.hand_images.recogniser import HandImageRecogniser

    return HandImageRecogniser.load(path)


def _with_nan(x):
    bad = np.asarray(x, dtype=float).copy()
    bad[len(bad) // 2, 0] = np.nan
    return bad


def _one_channel_more(x):
    x = np.asarray(x)
    return np.concatenate([x, x[..., :1]], axis=-1)


SEQUENCE_ERRORS = {"nan": (_with_nan, InvalidSampleError),
                   "channels": (_one_channel_more, FeatureCountError),
                   "short": (lambda x: np.asarray(x)[:5], SegmentTooShortError)}

def _new_recogniser_entries() -> list[Entry]:
    """The seed-002/003 and modern recognisers (tests/recogniser_entries.py): their data are
    small generated sets; each is saved and loaded through the one entry point of every
    sequence recogniser's file (gestures/recogniser_files.py), which picks the kind's module."""
    from tests.recogniser_entries import ENTRIES as NEW

    def data(make_data):
        def build():
            X, y = make_data()
            return X, y, {}, X[::2]
        return build

    def short(make):
        length = max(make()._min_length() - 1, 0)
        return lambda x: np.asarray(x)[:length]

    from gestures.recogniser_files import load_recogniser, save_recogniser

    return [Entry(name, make, data(make_data), save_recogniser, load_recogniser,
                  {"nan": SEQUENCE_ERRORS["nan"], "channels": SEQUENCE_ERRORS["channels"],
                   "short": (short(make), SegmentTooShortError)})
            for name, make, make_data in NEW]


# -- the IMU lower layer on any vectors, and on raw recordings at any rate (gestures/imu) -----
def _imu_lower():
    from gestures.imu.lower_hmm import LowerHMMClassifier
    return LowerHMMClassifier(n_symbols=6, n_states=4, n_iter=5, n_restarts=1, window=20, step=5)


def _imu_isolated():
    from gestures.imu.isolated import IsolatedImuRecogniser
    from gestures.imu.lower_hmm import LowerHMMClassifier
    # the waves as a 3-channel sensor-frame stream at 30 Hz (cut-off 5 Hz, 3-sample mean)
    return IsolatedImuRecogniser(rate_hz=30.0, frame="sensor",
                                 lower=LowerHMMClassifier(n_symbols=6, n_states=4, n_iter=5, n_restarts=1,
                                                          window=20, step=5))


def _wave_data():
    from tests.recogniser_entries import wave_data
    X, y = wave_data()
    return X, y, {}, X[::2]


def _recogniser_save(model, path):
    # both are kind imu-lower-hmm (gestures/imu/lower_files.py), through the one entry point
    from gestures.recogniser_files import save_recogniser
    save_recogniser(model, path)


def _recogniser_load(path):
    from gestures.recogniser_files import load_recogniser
    return load_recogniser(path)


_ANY_LENGTH_ERRORS = {"nan": SEQUENCE_ERRORS["nan"], "channels": SEQUENCE_ERRORS["channels"],
                      "short": (lambda x: np.asarray(x)[:0], SegmentTooShortError)}

ENTRIES = [
    Entry("glove library", _glove, _glove_data, _glove_save, _glove_load, SEQUENCE_ERRORS),
    Entry("imu lower hmm", _imu_lower, _wave_data, _recogniser_save, _recogniser_load, _ANY_LENGTH_ERRORS),
    Entry("imu isolated recordings", _imu_isolated, _wave_data, _recogniser_save, _recogniser_load, _ANY_LENGTH_ERRORS),
    Entry("imu recogniser", _imu, _imu_data, _imu_save, _imu_load, SEQUENCE_ERRORS),
    Entry("hand-image recogniser", _hand, _hand_data, _hand_save, _hand_load,
          {"nan": (_with_nan, InvalidSampleError),
           "channels": (_one_channel_more, FeatureCountError),
           "short": (lambda x: np.asarray(x)[:20, :20], SegmentTooShortError)}),
    *_new_recogniser_entries(),
]


@lru_cache(maxsize=None)
def _fitted(name: str):
    entry = next(e for e in ENTRIES if e.name == name)
    X, y, kwargs, X_test = entry.data()
    model = entry.make()
    assert model.fit(X, y, **kwargs) is model
    return entry, model, X, y, X_test


@pytest.fixture(params=[e.name for e in ENTRIES])
def fitted(request):
    return _fitted(request.param)


def test_predictions_have_one_label_per_item_from_the_labels_given(fitted):
    _, model, X, y, X_test = fitted
    pred = model.predict(X_test)
    assert pred.shape == (len(X_test),)
    assert set(y) <= set(model.classes_.tolist())
    assert {type(p) for p in pred.tolist()} <= {type(v) for v in y}     # labels come back as given
    assert set(pred.tolist()) <= set(model.classes_.tolist())
    assert 0.0 <= model.score(X, y) <= 1.0


def test_probabilities_are_rows_over_the_classes_that_sum_to_one(fitted):
    _, model, _, _, X_test = fitted
    proba = model.predict_proba(X_test)
    assert proba.shape == (len(X_test), len(model.classes_))
    assert np.all(proba >= 0.0) and np.allclose(proba.sum(axis=1), 1.0)


def test_parameters_are_constructor_arguments_and_clone_gives_an_unfitted_twin(fitted):
    entry, model, _, _, _ = fitted
    params = model.get_params()
    twin = clone(model)
    assert type(twin) is type(model) and twin.get_params().keys() == params.keys()
    assert not hasattr(twin, "classes_")
    assert type(model)(**model.get_params(deep=False)).get_params().keys() == params.keys()
    assert all(k.endswith("_") for k in vars(model) if k not in params and not k.startswith("_"))


def test_a_saved_model_loads_and_predicts_the_same(fitted, tmp_path):
    entry, model, _, _, X_test = fitted
    path = tmp_path / "model.npz"
    entry.save(model, path)
    loaded = entry.load(path)
    assert type(loaded) is type(model) and loaded.classes_.tolist() == model.classes_.tolist()
    assert np.array_equal(loaded.predict_proba(X_test), model.predict_proba(X_test))
    assert loaded.predict(X_test).tolist() == model.predict(X_test).tolist()
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ModelFileError):
        entry.load(path)


def test_a_file_of_a_newer_layout_is_refused_saying_so(fitted, tmp_path):
    from gestures.persistence import ModelFile, load_model, model_kind, save_model

    entry, model, _, _, _ = fitted
    path = tmp_path / "model.npz"
    entry.save(model, path)
    kind = model_kind(path)
    f = load_model(path, kind, range(1, 100))
    save_model(path, ModelFile(kind, f.kind_version + 1, f.meta, f.arrays, f.weights))
    with pytest.raises(ModelFileError, match="newer version of therblig"):
        entry.load(path)


@pytest.mark.parametrize("kind", ["nan", "channels", "short"])
def test_bad_input_gets_its_own_error_and_changes_nothing(fitted, kind):
    entry, model, X, y, X_test = fitted
    spoil, error = entry.bad[kind]
    before = model.predict_proba(X_test)
    bad = [X_test[0], spoil(X_test[1])] + list(X_test[2:])
    with pytest.raises(error):
        model.predict(bad)
    with pytest.raises(error):
        model.predict_proba(bad)
    with pytest.raises(error):
        model.fit([X[0], spoil(X[1])] + list(X[2:]), y, **entry.data()[2])
    assert issubclass(error, GestureError)
    np.testing.assert_array_equal(model.predict_proba(X_test), before)
