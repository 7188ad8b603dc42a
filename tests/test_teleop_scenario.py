import json

from therblig.cli import main


def test_teleop_streams_a_session_through_the_recogniser_into_the_robot(capsys):
    assert main(["run", "teleop", "--user", "2", "--seed", "5", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert len(r["commands_true"]) == 20
    assert r["collisions"] == 0
    assert r["accuracy"] >= 0.8
    assert len(r["commands_recognised"]) >= 18
    # the session ends driving towards a wall: the guard may step in once, for an obstacle ahead,
    # and every recognised command is acted on except one the guard refused
    assert len(r["guard_stops"]) <= 1
    assert all("obstacle" in g["reason"] for g in r["guard_stops"])
    executed, recognised = r["commands_executed"], r["commands_recognised"]
    it = iter(recognised)
    assert all(c in it for c in executed)  # executed is recognised with some left out
    assert len(recognised) - len(executed) <= len(r["guard_stops"])
    assert set(r["final_pose"]) == {"x", "y", "yaw_deg"}


def test_teleop_refuses_a_user_the_recogniser_does_not_know(capsys):
    assert main(["run", "teleop", "--user", "7"]) == 2
    assert "--user must be one of" in capsys.readouterr().err
