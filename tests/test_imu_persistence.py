import os

import numpy as np
import pytest

from gestures.errors import ImuModelFileError, ModelFileError
from gestures.imu.persistence import load_recogniser, save_recogniser
from gestures.imu.streaming import StreamingRecogniser
from tests.imu_helpers import session, small_model


def test_a_saved_recogniser_loads_and_recognises_the_same(tmp_path):
    model = small_model()
    path = save_recogniser(model, tmp_path / "imu")
    assert path.name == "imu.npz"
    assert sorted(os.listdir(tmp_path)) == ["imu.npz"]  # one file, no temporary files left
    loaded = load_recogniser(path)
    assert loaded.frame == model.frame == "gravity"
    s = session(1, 4)
    a = StreamingRecogniser(model).run(s.timestamps[:4000], s.samples[:4000])
    b = StreamingRecogniser(loaded).run(s.timestamps[:4000], s.samples[:4000])
    assert [e.label for e in a] == [e.label for e in b] and len(a) > 2
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.details["posterior"], y.details["posterior"])


def _rewrite(src, dst, meta_changes=None, **arrays):
    """A copy of a model file with some arrays or metadata replaced and the checksums redone
    (a consistent file whose content is wrong, not a damaged one)."""
    from gestures.persistence import ModelFile, load_model, save_model

    f = load_model(src, "imu-recogniser", (1,))
    f.arrays.update(arrays)
    f.meta.update(meta_changes or {})
    save_model(dst, ModelFile(f.kind, f.kind_version, f.meta, f.arrays, f.weights))


