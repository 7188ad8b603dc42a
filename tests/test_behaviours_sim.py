"""Each pick-and-place behaviour ticked in the simulated cube-stacking world."""

import numpy as np
import py_trees
import pybullet as p
import pytest
from py_trees.common import Status

from planners.compile import bind, compile as compile_program, failure_reason, make_node
from planners.therbligs import order_to_therbligs
from scenes.scenarios.cube_stacking import run_program
from scenes.worlds.cube_stacking import CubeStackingWorld
from skills.pick_place import APPROACH_HEIGHT

STEPS_PER_TICK = 4  # 1/60 s at the world's 240 Hz


@pytest.fixture
def scene():
    with CubeStackingWorld(2) as s:
        yield s


def tick_until_done(tree, scene, seconds=30.0, on_tick=None):
    deadline = scene.world.time + seconds
    while scene.world.time < deadline:
        tree.tick()
        if on_tick is not None:
            on_tick(tree)
        if tree.root.status in (Status.SUCCESS, Status.FAILURE):
            return tree.root.status
        scene.world.step(STEPS_PER_TICK)
    return tree.root.status


def pick(colour, *extra):
    key = "{cubes/%s}" % colour
    return make_node("Sequence", f"pick {colour}", children=[
        make_node("Search", f"SH {colour}", colour=colour, estimate=key),
        make_node("TransportEmpty", f"TE {colour}", estimate=key),
        make_node("SearchPrecisely", f"SHP {colour}", colour=colour, estimate=key, refined=key),
        make_node("Grasp", f"G {colour}", colour=colour, estimate=key),
        *extra,
    ])


def test_search_writes_an_estimate_of_the_cube_from_the_top_camera(scene):
    tree = bind(make_node("Search", "SH red", colour="red", estimate="{cubes/red}"), scene.arm)
    assert tick_until_done(tree, scene) == Status.SUCCESS
    estimate = py_trees.blackboard.Blackboard.get("/cubes/red")
    assert estimate.source == "top"
    assert np.linalg.norm(estimate.position - scene.cube_pose("red").position) < 0.006


def test_transport_empty_runs_while_the_arm_moves_and_ends_over_the_cube(scene):
    seq = make_node("Sequence", "reach", children=[
        make_node("Search", "SH blue", colour="blue", estimate="{cubes/blue}"),
        make_node("TransportEmpty", "TE blue", estimate="{cubes/blue}")])
    tree = bind(seq, scene.arm)
    seen_running_while_moving = []
    tick_until_done(tree, scene, on_tick=lambda t: seen_running_while_moving.append(
        seq.children[1].status == Status.RUNNING and scene.arm.is_executing()))
    assert tree.root.status == Status.SUCCESS
    assert sum(seen_running_while_moving) > 10  # RUNNING for many ticks, not one blocking call
    tcp = scene.arm.forward_kinematics(scene.arm.joint_positions()).position
    cube = scene.cube_pose("blue").position
    assert np.linalg.norm(tcp[:2] - cube[:2]) < 0.005
    assert tcp[2] - (cube[2] + scene.cube_size / 2) == pytest.approx(APPROACH_HEIGHT, abs=0.005)


def test_grasp_lifts_the_cube_by_friction_and_holding_says_so(scene):
    tree = bind(pick("green", make_node("Holding", "holding green", cube="green")), scene.arm)
    assert tick_until_done(tree, scene) == Status.SUCCESS
    assert scene.arm.gripper.finger_contact()
    assert scene.cube_pose("green").position[2] > 0.10  # lifted off the table with the hand
    # The grasp is friction only: nothing ties the cube to the gripper.
    assert p.getNumConstraints(physicsClientId=scene.world.client) <= 1  # the fingers' gear linkage


def test_holding_fails_when_the_hand_is_empty(scene):
    tree = bind(make_node("Holding", "holding red", cube="red"), scene.arm)
    tree.tick()
    assert tree.root.status == Status.FAILURE


