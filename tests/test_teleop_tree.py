import math
import xml.etree.ElementTree as ET

import numpy as np
import py_trees
import pytest

from planners.teleop import TeleopBlackboard, teleop_tree
from planners.therbligs import ProgramError
from planners.xml_io import from_xml, to_xml, tree_signature
from scenes.sim.diff_drive import DiffDriveBase
from scenes.sim.world import World
from scenes.worlds.arena import build_arena
from skills.errors import ConfigurationError
from skills.mobile_base import BasePose
from skills.velocity import DriveAtVelocity, plan_velocity

STEPS_PER_TICK = 8  # 30 Hz ticks of a 240 Hz world


@pytest.fixture
def scene():
    py_trees.blackboard.Blackboard.clear()
    world = World()
    arena = build_arena(world, (6.0, 6.0))
    yield world, arena
    world.close()


def _teleop(world, arena, pose=BasePose(0.0, 0.0, 0.0), safety=0.3):
    base = DiffDriveBase(world, pose, obstacles=arena.walls)
    board = TeleopBlackboard()
    tree = py_trees.trees.BehaviourTree(teleop_tree(safety))
    tree.setup(base=base)
    return base, board, tree


def _run(world, tree, seconds):
    for _ in range(int(round(seconds * 30))):
        tree.tick()
        world.step(STEPS_PER_TICK)


def test_stop_preempts_a_motion_within_one_tick(scene):
    world, arena = scene
    base, board, tree = _teleop(world, arena)
    board.post("forward")
    _run(world, tree, 2.0)
    assert base.velocity()[0] == pytest.approx(0.4)
    board.post("stop")
    tree.tick()  # the first tick after the command
    np.testing.assert_array_equal(base.active_profile().target, [0.0, 0.0])
    v_before = base.velocity()[0]
    world.step(1)
    assert base.velocity()[0] < v_before  # already braking in the next physics step
    _run(world, tree, 2.0)
    assert np.all(np.abs(base.velocity()) < 1e-6)
    assert [e["command"] for e in board.executed] == ["forward", "stop"]


def test_the_guard_stops_the_base_before_a_wall_and_says_why(scene):
    world, arena = scene
    base, board, tree = _teleop(world, arena, BasePose(1.0, 0.0, 0.0))  # wall 2 m ahead of the centre
    board.post("forward")
    _run(world, tree, 10.0)  # long enough to drive 4 m
    front = 3.0 - (base.pose().x + base.footprint[0] / 2)
    assert base.collisions == 0
    assert 0.27 <= front <= 0.45
    assert np.all(np.abs(base.velocity()) < 1e-6)
    assert board.guard is not None and "safety distance 0.30 m" in board.guard
    assert len(board.guard_log) == 1 and board.guard_log[0]["command"] == "forward"
    assert "ahead" in board.guard_log[0]["reason"]
    # backing away is allowed: the guard only blocks motion towards the wall
    board.post("backward")
    _run(world, tree, 2.0)
    assert base.velocity()[0] < -0.2 and board.guard is None


def test_without_the_guard_the_same_drive_hits_the_wall(scene):
    world, arena = scene
    base = DiffDriveBase(world, BasePose(1.0, 0.0, 0.0), obstacles=arena.walls)
    skill = DriveAtVelocity(base, (0.4, 0.0))
    skill.start()
    world.run_for(10.0)
    assert base.collisions >= 1