def test_a_damaged_network_is_detected(tmp_path):
    path = save_recogniser(small_model(), tmp_path / "imu.npz")
    with np.load(path) as z:
        entries = {k: z[k] for k in z.files}
    state = entries["weights.spotter"].copy()
    state[len(state) // 2] ^= 0xFF
    entries["weights.spotter"] = state
    np.savez(tmp_path / "bad.npz", **entries)
    with pytest.raises(ImuModelFileError, match="SHA-256"):
        load_recogniser(tmp_path / "bad.npz")


def test_a_recogniser_of_isolated_recordings_saves_too(tmp_path):
    from gestures.imu.recogniser import ImuRecogniser

    model = small_model()
    lower_only = ImuRecogniser()
    lower_only.spotter_, lower_only.lower_, lower_only.upper_, lower_only.info_ = None, model.lower_, None, {}
    lower_only.classes_, lower_only.n_channels_ = model.classes_, 6
    loaded = load_recogniser(save_recogniser(lower_only, tmp_path / "lower.npz"))
    assert loaded.spotter_ is None and loaded.upper_ is None
    np.testing.assert_array_equal(loaded.lower_.emissionprob_, model.lower_.emissionprob_)


def test_inconsistent_and_foreign_files_are_refused(tmp_path):
    path = save_recogniser(small_model(), tmp_path / "imu.npz")
    _rewrite(path, tmp_path / "frame.npz", {"frame": "world"})
    with pytest.raises(ImuModelFileError, match="frame"):
        load_recogniser(tmp_path / "frame.npz")
    # a network made for other spotting inputs (the 22 of format 2) would fail mid-stream
    with np.load(path) as z:
        spot_mean = z["array.spot_mean"]
    _rewrite(path, tmp_path / "inputs.npz", spot_mean=spot_mean[:22])
    with pytest.raises(ImuModelFileError, match="spot_mean has shape"):
        load_recogniser(tmp_path / "inputs.npz")
    (tmp_path / "junk.npz").write_bytes(b"junk")
    with pytest.raises(ImuModelFileError, match="not a readable"):
        load_recogniser(tmp_path / "junk.npz")
    with pytest.raises(ImuModelFileError, match="no IMU recogniser"):
        load_recogniser(tmp_path / "missing.npz")
    assert issubclass(ImuModelFileError, ModelFileError)


def test_the_shipped_model_is_in_the_current_format():
    from gestures.imu.pretrained import PRETRAINED_PATH, load_pretrained

    model = load_pretrained()
    assert PRETRAINED_PATH.name == "recogniser.npz" and model.upper_ is not None and model.spotter_ is not None


# -- defect 2 of issue 14: every array of the model is checked, not only the network's -----
def _shipped_copy(tmp_path, name, meta_changes=None, weights=None, **arrays):
    """The shipped model re-saved with some content replaced and the checksums redone."""
    from gestures.imu.pretrained import PRETRAINED_PATH
    from gestures.persistence import ModelFile, load_model, save_model

    f = load_model(PRETRAINED_PATH, "imu-recogniser", (1,))
    f.arrays.update(arrays)
    for key, value in (meta_changes or {}).items():
        section, _, field = key.partition(".")
        if field:
            f.meta[section][field] = value
        else:
            f.meta[section] = value
    if weights is not None:
        f.weights["spotter"] = weights(f.weights["spotter"])
    return save_model(tmp_path / name, ModelFile(f.kind, f.kind_version, f.meta, f.arrays, f.weights))


def _shipped_array(name):
    from gestures.imu.pretrained import PRETRAINED_PATH

    with np.load(PRETRAINED_PATH) as z:
        return z["array." + name].copy()


def _with_nan(a):
    a = a.astype(float)
    a.flat[a.size // 2] = np.nan
    return a


def _row_off(a):
    a = a.copy()
    a.flat[0] += 0.3   # the first row of probabilities no longer sums to 1
    return a


MODEL_ARRAYS = ("lower_centroids", "lower_emission", "lower_mean", "lower_scale", "lower_startprob",
                "lower_transmat", "spot_mean", "spot_scale", "upper_emission", "upper_startprob", "upper_transmat")
STOCHASTIC = ("lower_emission", "lower_startprob", "lower_transmat", "upper_emission", "upper_startprob",
              "upper_transmat")


@pytest.mark.parametrize("name", MODEL_ARRAYS)
def test_a_nan_in_any_array_of_the_model_is_refused(tmp_path, name):
    path = _shipped_copy(tmp_path, "nan.npz", **{name: _with_nan(_shipped_array(name))})
    with pytest.raises(ImuModelFileError, match=f"{name}.*NaN"):
        load_recogniser(path)


@pytest.mark.parametrize("name", MODEL_ARRAYS)
def test_a_wrongly_shaped_array_is_refused(tmp_path, name):
    path = _shipped_copy(tmp_path, "shape.npz", **{name: _shipped_array(name).reshape(-1)[1:]})
    with pytest.raises(ImuModelFileError, match=f"{name}.*(shape|inputs)"):
        load_recogniser(path)


@pytest.mark.parametrize("name", STOCHASTIC)
def test_probabilities_whose_rows_do_not_sum_to_one_are_refused(tmp_path, name):
    path = _shipped_copy(tmp_path, "rows.npz", **{name: _row_off(_shipped_array(name))})
    with pytest.raises(ImuModelFileError, match=f"{name}.*(sum to 1|<= 1)"):
        load_recogniser(path)


@pytest.mark.parametrize("name", ("lower_scale", "spot_scale"))
def test_a_scaler_that_is_not_positive_is_refused(tmp_path, name):
    a = _shipped_array(name)
    a[0] = -a[0]
    with pytest.raises(ImuModelFileError, match=f"{name} must be > 0"):
        load_recogniser(_shipped_copy(tmp_path, "scale.npz", **{name: a}))


def test_nan_weights_of_the_spotting_network_are_refused(tmp_path):
    def poison(state):
        state = dict(state)
        w = state["hidden.weight"].clone()
        w[0, 0] = float("nan")
        state["hidden.weight"] = w
        return state

    with pytest.raises(ImuModelFileError, match="hidden.weight.*NaN"):
        load_recogniser(_shipped_copy(tmp_path, "net.npz", weights=poison))


@pytest.mark.parametrize("key, value, words", [
    ("rate_hz", -150.0, "rate_hz must be >= 10"),
    ("rate_hz", "150", "rate_hz must be a finite number"),
    ("counters.min_length", "five", "counters.min_length must be a whole number"),
    ("lower.n_states", 2.5, "lower.n_states must be a whole number"),
    ("upper.mix", 1.5, "upper.mix must be <= 1"),
    ("upper.evidence", "guess", "upper.evidence must be one of"),
    ("commands", ["forward", "forward"], "distinct names"),
])
def test_settings_of_the_wrong_type_or_range_are_refused(tmp_path, key, value, words):
    with pytest.raises(ImuModelFileError, match=words):
        load_recogniser(_shipped_copy(tmp_path, "meta.npz", {key: value}))


def test_the_shipped_model_passes_every_check():
    from gestures.imu.pretrained import PRETRAINED_PATH

    assert load_recogniser(PRETRAINED_PATH).lower_.emissionprob_.shape == _shipped_array("lower_emission").shape
