"""bench skeleton / leap / real-data: argument checks in one line, the JSON shape of real-data,
and MiniRocket's message when aeon is missing."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from therblig.cli import main
from tests.recogniser_entries import HAVE_AEON, wave_data


@pytest.mark.parametrize("argv", [["bench", "skeleton", "--users", "1"], ["bench", "skeleton", "--reps", "1"],
                                  ["bench", "leap", "--reps", "0"], ["bench", "leap", "--seed", "-1"],
                                  ["bench", "real-data", "--datasets", "Nope"],
                                  ["bench", "real-data", "--methods", "nd_dtw,magic"],
                                  ["bench", "real-data", "--random-states", "0,x"],
                                  ["bench", "real-data", "--random-states", "1,1"]])
def test_bad_benchmark_arguments_are_one_line_and_exit_2(argv, capsys):
    if argv[1] == "real-data" and not HAVE_AEON:
        pytest.skip("aeon is not installed")
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("therblig: error:")


@pytest.mark.skipif(not HAVE_AEON, reason="aeon is not installed")
def test_real_data_json_scores_project_and_aeon_methods_side_by_side(capsys):
    assert main(["bench", "real-data", "--json", "--datasets", "BasicMotions",
                 "--methods", "nd_dtw_w10,aeon_1nn_dtw_w10"]) == 0
    out = json.loads(capsys.readouterr().out)
    d = out["datasets"]["BasicMotions"]
    assert set(d) == {"accuracy", "ms_per_series", "cpu_ms_per_series", "best_project", "best_baseline"}
    assert d["best_project"] == "nd_dtw_w10" and d["best_baseline"] == "aeon_1nn_dtw_w10"
    assert all(0.5 < a <= 1.0 for a in d["accuracy"].values())  # 4 classes: chance is 0.25
    assert all(v > 0 for v in d["ms_per_series"].values())
    assert set(d["cpu_ms_per_series"]) == set(d["accuracy"]) and all(v >= 0 for v in d["cpu_ms_per_series"].values())


def test_minirocket_without_aeon_says_which_extra_to_install(monkeypatch):
    from gestures.errors import MissingDependencyError
    from gestures.modern import MiniRocketRecogniser

    monkeypatch.setitem(sys.modules, "aeon.transformations.collection.convolution_based", None)
    X, y = wave_data()
    m = MiniRocketRecogniser(n_kernels=84)
    with pytest.raises(MissingDependencyError, match=r"pip install therblig\[bench\]"):
        m.fit(X, y)
    assert not hasattr(m, "classes_")
