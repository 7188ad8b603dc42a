import math

import numpy as np
import py_trees
import pytest

from planners.teleop import TeleopBlackboard, teleop_tree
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
