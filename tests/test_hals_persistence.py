"""Saved gesture libraries: one model file (gestures.persistence), atomic writes, damaged files
refused, the former JSON files still read."""

import os
from pathlib import Path

import numpy as np
import pytest

from gestures.errors import FeatureSetMismatchError, LibraryFormatError, ModelFileError
from gestures.hals import EnergySegmenter, GestureLibrary, SarsaWeight, load_library, save_library
from gestures.persistence import ModelFile, load_model, save_model
from tests.hals_synthetic import RELEVANCE, dataset

LEGACY = Path(__file__).with_name("data") / "legacy_library_v1.json"


@pytest.fixture(scope="module")
def trained():
    X, y = dataset(0, 8)
    lib = GestureLibrary(relevance=RELEVANCE, feature_names=["a", "b", "c"]).fit(X, y)
    seg = EnergySegmenter(rate_hz=50).fit(np.random.default_rng(0).normal(0, 0.05, (200, 3)))
    pol = SarsaWeight(random_state=0)
    pol.q_[2, 3] = 0.7
    pol.decisions_ = 12
    return lib, seg, pol


def test_round_trip_gives_identical_recognitions(tmp_path, trained):
    lib, seg, pol = trained
    path = tmp_path / "surgeon.npz"
    save_library(path, lib, seg, pol)
    assert load_model(path, "gesture-library", (1,)).meta["classes"] == ["lift", "pinch", "wave"]
    lib2, seg2, pol2 = load_library(path, expected_features=["a", "b", "c"])
    X, _ = dataset(42, 4)
    assert np.array_equal(lib.score_samples(X), lib2.score_samples(X))
    assert np.array_equal(seg.thresholds_, seg2.thresholds_) and seg2.rate_hz == 50
    assert np.array_equal(pol.q_, pol2.q_) and pol2.decisions_ == 12
    assert list(lib2.feature_names_in_) == ["a", "b", "c"]
    assert np.array_equal(lib.feature_medians_, lib2.feature_medians_)


def test_a_file_without_training_medians_loads_and_a_malformed_one_is_refused(tmp_path, trained):
    lib, seg, pol = trained
    save_library(tmp_path / "lib.npz", lib, seg, pol)
    f = load_model(tmp_path / "lib.npz", "gesture-library", (1,))
    medians = f.arrays.pop("feature_medians")
    save_model(tmp_path / "older.npz", f)
    older, _, _ = load_library(tmp_path / "older.npz")
    assert older.feature_medians_ is None
    f.arrays["feature_medians"] = medians[:, :2]
    save_model(tmp_path / "bad.npz", f)
    with pytest.raises(LibraryFormatError, match="feature medians"):
        load_library(tmp_path / "bad.npz")


def test_integer_labels_come_back_as_integers(tmp_path):
    X, y = dataset(0, 6)
    names = sorted(set(y))
    lib = GestureLibrary(relevance=RELEVANCE).fit(X, [names.index(v) for v in y])
    save_library(tmp_path / "ints.npz", lib)
    loaded, _, _ = load_library(tmp_path / "ints.npz")
    assert loaded.classes_.tolist() == [0, 1, 2] and loaded.predict(X[:3]).tolist() == lib.predict(X[:3]).tolist()


def test_a_library_of_the_former_json_format_loads_as_it_was_trained(trained):
    lib, _, _ = trained          # the same training as the one that wrote the legacy file
    old, seg, pol = load_library(LEGACY, expected_features=["a", "b", "c"])
    X, _ = dataset(42, 4)
    assert np.array_equal(old.score_samples(X), lib.score_samples(X))
    assert seg.rate_hz == 50 and pol.decisions_ == 12 and pol.q_[2, 3] == 0.7


def test_the_sarsa_reward_reading_is_saved(tmp_path, trained):
    lib, seg, _ = trained
    path = tmp_path / "surgeon.npz"
    save_library(path, lib, seg, SarsaWeight(per_gesture=False))
    assert load_library(path)[2].per_gesture is False
    save_library(path, lib, seg, SarsaWeight())
    assert load_library(path)[2].per_gesture is True


def test_a_policy_setting_the_policy_refuses_is_a_damaged_file(tmp_path, trained):
    lib, seg, _ = trained
    policy = SarsaWeight()
    policy.reward = "applause"            # what a damaged or hand-edited file could hold
    path = tmp_path / "surgeon.npz"
    save_library(path, lib, seg, policy)
    with pytest.raises(LibraryFormatError, match="SARSA policy: reward must be one of"):
        load_library(path)


def test_interrupted_save_keeps_the_previous_file(tmp_path, trained, monkeypatch):
    lib, _, _ = trained
    path = tmp_path / "surgeon.npz"
    save_library(path, lib)
    before = path.read_bytes()

    def crash(*args, **kwargs):
        raise OSError("power cut")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError):
        save_library(path, lib)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["surgeon.npz"]   # no temp file left


