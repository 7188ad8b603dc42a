"""`therblig bench hals --new-surgeon` end to end on one development surgeon (seed 202): the
table's rows are the calibration repetitions, each scored on every gesture of the test day, and
the stop-11 rule is reachable from the command line."""

import json
import subprocess
import sys

import pytest

BASE = [sys.executable, "-m", "therblig.cli", "bench", "hals", "--new-surgeon", "--seed", "202", "--users", "1",
        "--json"]


def _bench(*extra):
    out = subprocess.run(BASE + list(extra), capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout)


@pytest.mark.parametrize("extra, follow, offsets", [((), True, "median"),
                                                    (("--no-follow-rest", "--hand-offsets", "mean"), False, "mean")])
def test_a_new_surgeon_is_scored_after_each_number_of_calibration_repetitions(extra, follow, offsets):
    r = _bench(*extra)
    assert (r["follow_rest"], r["hand_offsets"], r["users"]) == (follow, offsets, 1)
    assert sorted(r["accuracy"], key=int) == ["0", "1", "3", "5"]
    for k, confusion in r["confusion"].items():
        performed = sum(sum(row) for row in confusion)
        right = sum(confusion[i][i] for i in range(len(confusion)))
        assert performed == r["gestures"]                         # every gesture of the day is scored
        assert r["accuracy"][k] == pytest.approx(right / performed)