def test_a_preempted_motion_stops_the_arm(scene):
    seq = make_node("Sequence", "reach", children=[
        make_node("Search", "SH red", colour="red", estimate="{cubes/red}"),
        make_node("TransportEmpty", "TE red", estimate="{cubes/red}")])
    tree = bind(seq, scene.arm)
    for _ in range(200):
        tree.tick()
        scene.world.step(STEPS_PER_TICK)
        if seq.children[1].status == Status.RUNNING and np.abs(scene.arm.joint_velocities()).max() > 0.3:
            break
    assert scene.arm.is_executing()
    tree.root.stop(Status.INVALID)  # preempted: every running behaviour is terminated with INVALID
    assert seq.children[1].status == Status.INVALID
    scene.world.run_for(1.0)
    assert not scene.arm.is_executing()
    assert np.abs(scene.arm.joint_velocities()).max() < 1e-3
    tcp = scene.arm.forward_kinematics(scene.arm.joint_positions()).position
    assert np.linalg.norm(tcp[:2] - scene.cube_pose("red").position[:2]) > 0.02  # it stopped short


def test_a_missed_grasp_is_noticed_and_retried_after_a_new_search():
    order = ["red", "blue"]
    with CubeStackingWorld(4) as scene:
        root = compile_program(order_to_therbligs(order))
        grasp = next(n for n in root.iterate() if n.name == "G blue")
        moved = {"done": False, "grasp_failed": ""}

        def slide_cube_away(world):
            if grasp.status == Status.FAILURE:
                moved["grasp_failed"] = grasp.feedback_message
            # Once G has started, the cube is no longer where SHP saw it: the fingers close on air.
            if not moved["done"] and grasp.status == Status.RUNNING:
                pos = scene.cube_pose("blue").position
                target = pos[:2] + 0.12 * pos[:2] / np.linalg.norm(pos[:2])
                p.resetBasePositionAndOrientation(scene.cubes["blue"], [*target, pos[2]], [0, 0, 0, 1],
                                                  physicsClientId=world.client)
                moved["done"] = True

        scene.world.add_step_callback(slide_cube_away)
        result = run_program(scene, root, order)
    assert moved["done"]
    assert moved["grasp_failed"].startswith("missed")
    assert result.success, result.failure_reason


def test_transport_loaded_and_release_put_the_held_cube_on_the_target_and_on_sees_it(scene):
    place = make_node("Sequence", "place green on blue", children=[
        make_node("Search", "SH blue", colour="blue", estimate="{cubes/blue}"),
        make_node("TransportLoaded", "TL green->blue", colour="green", onto="{cubes/blue}"),
        make_node("SearchPrecisely", "SHP blue", colour="blue", estimate="{cubes/blue}", refined="{cubes/blue}"),
        make_node("Release", "R green on blue", colour="green", onto="{cubes/blue}"),
        make_node("SearchPrecisely", "SHP green", colour="green", estimate="{cubes/blue}", refined="{cubes/green}"),
        make_node("On", "green on blue?", a="{cubes/green}", b="{cubes/blue}"),
    ])
    tree = bind(make_node("Sequence", "pick and place", children=[pick("green"), place]), scene.arm)
    transport_ticks = []
    tick_until_done(tree, scene, seconds=40, on_tick=lambda t: transport_ticks.append(
        place.children[1].status == Status.RUNNING))
    assert tree.root.status == Status.SUCCESS, tree.root.tip().feedback_message
    assert sum(transport_ticks) > 10
    assert py_trees.blackboard.Blackboard.get("/held") is None
    green, blue = scene.cube_pose("green").position, scene.cube_pose("blue").position
    assert np.linalg.norm(green[:2] - blue[:2]) < 0.01
    assert green[2] - blue[2] == pytest.approx(scene.cube_size, abs=0.005)
    assert not scene.arm.gripper.finger_contact()


def test_on_fails_when_the_cube_is_beside_not_on_the_other(scene):
    tree = bind(make_node("Sequence", "look", children=[
        make_node("Search", "SH green", colour="green", estimate="{cubes/green}"),
        make_node("Search", "SH blue", colour="blue", estimate="{cubes/blue}"),
        make_node("On", "green on blue?", a="{cubes/green}", b="{cubes/blue}")]), scene.arm)
    assert tick_until_done(tree, scene) == Status.FAILURE
    # BT.CPP resets the children of a failed Sequence to IDLE: the failure reason names the failing leaf
    assert failure_reason(tree.root).startswith("green on blue?: ")
