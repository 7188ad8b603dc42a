"""The cube-stacking scenario end to end: the stack is built, limits hold at every step, recovery works."""

import json

import numpy as np
import pybullet as p
import pytest

from behaviours.bt.recorder import read_log
from planners.compile import compile as compile_program
from planners.therbligs import order_to_therbligs
from scenes.scenarios.cube_stacking import observed_stack, run_program
from scenes.worlds.cube_stacking import CubeStackingWorld


@pytest.fixture(scope="module")
def full_run():
    """One full run with the joint state recorded at every physics step."""
    with CubeStackingWorld(3) as scene:
        recorder = scene.arm.record()
        result = run_program(scene, compile_program(order_to_therbligs(["blue", "green", "red"])),
                             ["blue", "green", "red"])
        recorder.stop()
        yield scene.arm.limits, result, recorder.positions, recorder.velocities


def test_the_requested_stack_is_built_and_judged_from_physics(full_run):
    _, result, _, _ = full_run
    assert result.success, result.failure_reason
    assert result.observed_order == ["blue", "green", "red"]
    assert result.max_alignment_error_m < 0.01
    assert result.tree_status == "SUCCESS"


def test_joint_and_speed_limits_hold_at_every_simulation_step(full_run):
    limits, _, q, qd = full_run
    assert len(q) > 1000  # every physics step of the run, not a sample of them
    assert np.all(q >= limits.lower) and np.all(q <= limits.upper)
    excess = np.abs(qd) - limits.max_velocity
    assert excess.max() <= 1e-6, f"a joint exceeded its speed limit by {excess.max():.2e} rad/s"


def test_observed_stack_reads_towers_bottom_to_top():
    s = 0.05
    positions = {"red": np.array([0.3, 0.0, 0.075]), "blue": np.array([0.3, 0.004, 0.025]),
                 "green": np.array([0.1, 0.2, 0.025])}
    assert observed_stack(positions, s)[0] == ["blue", "red"]
    positions["red"] = np.array([0.3, 0.02, 0.075])  # 2 cm off: not resting on blue
    assert len(observed_stack(positions, s)[0]) == 1


def test_a_cube_knocked_out_of_the_hand_during_transport_is_found_and_placed_again():
    order = ["green", "red"]
    with CubeStackingWorld(5) as scene:
        knocked = {"done": False}

        def knock(world):
            # While red is carried high above the table, put it back down beside its start.
            pos = scene.cube_pose("red").position
            if not knocked["done"] and pos[2] > 0.12 and scene.arm.is_executing():
                p.resetBasePositionAndOrientation(scene.cubes["red"], [0.28, -0.16, 0.025], [0, 0, 0, 1],
                                                  physicsClientId=world.client)
                knocked["done"] = True

        scene.world.add_step_callback(knock)
        result = run_program(scene, compile_program(order_to_therbligs(order)), order)
    assert knocked["done"]
    assert result.success, result.failure_reason


def _cli(capsys, *argv):
    from therblig.cli import main

    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("argv, message", [
    (["--order", "green,pink,blue"], "unknown colour 'pink'"),
    (["--order", "green,green"], "names a cube twice"),
    (["--order", "green"], "at least two colours"),
    (["--cube-at", "red=0.6,0.0"], "outside the UR3's reach"),
    (["--cube-at", "red=0.9,0.0"], "off the table"),
    (["--cube-at", "red=abc"], "two numbers"),
    (["--cube-at", "red=-0.27,0.0"], "outside the top camera's view"),
    (["--order", "green,,red"], "empty entry"),
    (["--timeout", "nan"], "not a positive finite number"),
    (["--seed", "x"], "is not a whole number >= 0"),
])
def test_bad_input_gets_one_line_and_exit_code_2(capsys, argv, message):
    code, out, err = _cli(capsys, "run", "cube-stacking", *argv)
    assert code == 2
    assert message in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_gui_without_a_display_is_refused_with_a_hint(capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    code, _, err = _cli(capsys, "run", "cube-stacking", "--gui")
    assert code == 2 and "--gui needs a display (DISPLAY is not set)" in err


def test_a_malformed_program_file_is_refused_before_anything_moves(capsys, tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<root BTCPP_format='4'><BehaviorTree ID='MainTree'><Sequence>")
    code, _, err = _cli(capsys, "run", "cube-stacking", "--program", str(bad))
    assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1
    code, _, err = _cli(capsys, "run", "cube-stacking", "--program", str(tmp_path / "missing.xml"))
    assert code == 2 and "missing.xml" in err


def test_a_saved_program_naming_an_unknown_cube_is_refused(capsys, tmp_path):
    from planners.xml_io import save_xml

    good = tmp_path / "good.xml"
    save_xml(compile_program(order_to_therbligs(["red", "blue"])), good)
    bad = tmp_path / "pink.xml"
    bad.write_text(good.read_text().replace("red", "pink"))
    code, _, err = _cli(capsys, "run", "cube-stacking", "--program", str(bad))
    assert code == 2 and "unknown cube 'pink'" in err and len(err.strip().splitlines()) == 1


def test_json_run_writes_artefacts_and_the_saved_program_runs_again(capsys, tmp_path):
    code, out, _ = _cli(capsys, "run", "cube-stacking", "--order", "red,blue", "--seed", "1",
                        "--json", "--out", str(tmp_path))
    result = json.loads(out)
    assert code == 0 and result["success"] is True
    for key in ("order", "observed_order", "sim_time_s", "wall_time_s"):
        assert key in result
    assert result["observed_order"] == ["red", "blue"]
    for name in ("run-log.jsonl", "program.xml", "tree.png", "final_scene.png", "result.json"):
        assert (tmp_path / name).stat().st_size > 0
    # the run was recorded on the world's clock: the log ends where the run ended, as it ended
    log = read_log(tmp_path / "run-log.jsonl")
    assert log.time_unit == "s" and abs(log.end_time - result["sim_time_s"]) < 1.0
    assert len(log.ticks) == result["ticks"] and log.statuses_at()[0] == "SUCCESS"
    assert any(node["tag"] == "Grasp" for node in log.nodes)
    code, out, _ = _cli(capsys, "run", "cube-stacking", "--program", str(tmp_path / "program.xml"),
                        "--seed", "2", "--json")
    again = json.loads(out)
    assert code == 0 and again["order"] == ["red", "blue"] and again["success"] is True