def test_a_scripted_command_stream_moves_the_base_as_expected(scene):
    world, arena = scene
    base, board, tree = _teleop(world, arena)
    expected_x = plan_velocity([0, 0], [0, 0], [0.4, 0.0], base.limits).at(2.0)[0][0]
    board.post("forward")
    _run(world, tree, 2.0)
    assert base.pose().x == pytest.approx(expected_x, abs=0.02)
    board.post("stop")
    _run(world, tree, 1.5)
    x_stop = base.pose().x
    assert x_stop > expected_x
    board.post("turn_left")
    _run(world, tree, 2.0)
    board.post("stop")
    _run(world, tree, 1.5)
    yaw = base.pose().yaw
    assert 0.9 < yaw < 1.6 and base.pose().x == pytest.approx(x_stop, abs=1e-9)  # turned on the spot
    board.post("forward")
    _run(world, tree, 1.0)
    moved = np.array([base.pose().x - x_stop, base.pose().y])
    assert math.atan2(moved[1], moved[0]) == pytest.approx(yaw, abs=0.05)  # drove along the new heading
    board.post("turn_right")
    _run(world, tree, 1.0)
    assert base.velocity()[1] < 0.0
    assert [e["command"] for e in board.executed] == ["forward", "stop", "turn_left", "stop", "forward", "turn_right"]
    assert base.collisions == 0


def test_unknown_commands_and_an_unbound_tree_are_refused(scene):
    world, arena = scene
    board = TeleopBlackboard()
    with pytest.raises(ConfigurationError, match="unknown teleoperation command 'jump'"):
        board.post("jump")
    tree = py_trees.trees.BehaviourTree(teleop_tree())
    board.post("forward")
    with pytest.raises(ConfigurationError, match="has no base"):
        tree.tick()


def test_the_teleop_tree_exports_to_bt_cpp_xml_and_loads_back_the_same():
    tree = teleop_tree(0.45)
    text = to_xml(tree)
    doc = ET.fromstring(text)
    assert doc.find(".//ReactiveFallback[@name='Teleop']") is not None
    assert doc.find(".//PathBlocked").get("safety_distance") == "0.45"
    assert doc.find(".//DriveCommand[@name='Drive turn_left']").get("command") == "turn_left"
    loaded = from_xml(text)
    assert tree_signature(loaded) == tree_signature(tree)
    assert tree_signature(loaded) != tree_signature(teleop_tree(0.3))  # the signature sees the port value
    assert to_xml(loaded) == text


def _scripted(tree, world, arena):
    base = DiffDriveBase(world, BasePose(0.0, 0.0, 0.0), obstacles=arena.walls)
    board = TeleopBlackboard()
    bt = py_trees.trees.BehaviourTree(tree)
    bt.setup(base=base)
    for command, seconds in (("forward", 1.5), ("turn_left", 1.0), ("stop", 1.0), ("backward", 0.5)):
        board.post(command)
        _run(world, bt, seconds)
    return [e["command"] for e in board.executed], base.pose(), base.velocity()


def test_the_loaded_teleop_tree_drives_the_base_like_the_built_one():
    results = []
    for make in (teleop_tree, lambda: from_xml(to_xml(teleop_tree()))):
        py_trees.blackboard.Blackboard.clear()
        world = World()
        try:
            results.append(_scripted(make(), world, build_arena(world, (6.0, 6.0))))
        finally:
            world.close()
    (executed_a, pose_a, v_a), (executed_b, pose_b, v_b) = results
    assert executed_a == executed_b == ["forward", "turn_left", "stop", "backward"]
    assert pose_a == pose_b and np.array_equal(v_a, v_b)
    assert pose_a.x > 0.2 and pose_a.yaw > 0.2  # it did drive and turn


@pytest.mark.parametrize("attribute, words", [
    ('command="jump"', "unknown teleoperation command 'jump'"),
    ('command="stop" safety_distance="0.3"', "unknown attribute 'safety_distance'"),
])
def test_a_teleop_file_with_a_bad_command_is_refused(attribute, words):
    text = ('<root BTCPP_format="4" main_tree_to_execute="T"><BehaviorTree ID="T">'
            f'<CommandIs name="c" {attribute}/></BehaviorTree></root>')
    with pytest.raises(ProgramError, match=words):
        from_xml(text)


def test_a_guard_distance_out_of_range_is_refused_when_the_tree_is_built():
    with pytest.raises(ConfigurationError, match="safety distance must lie in"):
        teleop_tree(7.0)
