"""A cube knocked off the stack while the next one is carried is noticed, and the tower rebuilt (physics).

Order blue, green, red on seed 3: while red is carried to green (TL red->green), green is moved off
blue onto the table.  Red must not be released onto the displaced green: it goes back to where it
was picked, the repair finds level 1 broken, puts green on blue again, then red on green.
"""

import numpy as np
import pybullet as p
import pytest
from py_trees.common import Status

from behaviours.pick_place import Release
from planners.compile import compile as compile_program, placements
from planners.therbligs import order_to_therbligs
from scenes.scenarios.cube_stacking import run_program
from scenes.worlds.cube_stacking import CubeStackingWorld
from skills.pick_place import SearchClear, TransportEmpty
from skills.base import SkillStatus
from skills.perception import CubeEstimate

ORDER = ["blue", "green", "red"]


@pytest.mark.parametrize("spot, why", [
    ((0.20, 0.15), "SHP green: green cube not visible to the wrist camera"),  # far: out of the wrist's view
    ((0.224, -0.16), "green at level 1 on blue?: green is not at level 1"),   # beside blue: seen on the table
])
def test_green_knocked_off_blue_while_red_is_carried_is_found_and_the_tower_rebuilt(spot, why):
    with CubeStackingWorld(3) as scene:
        root = compile_program(order_to_therbligs(ORDER))
        nodes = {n.name: n for n in root.iterate()}
        carry, put_back, build = nodes["TL red->green"], nodes["put red back"], nodes["build (up to 2 repairs)"]
        releases = [n for n in root.iterate() if isinstance(n, Release)]
        seen = {"knocked": None, "red_at_put_back": None, "released": {n.name: 0 for n in releases}}
        last = {n.name: n.status for n in releases}

        def knock(world):
            # Mid-transport of red, green leaves the top of blue for a spot on the table.
            if seen["knocked"] is None and carry.status == Status.RUNNING and scene.arm.is_executing():
                seen["knocked"] = scene.cube_pose("green").position - scene.cube_pose("blue").position
                p.resetBasePositionAndOrientation(scene.cubes["green"], [*spot, scene.cube_size / 2],
                                                  [0, 0, 0, 1], physicsClientId=world.client)
            # the put-back finished (BT.CPP resets a finished decorator child to IDLE: read its last poll)
            done = put_back.last_result is not None and put_back.last_result.status == SkillStatus.SUCCESS
            if seen["red_at_put_back"] is None and done:
                seen["red_at_put_back"] = scene.cube_pose("red").position
            for n in releases:
                if n.status == Status.SUCCESS and last[n.name] != Status.SUCCESS:
                    seen["released"][n.name] += 1
                last[n.name] = n.status

        scene.world.add_step_callback(knock)
        start_red = scene.cube_pose("red").position
        result = run_program(scene, root, ORDER)
    # the disturbance really happened: green stood on blue when it was moved away mid-transport
    assert seen["knocked"] is not None
    assert abs(seen["knocked"][2] - scene.cube_size) < 0.005 and np.hypot(*seen["knocked"][:2]) < 0.01
    # red was not released onto the displaced green: it went back to the table where it was picked
    assert seen["red_at_put_back"] is not None
    assert np.linalg.norm(seen["red_at_put_back"][:2] - start_red[:2]) < 0.01
    assert abs(seen["red_at_put_back"][2] - scene.cube_size / 2) < 0.005
    # one repair, which said why: green on blue placed twice, red on green once
    assert build.failures == 1 and why in build.last_failure
    assert seen["released"] == {"R green on blue": 2, "R red on green": 1}
    assert result.success, result.failure_reason
    assert result.observed_order == ORDER and result.tree_status == "SUCCESS"
    assert placements(root) == [("green", "blue"), ("red", "green")]  # the put-back is not a placement


def _run_skill(scene, skill, seconds=20.0):
    skill.start()
    deadline = scene.world.time + seconds
    while scene.world.time < deadline:
        result = skill.step()
        if result.status.value != "running":
            return result
        scene.world.step(4)
    raise AssertionError(f"{type(skill).__name__} still running")


def test_search_clear_moves_the_arm_out_of_the_cameras_view_and_never_answers_from_memory():
    with CubeStackingWorld(2) as scene:
        truth = scene.cube_pose("red").position
        over_red = CubeEstimate("red", truth, 0.0, "top")
        assert _run_skill(scene, TransportEmpty(scene.arm, over_red)).status.value == "success"
        # the hand over red hides it from the top camera; the wrist camera sees it from there
        looked = _run_skill(scene, SearchClear(scene.arm, "red", park=scene.home_q))
        assert looked.status.value == "success" and looked.value.source == "wrist"
        assert np.linalg.norm(looked.value.position - truth) < 0.005
        # with the top camera alone it must move the arm away and look again
        skill = SearchClear(scene.arm, "red", park=scene.home_q, cameras=("top",))
        looked = _run_skill(scene, skill)
        assert skill.parked and ("hidden" in looked.reason or "not visible" in looked.reason)
        assert looked.status.value == "success" and looked.value.source == "top"
        assert np.linalg.norm(looked.value.position - truth) < 0.006
        np.testing.assert_allclose(scene.arm.joint_positions(), scene.home_q, atol=2e-3)
        # a cube that is nowhere to be seen is a failure, not a remembered estimate
        p.resetBasePositionAndOrientation(scene.cubes["red"], [2.0, 2.0, -1.0], [0, 0, 0, 1],
                                          physicsClientId=scene.world.client)
        gone = _run_skill(scene, SearchClear(scene.arm, "red", park=scene.home_q))
        assert gone.status.value == "failure" and "not visible" in gone.reason
