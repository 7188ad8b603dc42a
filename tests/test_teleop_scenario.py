import json

from scenes.cli import main


def test_teleop_streams_a_session_through_the_recogniser_into_the_robot(capsys):
    assert main(["run", "teleop", "--user", "2", "--seed", "5", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert len(r["commands_true"]) == 20
    assert r["collisions"] == 0
    assert r["accuracy"] >= 0.8
    assert len(r["commands_recognised"]) >= 18
    # in this session the guard never has to step in, so every recognised command is acted on
    assert r["guard_stops"] == []
    assert r["commands_executed"] == r["commands_recognised"]
    assert set(r["final_pose"]) == {"x", "y", "yaw_deg"}


def test_teleop_refuses_a_user_the_recogniser_does_not_know(capsys):
    assert main(["run", "teleop", "--user", "7"]) == 2
    assert "--user must be one of" in capsys.readouterr().err