@pytest.mark.parametrize("damage", ["truncate", "garbage", "foreign", "tamper", "shape", "missing",
                                    "legacy-truncated"])
def test_damaged_files_are_refused(tmp_path, trained, damage):
    lib, _, _ = trained
    path = tmp_path / "surgeon.npz"
    save_library(path, lib)
    raw = path.read_bytes()
    if damage == "truncate":
        path.write_bytes(raw[: len(raw) // 2])
    elif damage == "garbage":
        path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff")
    elif damage == "foreign":
        save_model(path, ModelFile("imu-recogniser", 1, {}, {"x": np.zeros(3)}))
    elif damage == "tamper":
        with np.load(path) as z:
            entries = {k: z[k] for k in z.files}
        entries["array.hmm0_transmat"] = entries["array.hmm0_transmat"] * 1.0
        entries["array.hmm0_transmat"][0, 0] = 0.5
        np.savez(path, **entries)
    elif damage in ("shape", "missing"):
        # consistent checksums, inconsistent content: the structural checks must catch it
        f = load_model(path, "gesture-library", (1,))
        if damage == "shape":
            f.arrays["hmm0_emissionprob"] = np.ones((1, 1))
        else:
            del f.meta["discretisers"]
        save_model(path, f)
    else:
        text = LEGACY.read_text()
        path.write_text(text[: len(text) // 2])
    with pytest.raises(LibraryFormatError):
        load_library(path)
    assert issubclass(LibraryFormatError, ModelFileError)


def test_missing_file_and_other_feature_set(tmp_path, trained):
    lib, _, _ = trained
    with pytest.raises(LibraryFormatError):
        load_library(tmp_path / "nope.npz")
    path = tmp_path / "surgeon.npz"
    save_library(path, lib)
    with pytest.raises(FeatureSetMismatchError):
        load_library(path, expected_features=["l1", "l2", "l3"])


# -- defect 10 of issue 14: every field of a library is checked, one clear error each ---------
def _legacy_with(tmp_path, edit):
    """The legacy library file with ``edit(payload)`` applied and its checksum redone (a
    consistent file whose content is wrong: anyone can recompute a SHA-256)."""
    import hashlib
    import json

    doc = json.loads(LEGACY.read_text())
    edit(doc["payload"])
    canonical = json.dumps(doc["payload"], sort_keys=True, separators=(",", ":"), allow_nan=False)
    doc["sha256"] = hashlib.sha256(canonical.encode()).hexdigest()
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("edit, words", [
    (lambda p: p["params"].update(n_states="five"), "params.n_states must be a whole number"),
    (lambda p: p["params"].update(hysteresis="abc"), "params.hysteresis must be a finite number"),
    (lambda p: p["discretisers"][0].update(hysteresis="abc"), "hysteresis must be a finite number"),
    (lambda p: p["segmenter"]["params"].update(rate_hz=-50), "segmenter.rate_hz must be > 0"),
    (lambda p: p["policy"].update(alpha="0.3"), "policy.alpha must be a finite number"),
    (lambda p: p["policy"].update(weights=[0.2, True]), r"policy.weights\[1\] must be a finite number"),
    (lambda p: p["params"].update(similarity=7), "params.similarity must be a string"),
], ids=["n_states", "hysteresis", "disc-hysteresis", "rate_hz", "alpha", "weights", "similarity"])
def test_a_field_of_the_wrong_type_or_range_is_refused_with_one_line(tmp_path, edit, words):
    path = _legacy_with(tmp_path, edit)
    with pytest.raises(LibraryFormatError, match=words) as info:
        load_library(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_the_same_checks_guard_the_model_file_format(tmp_path, trained):
    lib, seg, pol = trained
    save_library(tmp_path / "lib.npz", lib, seg, pol)
    f = load_model(tmp_path / "lib.npz", "gesture-library", (1,))
    f.meta["segmenter"]["rate_hz"] = -50
    save_model(tmp_path / "neg.npz", f)
    with pytest.raises(LibraryFormatError, match="segmenter.rate_hz must be > 0"):
        load_library(tmp_path / "neg.npz")


def test_a_folder_a_fifo_and_deep_json_are_refused_with_one_line(tmp_path):
    (tmp_path / "folder.npz").mkdir()
    with pytest.raises(LibraryFormatError, match="is a folder"):
        load_library(tmp_path / "folder.npz")
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(LibraryFormatError, match="not a regular file"):
        load_library(tmp_path / "fifo")   # refused without opening it: reading would block
    (tmp_path / "deep.json").write_text("{" + '"a":[' * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(LibraryFormatError, match=r"nested too deeply \(100001 levels"):
        load_library(tmp_path / "deep.json")
    (tmp_path / "nan.json").write_text('{"format": "therblig-gesture-library", "version": NaN}')
    with pytest.raises(LibraryFormatError, match="NaN"):
        load_library(tmp_path / "nan.json")
