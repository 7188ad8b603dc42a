"""`therblig run skeleton-teleop`: a held-out user's skeleton commands drive the Pioneer."""

import pytest

from scenes.scenarios.teleop import SKELETON_DRIVE, run_skeleton
from therblig.cli import main


def test_a_held_out_users_skeleton_session_drives_the_base_and_acknowledges_the_rest(tmp_path):
    # a short session and two training repetitions keep the test short; the command uses 12 and 4
    commands = ["move_forward", "salute", "turn_left", "stop", "sit_down"]
    r = run_skeleton(user=1, seed=2, out=tmp_path, train_reps=2, commands=commands)
    assert r["commands_true"] == commands and r["collisions"] == 0
    assert r["accuracy"] >= 0.6
    drive = [c for c in r["commands_recognised"] if c in SKELETON_DRIVE]
    others = [c for c in r["commands_recognised"] if c not in SKELETON_DRIVE]
    # every motion command reaches the base (the guard may refuse one); the rest are only acknowledged
    assert len(r["commands_executed"]) >= len(drive) - len(r["guard_stops"])
    assert set(r["commands_executed"]) <= set(SKELETON_DRIVE.values())
    assert [a["command"] for a in r["commands_acknowledged"]] == others
    assert r["commands_lower_layer"] is None
    assert (tmp_path / "run-log.jsonl").stat().st_size > 0 and (tmp_path / "result.json").exists()


@pytest.mark.parametrize("argv, message", [
    (["--user", "6"], "--user must be one of"),
    (["--seed", "-1"], "not a whole number >= 0"),
    (["--safety-distance", "5"], "--safety-distance must lie in"),
])
def test_bad_input_is_refused_in_one_line_before_anything_trains(argv, message, capsys):
    assert main(["run", "skeleton-teleop", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_an_out_path_that_is_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["run", "skeleton-teleop", "--out", str(f)]) == 2
    assert "is not a folder" in capsys.readouterr().err
