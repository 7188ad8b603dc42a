"""`therblig models`: rebuild and convert the shipped models (a tiny configuration; the full
hand-image retraining takes 15 minutes and is not run here)."""

import json
from pathlib import Path

import numpy as np
import pytest

from therblig.cli import main as cli


def test_bad_arguments_are_one_line_errors(tmp_path, capsys):
    assert cli(["models", "rebuild", "--only", "wam"]) == 2
    assert cli(["models", "rebuild", "--only", "imu", "--epochs", "3"]) == 2
    assert "settings of the hand-image models" in capsys.readouterr().err
    assert cli(["models", "rebuild", "--only", "hand-images", "--per-class", "0"]) == 2
    (tmp_path / "file").write_text("x")
    assert cli(["models", "rebuild", "--only", "imu", "--out", str(tmp_path / "file")]) == 2
    assert cli(["models", "convert", str(tmp_path / "missing.npz"), "--out", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 3 and all(line.startswith("therblig") for line in err.splitlines())


def test_a_tiny_hand_image_rebuild_writes_a_loadable_model(tmp_path, capsys):
    from gestures.hand_images.recogniser import HandImageRecogniser

    assert cli(["models", "rebuild", "--only", "hand-images", "--per-class", "1", "--epochs", "1",
                "--out", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    path = Path(out["written"]["hand-images"])
    assert path == tmp_path / "hand_images.npz"
    model = HandImageRecogniser.load(path)
    assert model.cnn_.epochs == 1 and len(model.classes_) == 7


def test_the_shipped_hand_image_models_are_what_the_code_now_trains():
    """The shipped file was made by ``models rebuild`` with SHIPPED, and SHIPPED trains the CNN
    with the defaults the benchmark's folds use (a default changed without a rebuild fails here)."""
    from gestures.hand_images.cnn import CNNClassifier
    from gestures.hand_images.recogniser import MODEL_FILE
    from gestures.persistence import model_manifest
    from scenes.hand.training import SHIPPED

    meta = model_manifest(MODEL_FILE)["meta"]
    assert meta["note"] == "therblig models rebuild: " + ", ".join(f"{k} {v}" for k, v in SHIPPED.items())
    defaults = CNNClassifier()
    assert SHIPPED["epochs"] == defaults.epochs and SHIPPED["members"] == defaults.n_members
    settings = meta["cnn"]["settings"]
    for name, value in settings.items():
        if name == "random_state":
            assert value == SHIPPED["seed"]
        elif name == "test_views":
            assert [tuple(v) for v in value] == list(defaults.test_views)
        else:
            assert value == getattr(defaults, name), name


def test_convert_re_saves_a_former_glove_library_with_the_same_scores(tmp_path, capsys):
    from gestures.hals import load_library
    from tests.hals_synthetic import dataset

    legacy = Path(__file__).with_name("data") / "legacy_library_v1.json"
    assert cli(["models", "convert", str(legacy), "--out", str(tmp_path / "lib.npz"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["kind"] == "gesture-library"
    X, _ = dataset(42, 4)
    old, new = load_library(legacy)[0], load_library(tmp_path / "lib.npz")[0]
    assert np.array_equal(old.score_samples(X), new.score_samples(X))


def test_info_checks_a_recogniser_file_and_tells_its_kind_labels_and_channels(tmp_path, capsys):
    from gestures.discrete_hmm import DiscreteHMMRecogniser
    from gestures.recogniser_files import save_recogniser
    from tests.recogniser_entries import wave_data

    X, y = wave_data()
    path = save_recogniser(DiscreteHMMRecogniser(n_states=3, n_symbols=4, n_iter=2).fit(X, y), tmp_path / "hmm.npz")
    assert cli(["models", "info", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["kind"], out["class"], out["classes"], out["n_channels"], out["sealed"]) == \
        ("discrete-hmm", "DiscreteHMMRecogniser", ["fast", "mid", "slow"], 3, True)
    assert cli(["models", "info", str(path)]) == 0
    assert "discrete-hmm (layout 1), DiscreteHMMRecogniser; every check passed" in capsys.readouterr().out
    assert cli(["models", "convert", str(path), "--out", str(tmp_path / "again.npz")]) == 2
    assert "already in the current format" in capsys.readouterr().err
    data = path.read_bytes()
    path.write_bytes(data[:-1] + (b"1" if data[-1:] == b"0" else b"0"))   # another last digit of the seal
    assert cli(["models", "info", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("therblig: error:") and "damaged" in err and err.count("\n") == 1
