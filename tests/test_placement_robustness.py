"""Placements that stay right when the bench is disturbed (issue 15, stop 13).

Two causes of given-task failures on development seeds, each pinned here:
* TE and TL aimed their joint motion over their own (low) target and swept the hand, or the held
  cube, through a taller tower on the way: they now cross the table above the tallest cube known;
* SHP of a place target looked past a cube held low or tilted, saw only part of the target and
  estimated its centre off: it now wants the target's whole top face (``full_view``).
"""

import dataclasses

import numpy as np
import py_trees
import pytest

from behaviours.pick_place import tallest_top
from planners.compile import forget_world_state
from skills.base import SkillStatus
from skills.perception import CUBE_SIZE, CubeEstimate, locate_cube
from skills.pick_place import (APPROACH_HEIGHT, TRAVEL_CLEARANCE, SearchPrecisely, TransportEmpty,
                               TransportLoaded, _top_face_pixels)
from scenes.worlds.cube_stacking import CubeStackingWorld


def _estimate(colour, z):
    return CubeEstimate(colour, np.array([0.25, 0.0, z]), 0.0, "top", 0.0, 100)


@pytest.fixture
def blackboard():
    forget_world_state()
    yield py_trees.blackboard.Blackboard
    forget_world_state()


def test_the_tallest_top_is_that_of_the_highest_cube_estimate_but_the_held_one(blackboard):
    assert tallest_top() is None
    blackboard.set("/cubes/red", _estimate("red", CUBE_SIZE / 2))            # on the table
    blackboard.set("/cubes/blue", _estimate("blue", 2.5 * CUBE_SIZE))        # level 2 of a tower
    blackboard.set("/cubes/green", _estimate("green", 1.5 * CUBE_SIZE))
    assert tallest_top() == pytest.approx(3 * CUBE_SIZE)
    assert tallest_top(but="blue") == pytest.approx(2 * CUBE_SIZE)          # blue is in the hand


def _run(skill, scene, seconds=20.0, each_step=None):
    skill.start()
    deadline = scene.world.time + seconds
    while scene.world.time < deadline:
        result = skill.step()
        if result.status is not SkillStatus.RUNNING:
            return result
        for _ in range(4):
            scene.world.step(1)
            if each_step is not None:
                each_step()
    raise AssertionError("the skill did not finish")


def _tcp_z(scene):
    return float(scene.arm.forward_kinematics(scene.arm.joint_positions()).position[2])


def test_te_crosses_above_a_tower_taller_than_its_target_and_arrives_no_lower():
    with CubeStackingWorld(2) as scene:
        red = locate_cube(scene.top_camera.capture(), "red")
        clear_top = 3 * CUBE_SIZE  # a three-cube tower stands somewhere on the table
        travel_z = clear_top + CUBE_SIZE / 2 + TRAVEL_CLEARANCE
        assert red.position[2] + CUBE_SIZE / 2 + APPROACH_HEIGHT < travel_z  # the plain goal is lower
        heights = []
        result = _run(TransportEmpty(scene.arm, red, clear_top=clear_top), scene,
                      each_step=lambda: heights.append(_tcp_z(scene)))
        assert result.status is SkillStatus.SUCCESS
        risen = next(k for k, z in enumerate(heights) if z >= travel_z - 2e-3)
        assert min(heights[risen:]) >= travel_z - 3e-3  # once risen, across at the travel height
        assert _tcp_z(scene) == pytest.approx(travel_z, abs=3e-3)
        end = scene.arm.forward_kinematics(scene.arm.joint_positions()).position
        assert np.hypot(*(end[:2] - red.position[:2])) < 3e-3  # over the cube all the same


def test_te_goes_where_it_always_did_when_nothing_stands_higher_than_its_target():
    with CubeStackingWorld(2) as scene:
        red = locate_cube(scene.top_camera.capture(), "red")
        result = _run(TransportEmpty(scene.arm, red, clear_top=CUBE_SIZE), scene)  # cubes on the table only
        assert result.status is SkillStatus.SUCCESS
        assert _tcp_z(scene) == pytest.approx(red.position[2] + CUBE_SIZE / 2 + APPROACH_HEIGHT, abs=3e-3)


