"""Model files of the sequence recognisers (gestures/recogniser_files.py and each kind's module):
a consistent file (checksums and seal redone) with one wrong field is refused with the kind's
error naming that field; what cannot be stored is refused at saving.  The round trip of every
recogniser is pinned down by tests/test_recogniser_contract.py."""

from __future__ import annotations

import importlib.util
from functools import lru_cache

import numpy as np
import pytest

from gestures.persistence import ModelFile, load_model, model_kind, save_model
from gestures.recogniser_files import RecogniserFileError, load_recogniser, save_recogniser
from tests.recogniser_entries import wave_data

needs_aeon = pytest.mark.skipif(importlib.util.find_spec("aeon") is None, reason="needs aeon (the bench extra)")


@lru_cache(maxsize=None)
def _fitted(name):
    from gestures.discrete_hmm import DiscreteHMMRecogniser
    from gestures.leap import NDDTWRecogniser, SVMPostureRecogniser
    from gestures.skeleton import LabanHMMRecogniser
    from gestures.skeleton.features import N_FEATURES

    X, y = wave_data()
    if name in ("lower", "isolated"):    # as in the contract suite: 3 channels at 30 Hz
        from gestures.imu.isolated import IsolatedImuRecogniser
        from gestures.imu.lower_hmm import LowerHMMClassifier

        lower = LowerHMMClassifier(n_symbols=6, n_states=4, n_iter=5, n_restarts=1, window=20, step=5)
        if name == "lower":
            return lower.fit(X, y)
        return IsolatedImuRecogniser(rate_hz=30.0, frame="sensor", lower=lower).fit(X, y)
    if name == "svm":
        return SVMPostureRecogniser().fit(X, y)
    if name == "nd-dtw":
        return NDDTWRecogniser(templates="medoid").fit(X, y)
    if name == "hmm":
        return DiscreteHMMRecogniser(n_states=4, n_symbols=6, n_iter=3).fit(X, y)
    if name == "laban":   # fitted after the features: Laban-shaped waves are enough for the file
        F = [np.tile(x, (1, N_FEATURES // 3 + 1))[:, :N_FEATURES] for x in X]
        return LabanHMMRecogniser(T=20, n_symbols=6, n_states=4, n_iter=3).fit_features(F, y)
    from gestures.modern import MiniRocketRecogniser
    return MiniRocketRecogniser(n_kernels=84).fit(X, y)


def _saved(name, tmp_path):
    path = tmp_path / f"{name}.npz"
    save_recogniser(_fitted(name), path)
    return path


def _edited(path, meta=None, arrays=None, drop=()):
    """The file at ``path`` rewritten, consistent (checksums and seal redone), with edits."""
    kind = model_kind(path)
    f = load_model(path, kind, (1, 2))
    new_meta = dict(f.meta, **(meta or {}))
    new_arrays = {k: v for k, v in dict(f.arrays, **(arrays or {})).items() if k not in drop}
    out = path.with_name("edited.npz")
    save_model(out, ModelFile(kind, f.kind_version, new_meta, new_arrays, f.weights))
    return out


def _refused(path, match):
    with pytest.raises(RecogniserFileError, match=match) as info:
        load_recogniser(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_the_svm_file_refuses_support_counts_that_do_not_add_up(tmp_path):
    path = _saved("svm", tmp_path)
    n_support = load_model(path, "leap-recogniser", (1,)).arrays["n_support"].copy()
    n_support[0] += 1
    _refused(_edited(path, arrays={"n_support": n_support}), "'n_support' sums to")


def test_the_svm_file_refuses_support_vectors_of_another_dtype(tmp_path):
    path = _saved("svm", tmp_path)
    sv = load_model(path, "leap-recogniser", (1,)).arrays["support_vectors"]
    _refused(_edited(path, arrays={"support_vectors": sv.astype(np.float32)}), "'support_vectors' has dtype float32")


def test_an_svm_whose_rebuilt_decisions_differ_from_the_saved_ones_is_refused(tmp_path):
    path = _saved("svm", tmp_path)
    gamma = load_model(path, "leap-recogniser", (1,)).arrays["gamma"]
    _refused(_edited(path, arrays={"gamma": np.float64(gamma * 1.01)}), "rebuilt SVC does not answer as the saved one")


def test_a_template_label_beyond_the_classes_is_refused(tmp_path):
    path = _saved("nd-dtw", tmp_path)
    _refused(_edited(path, arrays={"template_labels": np.array([0, 1, 3])}), "'template_labels' must be <= 2")


def test_a_left_right_hmm_that_leaves_its_band_is_refused(tmp_path):
    path = _saved("hmm", tmp_path)
    A = load_model(path, "discrete-hmm", (1,)).arrays["transmat"].copy()
    A[0, 2, 0], A[0, 2, 2] = 0.25, A[0, 2, 2] - 0.25     # state 2 of class 0 goes back to state 0
    _refused(_edited(path, arrays={"transmat": A}), "'transmat' leaves the left-right band")


def test_emission_rows_that_are_not_probabilities_are_refused(tmp_path):
    path = _saved("hmm", tmp_path)
    B = load_model(path, "discrete-hmm", (1,)).arrays["emissionprob"] * 1.5
    _refused(_edited(path, arrays={"emissionprob": B}), "emissionprob")


def test_a_codebook_of_another_size_than_the_alphabet_is_refused(tmp_path):
    path = _saved("hmm", tmp_path)
    centres = load_model(path, "discrete-hmm", (1,)).arrays["centres"]
    _refused(_edited(path, arrays={"centres": centres[:-1]}), r"'centres' has shape \(5, 3\), expected \(6, 3\)")


def test_a_setting_of_the_wrong_type_or_unknown_is_named(tmp_path):
    path = _saved("hmm", tmp_path)
    params = load_model(path, "discrete-hmm", (1,)).meta["params"]
    _refused(_edited(path, meta={"params": dict(params, n_states="five")}),
             "meta.params.n_states must be a whole number, got 'five'")
    _refused(_edited(path, meta={"params": dict(params, window=3)}), "unknown: window")


def test_a_label_given_twice_is_refused(tmp_path):
    path = _saved("hmm", tmp_path)
    _refused(_edited(path, meta={"classes": ["fast", "mid", "fast"]}), "holds a label twice")


def test_a_laban_file_whose_hmm_is_not_the_one_its_parameters_make_is_refused(tmp_path):
    path = _saved("laban", tmp_path)
    params = load_model(path, "laban-hmm", (1,)).meta["params"]
    _refused(_edited(path, meta={"params": dict(params, T=21)}), "meta.hmm.params are not those")
    _refused(_edited(path, meta={"n_channels": 56}), "meta.n_channels must be >= 57")


def test_a_missing_array_is_named(tmp_path):
    _refused(_edited(_saved("laban", tmp_path), drop=("hmm.centres",)), "array 'hmm.centres' is missing")


@needs_aeon
def test_a_minirocket_channel_index_beyond_the_channels_is_refused_before_the_transform_runs(tmp_path):
    path = _saved("minirocket", tmp_path)
    idx = load_model(path, "minirocket", (2,)).arrays["channel_indices"].copy()
    idx[0] = 3
    _refused(_edited(path, arrays={"channel_indices": idx}), "'channel_indices' must be <= 2")


@needs_aeon
def test_a_minirocket_dilation_too_wide_for_the_length_is_refused(tmp_path):
    path = _saved("minirocket", tmp_path)
    d = load_model(path, "minirocket", (2,)).arrays["dilations"].copy()
    d[-1] = 1000
    _refused(_edited(path, arrays={"dilations": d}), "'dilations' must be <=")


@needs_aeon
def test_a_minirocket_whose_transform_answers_otherwise_is_refused(tmp_path):
    path = _saved("minirocket", tmp_path)
    biases = load_model(path, "minirocket", (2,)).arrays["biases"]
    _refused(_edited(path, arrays={"biases": biases + np.float32(5.0)}), "rebuilt MiniRocket transform does not answer")


def test_a_model_file_of_another_kind_is_not_taken_for_a_recogniser(tmp_path):
    from gestures.imu.pretrained import PRETRAINED_PATH

    _refused(PRETRAINED_PATH, "'imu-recogniser' model, not a sequence recogniser")


def test_what_a_file_cannot_hold_is_refused_when_saving_and_nothing_is_written(tmp_path):
    from gestures.leap import NDDTWRecogniser

    X, y = wave_data()
    model = NDDTWRecogniser().fit(X, [(label,) for label in y])
    with pytest.raises(RecogniserFileError, match="cannot save label"):
        save_recogniser(model, tmp_path / "m.npz")
    with pytest.raises(RecogniserFileError, match="no model file for dict"):
        save_recogniser({}, tmp_path / "m.npz")
    from gestures.leap import KNNPostureRecogniser

    with pytest.raises(RecogniserFileError, match="parameter n_neighbors must be a whole number, got 3.0"):
        save_recogniser(KNNPostureRecogniser(n_neighbors=3.0).fit(X, y), tmp_path / "m.npz")  # loading would refuse it
    assert not (tmp_path / "m.npz").exists()


def test_a_recogniser_with_no_fixed_seed_saves_and_loads(tmp_path):
    from gestures.discrete_hmm import DiscreteHMMRecogniser

    X, y = wave_data()
    model = DiscreteHMMRecogniser(n_states=3, n_symbols=4, n_iter=2, random_state=None).fit(X, y)
    loaded = load_recogniser(save_recogniser(model, tmp_path / "m.npz"))
    assert loaded.random_state is None and np.array_equal(loaded.predict_proba(X), model.predict_proba(X))


# -- the IMU lower layer (kind imu-lower-hmm, gestures/imu/lower_files.py) ------------------------
def test_lower_hmm_transition_rows_that_are_not_probabilities_are_refused(tmp_path):
    path = _saved("lower", tmp_path)
    A = load_model(path, "imu-lower-hmm", (1,)).arrays["transmat"].copy()
    A[1, 0] *= 0.5
    _refused(_edited(path, arrays={"transmat": A}), "transmat")


def test_lower_hmm_scales_must_be_positive_and_centroids_one_per_symbol(tmp_path):
    path = _saved("lower", tmp_path)
    f = load_model(path, "imu-lower-hmm", (1,))
    scale = f.arrays["scale"].copy()
    scale[0] = 0.0
    _refused(_edited(path, arrays={"scale": scale}), "array 'scale' must be > 0")
    _refused(_edited(path, arrays={"centroids": f.arrays["centroids"][:-1]}),
             r"'centroids' has shape \(5, 3\), expected \(6, 3\)")
    _refused(_edited(path, meta={"params": dict(f.meta["params"], n_states=4.0)}),
             "meta.params.n_states must be a whole number")


def test_an_isolated_file_whose_preprocessing_cannot_run_is_refused(tmp_path):
    path = _saved("isolated", tmp_path)
    params = load_model(path, "imu-lower-hmm", (1,)).meta["params"]
    _refused(_edited(path, meta={"params": dict(params, cutoff_hz=15.0)}), "Nyquist")
    _refused(_edited(path, meta={"params": dict(params, frame="gravity"), "n_channels": 4}), "not a multiple of 3")
    _refused(_edited(path, meta={"params": dict(params, mean_window_s=1e5)}), "mean_window_s 100000.0 s is 3000000 samples")


def test_an_isolated_file_whose_lower_layer_does_not_fit_its_preprocessing_is_refused(tmp_path):
    path = _saved("isolated", tmp_path)
    meta = load_model(path, "imu-lower-hmm", (1,)).meta
    _refused(_edited(path, meta={"lower": dict(meta["lower"], n_channels=9)}),
             "meta.lower.n_channels is 9, but the preprocessing makes 6-wide vectors")
    _refused(_edited(path, meta={"params": dict(meta["params"], lower={"n_states": 4})}),
             "meta.params.lower does not match LowerHMMClassifier's parameters")


def test_lower_hmm_labels_come_back_as_given_and_unstorable_ones_are_refused_at_saving(tmp_path):
    from gestures.imu.lower_hmm import LowerHMMClassifier

    X, y = wave_data()
    numbers = {"slow": 1, "mid": 2, "fast": 3}
    model = LowerHMMClassifier(n_symbols=4, n_states=3, n_iter=2, n_restarts=1, window=20, step=5)
    model.fit(X, [numbers[v] for v in y])
    loaded = load_recogniser(save_recogniser(model, tmp_path / "numbers.npz"))
    assert loaded.classes_.tolist() == [1, 2, 3] and {type(p) for p in loaded.predict(X).tolist()} == {int}
    model.fit(X, [(v,) for v in y])
    with pytest.raises(RecogniserFileError, match="cannot save label"):
        save_recogniser(model, tmp_path / "tuples.npz")
    assert not (tmp_path / "tuples.npz").exists()


def test_a_lower_hmm_that_its_loader_would_refuse_is_not_written(tmp_path):
    from sklearn.base import clone

    model = clone(_fitted("lower")).fit(*wave_data())
    model.emissionprob_ = model.emissionprob_ * 2.0      # rows that are no longer probabilities
    with pytest.raises(RecogniserFileError, match="would not load.*emissionprob"):
        save_recogniser(model, tmp_path / "m.npz")
    assert not (tmp_path / "m.npz").exists()


@needs_aeon
def test_a_minirocket_file_keeps_the_learned_length_policy_and_predicts_as_saved(tmp_path):
    from gestures.modern import MiniRocketRecogniser

    X, y = wave_data()
    model = MiniRocketRecogniser(n_kernels=84, length_policy="pad").fit(X, y)
    save_recogniser(model, tmp_path / "pad.npz")
    loaded = load_recogniser(tmp_path / "pad.npz")
    assert loaded.length_policy_ == "pad" and loaded.length_policy == "pad"
    np.testing.assert_array_equal(loaded.predict_proba(X), model.predict_proba(X))


@needs_aeon
def test_a_minirocket_file_of_layout_1_still_loads_as_a_resampling_recogniser(tmp_path):
    from gestures.modern import MiniRocketRecogniser

    X, y = wave_data()
    model = MiniRocketRecogniser(n_kernels=84, length_policy="resample").fit(X, y)
    save_recogniser(model, tmp_path / "new.npz")
    f = load_model(tmp_path / "new.npz", "minirocket", (2,))
    params = {k: v for k, v in f.meta["params"].items() if k not in ("length_policy", "cv")}
    meta = {k: v for k, v in f.meta.items() if not k.startswith("length_policy")}
    save_model(tmp_path / "old.npz", ModelFile("minirocket", 1, dict(meta, params=params), f.arrays))
    old = load_recogniser(tmp_path / "old.npz")
    assert (old.length_policy, old.length_policy_) == ("resample", "resample")
    np.testing.assert_array_equal(old.predict(X), model.predict(X))


@needs_aeon
def test_a_minirocket_file_whose_policy_contradicts_its_parameters_is_refused(tmp_path):
    from gestures.modern import MiniRocketRecogniser

    X, y = wave_data()
    save_recogniser(MiniRocketRecogniser(n_kernels=84, length_policy="pad").fit(X, y), tmp_path / "pad.npz")
    _refused(_edited(tmp_path / "pad.npz", meta={"length_policy": "resample"}), "is not the policy the parameters set")
    _refused(_edited(tmp_path / "pad.npz", meta={"length_policy": "stretch"}), "length_policy")
