"""The kit's simulated scenes start a PyBullet client and close it, even when the test fails."""

import numpy as np
import pybullet as p
import pytest
from py_trees.common import Status

from planners.compile import bind, make_node
from therblig.testing import blackboard_value
from therblig.testing.scenes import cube_world, surgical_scene, teleop_arena, tick_in_simulation

pytestmark = pytest.mark.simulation


def test_the_cube_world_is_closed_after_the_block_even_when_it_raises():
    with pytest.raises(RuntimeError, match="the test failed"):
        with cube_world(seed=1) as scene:
            client = scene.world.client
            assert p.isConnected(client)
            raise RuntimeError("the test failed")
    assert not p.isConnected(client)


def test_the_cube_world_fixture_gives_seeded_scenes(cube_world):
    a, b, c = cube_world(seed=5), cube_world(seed=5), cube_world(seed=6)
    red = [s.cube_pose("red").position for s in (a, b, c)]
    np.testing.assert_allclose(red[0], red[1])
    assert np.linalg.norm(red[0] - red[2]) > 1e-3
    assert len({s.world.client for s in (a, b, c)}) == 3


def test_a_search_in_the_cube_world_finds_the_cube(cube_world):
    scene = cube_world(seed=2)
    tree = bind(make_node("Search", "SH blue", colour="blue", estimate="{cubes/blue}"), scene.arm)
    took = tick_in_simulation(tree, scene.world, Status.SUCCESS, seconds=5.0)
    assert took < 5.0
    found = blackboard_value("cubes/blue").position
    assert np.linalg.norm(found[:2] - scene.cube_pose("blue").position[:2]) < 0.01


def test_tick_in_simulation_reports_a_tree_that_ends_otherwise(cube_world):
    scene = cube_world(seed=2)
    tree = bind(make_node("Search", "SH blue", colour="blue", estimate="{cubes/blue}"), scene.arm)
    with pytest.raises(AssertionError, match="'SH blue' ended SUCCESS after .* expected FAILURE"):
        tick_in_simulation(tree, scene.world, Status.FAILURE, seconds=5.0)


def test_the_teleop_arena_has_walls_around_a_base_at_rest(teleop_arena):
    assert len(teleop_arena.arena.walls) == 4 and teleop_arena.arena.inside(0.0, 0.0)
    pose = teleop_arena.base.pose()
    assert (pose.x, pose.y) == pytest.approx((0.0, 0.0), abs=1e-6)
    assert p.isConnected(teleop_arena.world.client)


def test_the_teleop_arena_and_the_surgical_scene_close_their_clients():
    with teleop_arena() as arena:
        first = arena.world.client
    with surgical_scene() as scene:
        second = scene.world.client
        assert scene.rig.field_of_view() > 0 and "floor" in scene.abdomen.bodies
    assert not p.isConnected(first) and not p.isConnected(second)


def test_an_unknown_view_is_refused_before_the_simulator_starts():
    from skills.errors import ConfigurationError

    with pytest.raises(ConfigurationError, match="unknown view 'side'"):
        with surgical_scene(start_view="side"):
            pass
