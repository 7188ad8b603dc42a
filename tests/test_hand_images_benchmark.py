"""The hand-images benchmark's cheap parts: it refuses unusable settings before rendering, and
its --json output is strict JSON even where a figure is undefined."""

import json

import pytest

from common.files import to_json
from therblig.cli import main as cli


@pytest.mark.parametrize("args, message", [(["--seed", "-1"], "--seed must be 0 or more"),
                                           (["--per-class", "2"], "--per-class must be at least 5"),
                                           (["--epochs", "0"], "--epochs must be at least 1"),
                                           (["--members", "0"], "--members must be at least 1"),
                                           (["--demos", "-1"], "--demos must be 0 or more"),
                                           (["--seeds", "0:5", "--only", "demos"], "give one of them"),
                                           (["--models", "x.npz"], "--models is for --only demos"),
                                           (["--only", "demos", "--models", "no/such.npz"], "no such file")])
def test_unusable_settings_are_refused_in_one_line(args, message, capsys):
    assert cli(["bench", "hand-images", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_undefined_figures_become_null_in_strict_json():
    r = {"demo_success_rate": float("nan"), "per_class": {"cnn": {"open": 0.9, "pinch": float("nan")}},
         "fold_accuracy": [0.95, float("inf")], "demos": 0}
    text = to_json(r)
    assert json.loads(text) == {"demo_success_rate": None, "per_class": {"cnn": {"open": 0.9, "pinch": None}},
                                "fold_accuracy": [0.95, None], "demos": 0}


def test_numpy_figures_become_plain_numbers():
    import numpy as np

    assert json.loads(to_json({"n": np.int64(3), "x": np.float32(0.5), "a": np.array([1.0, np.nan])})) == \
        {"n": 3, "x": 0.5, "a": [1.0, None]}


@pytest.mark.parametrize("text", ["5:2", "3:3", "0-5", "a:b", "-1:2"])
def test_a_seed_range_that_names_no_seeds_is_refused_in_one_line(text, capsys):
    assert cli(["bench", "hand-images", f"--seeds={text}"]) == 2
    err = capsys.readouterr().err
    assert "--seeds" in err and "A:B" in err and err.count("\n") == 1


def test_seed_ranges_read_as_python_slices_and_confusions_rank_the_largest_mistakes():
    from benchmarks.hand_images import seed_range, top_confusions

    assert list(seed_range("0:5")) == [0, 1, 2, 3, 4]
    cm = [[0, 2, 0], [1, 50, 7], [0, 3, 40]]            # rows true, columns predicted; index 0: no hand
    assert top_confusions(cm, k=3) == [("open", "reach", 7), ("reach", "open", 3), ("no hand", "open", 2)]


def test_the_benchmark_trains_the_cnn_for_the_epochs_the_cnn_defaults_to():
    """200 epochs, chosen on development dataset seeds 5 and 7 (gestures/hand_images/README.md):
    the benchmark's folds and a CNN made without settings train alike."""
    import argparse

    from benchmarks.hand_images import add_arguments, make_cnn
    from gestures.hand_images.cnn import CNNClassifier

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args([])
    assert args.epochs == CNNClassifier().epochs == 200
    assert make_cnn(args, seed=3).epochs == 200