class _Camera:
    def __init__(self, image):
        self.image, self.name = image, "wrist"

    def capture(self):
        return self.image


@dataclasses.dataclass
class _Arm:
    cameras: dict


def _wrist_view_of(colour):
    """A wrist image looking down at ``colour`` from its pre-place height, and the cube's estimate."""
    with CubeStackingWorld(2) as scene:
        cube = locate_cube(scene.top_camera.capture(), colour)
        run = _run(TransportEmpty(scene.arm, cube, height=APPROACH_HEIGHT + CUBE_SIZE), scene)
        assert run.status is SkillStatus.SUCCESS
        return scene.wrist_camera.capture(), cube


def test_shp_of_a_place_target_wants_its_whole_top_face():
    image, estimate = _wrist_view_of("blue")
    whole = locate_cube(image, "blue", source="wrist")
    assert whole.pixels >= 0.9 * _top_face_pixels(image, whole)  # an undisturbed look sees it all
    arm = _Arm({"wrist": _Camera(image)})
    seen = _run_bare(SearchPrecisely(arm, "blue", estimate, full_view=0.9))
    assert seen.status is SkillStatus.SUCCESS

    # the near third of the face hidden, as behind a cube held low in the hand
    rows = np.nonzero(np.any(_blue_mask(image), axis=1))[0]
    cut = rows.max() - (rows.max() - rows.min()) // 3
    hidden = dataclasses.replace(image, rgb=image.rgb.copy())
    hidden.rgb[cut:, :] = (60, 60, 60)
    arm = _Arm({"wrist": _Camera(hidden)})
    refused = _run_bare(SearchPrecisely(arm, "blue", estimate, full_view=0.9))
    assert refused.status is SkillStatus.FAILURE and "partly hidden" in refused.reason
    # without full_view the same look is taken, and its centre is off toward the part in view
    taken = _run_bare(SearchPrecisely(arm, "blue", estimate))
    assert taken.status is SkillStatus.SUCCESS
    assert np.hypot(*(taken.value.position[:2] - whole.position[:2])) > 0.005


def _blue_mask(image):
    from skills.perception import colour_mask

    return colour_mask(image.rgb, "blue")


def _run_bare(skill):
    skill.start()
    for _ in range(10):
        result = skill.step()
        if result.status is not SkillStatus.RUNNING:
            return result
    raise AssertionError("SHP did not finish")


def test_tl_carries_the_held_cube_up_and_across_above_a_taller_tower():
    from skills.pick_place import Grasp

    with CubeStackingWorld(2) as scene:
        red = locate_cube(scene.top_camera.capture(), "red")
        blue = locate_cube(scene.top_camera.capture(), "blue")
        assert _run(TransportEmpty(scene.arm, red), scene).status is SkillStatus.SUCCESS
        assert _run(Grasp(scene.arm, red), scene).status is SkillStatus.SUCCESS
        lifted_z = _tcp_z(scene)
        clear_top = 3 * CUBE_SIZE
        travel_z = clear_top + CUBE_SIZE / 2 + TRAVEL_CLEARANCE
        assert lifted_z < travel_z - 0.01  # G leaves the hand lower than the tower's top needs
        heights = []
        result = _run(TransportLoaded(scene.arm, "red", blue, clear_top=clear_top), scene,
                      each_step=lambda: heights.append(_tcp_z(scene)))
        assert result.status is SkillStatus.SUCCESS and scene.arm.gripper.finger_contact()
        risen = next(k for k, z in enumerate(heights) if z >= travel_z - 2e-3)
        assert min(heights[risen:]) >= travel_z - 3e-3  # across at the travel height, never lower
        end = scene.arm.forward_kinematics(scene.arm.joint_positions()).position
        assert end[2] == pytest.approx(travel_z, abs=3e-3)
        assert np.hypot(*(end[:2] - blue.position[:2])) < 3e-3
