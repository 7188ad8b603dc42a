"""Leap recogniser files: damaged or foreign files are refused with one specific error."""

import io
import json

import numpy as np
import pytest

from gestures.leap import ANBCRecogniser, SVMPostureRecogniser
from gestures.leap.persistence import LeapModelFileError, load_recogniser, save_recogniser
from tests.recogniser_entries import posture_data


def _anbc():
    X, y = posture_data()
    return ANBCRecogniser().fit(X, y), X


def test_an_array_changed_after_saving_is_refused_by_its_checksum(tmp_path):
    model, X = _anbc()
    path = save_recogniser(model, tmp_path / "anbc.npz")
    with np.load(path) as z:
        entries = {k: z[k] for k in z.files}
    entries["array.mu"] = entries["array.mu"] + 1e-9
    buf = io.BytesIO()
    np.savez(buf, **entries)
    path.write_bytes(buf.getvalue())
    with pytest.raises(LeapModelFileError, match="SHA-256"):
        load_recogniser(path)


def test_another_kind_of_model_file_and_unsaved_recognisers_are_refused(tmp_path):
    from gestures.persistence import ModelFile, save_model

    other = save_model(tmp_path / "other.npz", ModelFile("imu-recogniser", 1, {}, {}))
    with pytest.raises(LeapModelFileError, match="not a 'leap-recogniser'"):
        load_recogniser(other)
    from gestures.discrete_hmm import DiscreteHMMRecogniser

    X, y = posture_data()
    with pytest.raises(LeapModelFileError, match="no Leap model file for DiscreteHMMRecogniser"):
        save_recogniser(DiscreteHMMRecogniser(n_states=2, n_symbols=4, n_iter=2).fit(X, y), tmp_path / "hmm.npz")
    assert not (tmp_path / "hmm.npz").exists()


def test_the_posture_svm_loads_as_an_svc_that_answers_bit_for_bit(tmp_path):
    X, y = posture_data()
    model = SVMPostureRecogniser().fit(X, y)
    loaded = load_recogniser(save_recogniser(model, tmp_path / "svm.npz"))
    pooled = model._pooled(X)
    np.testing.assert_array_equal(loaded.model_.decision_function(pooled), model.model_.decision_function(pooled))
    assert type(loaded.model_.steps[1][1]).__name__ == "SVC"


def test_labels_come_back_as_given(tmp_path):
    X, y = posture_data()
    ints = [{"1": 1, "5": 5, "fist": 0}[v] for v in y]
    model = ANBCRecogniser().fit(X, ints)
    loaded = load_recogniser(save_recogniser(model, tmp_path / "anbc.npz"))
    assert loaded.predict(X).tolist() == model.predict(X).tolist()
    assert {type(v) for v in loaded.predict(X).tolist()} == {int}
    manifest = json.loads(np.load(tmp_path / "anbc.npz")["manifest"].tobytes())
    assert manifest["kind"] == "leap-recogniser" and manifest["meta"]["class"] == "ANBCRecogniser"
