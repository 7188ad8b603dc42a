"""`therblig run endoscope-follow`: bad input is refused before anything moves; a short run follows
the tool with the camera held, within the jerk limits, and writes its artefacts."""

from __future__ import annotations

import json

import pytest

from scenes.sim import world as world_module
from therblig.cli import main as cli


@pytest.fixture()
def nothing_may_be_built(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a world was built for bad input")

    monkeypatch.setattr(world_module.World, "__init__", refuse)


@pytest.mark.parametrize("argv, message", [
    (["--target", "scalpel"], "unknown --target 'scalpel'"),
    (["--duration", "-5"], "--duration must lie in"),
    (["--duration", "1e9"], "--duration must lie in"),
    (["--duration", "nan"], "--duration must lie in"),
    (["--seed", "-1"], "--seed must be an integer in"),
    (["--seed", "99999999999"], "--seed must be an integer in"),
    (["--seed", "two"], "--seed must be an integer"),
    (["--view", "hilum,overview"], "unknown --view"),
])
def test_bad_input_gets_one_line_and_exit_2_before_anything_moves(argv, message, capsys, nothing_may_be_built):
    assert cli(["run", "endoscope-follow", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_a_short_run_follows_the_tool_and_reports_every_figure(tmp_path, capsys):
    out = tmp_path / "run"
    code = cli(["run", "endoscope-follow", "--seed", "2", "--duration", "3", "--json", "--out", str(out)])
    result = json.loads(capsys.readouterr().out)
    assert code == 0, result
    for key in ("success", "in_view_share", "centring_error_median", "centring_error_p95", "camera_lost",
                "camera_jerk_peak_over_limit", "sim_time_s", "wall_time_s", "real_time_factor", "cpu_s_per_sim_s",
                "in_view_share_where_visible", "visible_somewhere_share"):
        assert key in result, key
    # nothing hides the tip from the whole wall in these 3 s: both in-view shares agree
    assert result["visible_somewhere_share"] == 1.0
    assert result["in_view_share_where_visible"] == result["in_view_share"]
    assert result["camera_lost"] == 0 and result["success"] is True
    assert result["camera_jerk_peak_over_limit"] <= 1.0 + 1e-6
    assert result["frames"] == 30 and result["in_view_share"] > 0.9
    # the follower's detections are scored after the deadline has preempted it
    assert result["detection_rate"] > 0.9 and result["detector_error_px_median"] < 2.0
    for name in ("endoscope.gif", "outside.png", "tree.txt", "program.xml", "result.json", "run-log.jsonl"):
        assert (out / name).stat().st_size > 0, name
    from behaviours.bt.recorder import read_log

    log = read_log(out / "run-log.jsonl")      # every tick, on the simulated clock: about 3 s of them
    assert log.time_unit == "s" and 2.5 < log.end_time - log.t0 < 3.5
    assert {n["tag"] for n in log.nodes} >= {"EndoscopeView", "EndoscopeFollow"}


@pytest.mark.parametrize("reason", ["camera lost: the Hall sensor reads the magnets 95 mm apart",
                                    "target never found: no tool in view for 10 s of search"])
def test_a_run_that_ends_with_a_reason_exits_1_and_names_it(reason, monkeypatch, capsys):
    from scenes.scenarios import endoscope_follow

    def failed_run(*args, **kwargs):
        return endoscope_follow.RunResult(summary={"success": False, "failure_reason": reason, "seed": 0})

    monkeypatch.setattr(endoscope_follow, "run", failed_run)
    assert cli(["run", "endoscope-follow", "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["failure_reason"] == reason


def test_an_unreachable_magnet_pose_exits_1_with_its_reason(monkeypatch, capsys):
    from scenes.scenarios import endoscope_follow
    from skills.errors import UnreachableError

    def unreachable(*args, **kwargs):
        raise UnreachableError("the overview view lies outside the magnet's region")

    monkeypatch.setattr(endoscope_follow, "run", unreachable)
    assert cli(["run", "endoscope-follow"]) == 1
    assert "unreachable magnet pose" in capsys.readouterr().err


def test_the_scenario_runs_through_the_runner_and_the_fixed_camera_holds_its_view_to_the_deadline():
    from scenes.runner import run_scenario
    from scenes.scenarios.endoscope_follow import EndoscopeFollowScenario

    done = run_scenario(EndoscopeFollowScenario(1, "hand", 2.0, mode="fixed"))
    r = done.result.summary
    assert done.episode.timed_out and done.episode.ticks == 60  # 2 s at 30 Hz, then preempted
    assert r["success"] and r["sim_time_s"] == pytest.approx(2.0) and r["frames"] == 20
    assert r["camera_moving_share"] == 0.0 and r["joint_jerk_peak_over_limit"] <= 1.0
