"""`therblig run robot-hand`: a held-out user's Leap signs shown by the robot hand."""

import json

import numpy as np
import pytest

from gestures.errors import NotFittedError, TimestampError
from gestures.leap import SVMPostureRecogniser
from gestures.leap.features import posture_features
from gestures.leap.simulator import N_CHANNELS, simulate_posture
from gestures.leap.streaming import SignSpotter, simulate_signing
from scenes.hand.robot_hand import GESTURE_WRIST_DEG, POSTURE_SHAPES, posture_joints
from scenes.scenarios.robot_hand import run
from therblig.cli import main


def test_every_leap_sign_has_its_robot_targets_in_one_table():
    from gestures.leap.simulator import GESTURES, POSTURES
    assert set(POSTURE_SHAPES) == set(POSTURES) and set(GESTURE_WRIST_DEG) == set(GESTURES)
    assert posture_joints("fist")[1:, 1:].min() > posture_joints("5")[1:, 1:].max()  # a fist curls every finger


def test_the_spotter_cuts_signs_at_tracking_gaps_and_tells_postures_from_gestures():
    recs = [simulate_posture(p, u, r) for u in (0, 1) for p in ("5", "fist") for r in range(2)]
    svm = SVMPostureRecogniser().fit([posture_features(r.frames) for r in recs], [r.label for r in recs])
    s = simulate_signing(["fist", "5", "fist"], user=2, session=0)
    spotter = SignSpotter(posture_recogniser=svm)
    events = [e for t, f in zip(s.times, s.frames) for e in spotter.push(t, f)] + spotter.flush()
    assert [e.label for e in events] == ["fist", "5", "fist"]
    assert all(e.details["kind"] == "posture" and e.latency >= spotter.gap_s for e in events)
    with pytest.raises(TimestampError):
        spotter.push(s.times[-1] - 1.0, s.frames[0])
    with pytest.raises(NotFittedError):
        SignSpotter(posture_recogniser=SVMPostureRecogniser())
    with pytest.raises(Exception, match="channels|columns"):
        spotter.push(100.0, np.zeros(N_CHANNELS - 1))


def test_a_held_out_users_session_is_shown_by_the_hand(tmp_path):
    # a short session and one training repetition keep the test short; the command signs 22
    signs = ["fist", "roll_cw", "L", "5", "swipe_left", "Y"]
    r = run(user=0, seed=1, out=tmp_path, train_reps=1, signs=signs)
    assert r["signs_true"] == signs
    assert r["success"] and r["failure_reason"] is None
    assert r["accuracy"] >= 4 / 6
    shown = r["postures_shown"] + r["gestures_shown"]
    assert sorted(shown) == sorted(r["signs_recognised"])   # every recognised sign reached
    assert r["mean_latency_ms"] > 250                      # never before the hand has left the view
    assert json.loads((tmp_path / "result.json").read_text())["accuracy"] == r["accuracy"]
    assert (tmp_path / "contact_sheet.png").stat().st_size > 0 and (tmp_path / "run-log.jsonl").exists()


@pytest.mark.parametrize("argv, message", [
    (["--user", "6"], "--user must be one of"),
    (["--seed", "-2"], "not a whole number >= 0"),
])
def test_bad_input_is_refused_in_one_line_before_anything_trains(argv, message, capsys):
    assert main(["run", "robot-hand", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_an_out_path_that_is_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["run", "robot-hand", "--out", str(f)]) == 2
    assert "is not a folder" in capsys.readouterr().err
