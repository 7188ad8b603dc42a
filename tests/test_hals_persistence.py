"""Saved gesture libraries: versioned JSON, atomic writes, corrupt files refused."""

import json
import os

import numpy as np
import pytest

from gestures.errors import FeatureSetMismatchError, LibraryFormatError
from gestures.hals import EnergySegmenter, GestureLibrary, SarsaWeight, load_library, save_library
from tests.hals_synthetic import RELEVANCE, dataset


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
    path = tmp_path / "surgeon.json"
    save_library(path, lib, seg, pol)
    doc = json.loads(path.read_text())
    assert doc["format"] == "therblig-gesture-library" and doc["version"] == 1
    lib2, seg2, pol2 = load_library(path, expected_features=["a", "b", "c"])
    X, _ = dataset(42, 4)
    assert np.array_equal(lib.score_samples(X), lib2.score_samples(X))
    assert np.array_equal(seg.thresholds_, seg2.thresholds_) and seg2.rate_hz == 50
    assert np.array_equal(pol.q_, pol2.q_) and pol2.decisions_ == 12
    assert list(lib2.feature_names_in_) == ["a", "b", "c"]


def test_the_sarsa_reward_reading_is_saved(tmp_path, trained):
    lib, seg, _ = trained
    path = tmp_path / "surgeon.json"
    save_library(path, lib, seg, SarsaWeight(per_gesture=False))
    assert load_library(path)[2].per_gesture is False
    save_library(path, lib, seg, SarsaWeight())
    assert load_library(path)[2].per_gesture is True


def test_a_file_written_before_the_newer_parameters_loads_as_trained(tmp_path, trained):
    import hashlib
    from gestures.hals.persistence import _canonical
    lib, seg, pol = trained
    path = tmp_path / "surgeon.json"
    save_library(path, lib, seg, pol)
    doc = json.loads(path.read_text())
    for key in ("similarity", "neighbour_weight"):
        del doc["payload"]["params"][key]
    doc["sha256"] = hashlib.sha256(_canonical(doc["payload"])).hexdigest()
    path.write_text(json.dumps(doc))
    old, _, _ = load_library(path)
    assert old.similarity == "gesture" and old.neighbour_weight == 0.0
    assert lib.similarity == "library" and lib.neighbour_weight == 0.2


def test_interrupted_save_keeps_the_previous_file(tmp_path, trained, monkeypatch):
    lib, _, _ = trained
    path = tmp_path / "surgeon.json"
    save_library(path, lib)
    before = path.read_bytes()

    def crash(*args, **kwargs):
        raise OSError("power cut")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError):
        save_library(path, lib)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["surgeon.json"]   # no temp file left


@pytest.mark.parametrize("damage", ["truncate", "garbage", "foreign", "version", "tamper",
                                    "shape", "missing"])
def test_damaged_files_are_refused(tmp_path, trained, damage):
    lib, _, _ = trained
    path = tmp_path / "surgeon.json"
    save_library(path, lib)
    text = path.read_text()
    doc = json.loads(text)
    if damage == "truncate":
        path.write_text(text[: len(text) // 2])
    elif damage == "garbage":
        path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff")
    elif damage == "foreign":
        path.write_text(json.dumps({"format": "something-else", "weights": [1, 2]}))
    elif damage == "version":
        doc["version"] = 99
        path.write_text(json.dumps(doc))
    elif damage == "tamper":
        doc["payload"]["models"]["lift"]["transmat"][0][0] = 0.5
        path.write_text(json.dumps(doc))
    elif damage in ("shape", "missing"):
        # consistent checksum, inconsistent content: the structural checks must catch it
        from gestures.hals.persistence import _canonical
        import hashlib
        if damage == "shape":
            doc["payload"]["models"]["lift"]["emissionprob"] = [[1.0]]
        else:
            del doc["payload"]["discretisers"]
        doc["sha256"] = hashlib.sha256(_canonical(doc["payload"])).hexdigest()
        path.write_text(json.dumps(doc))
    with pytest.raises(LibraryFormatError):
        load_library(path)


def test_missing_file_and_other_feature_set(tmp_path, trained):
    lib, _, _ = trained
    with pytest.raises(LibraryFormatError):
        load_library(tmp_path / "nope.json")
    path = tmp_path / "surgeon.json"
    save_library(path, lib)
    with pytest.raises(FeatureSetMismatchError):
        load_library(path, expected_features=["l1", "l2", "l3"])
