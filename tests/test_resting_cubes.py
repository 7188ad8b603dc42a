"""Cubes at rest sleep and cost the physics nothing; anything that comes near wakes them (issue 15, stop 14).

A standing tower's contacts never converge, so before this every step spent the solver's full
iterations on them (stop 13: six cubes as one tower 484 us a step, on the table 117; README "Tasks",
stop 14's table: awake -> asleep 84 -> 35 us on the table, 284 -> 33 us for a tower).  The world now lets a
cube that has moved slower than ``CUBE_SLEEP_THRESHOLD`` for ``CUBE_SLEEP_TIMEOUT`` (0.5 s since stop
15; Bullet's own timeout, 2 s, before) go to sleep (an asleep body is not integrated: its pose stays
bit for bit the same from step to step).  These tests pin both halves: a tower left alone sleeps,
and a sleeping tower still answers a push.
"""

import numpy as np
import pybullet as p
import pytest

import scenes.worlds.cube_stacking as cube_stacking
from scenes.worlds.cube_stacking import CUBE_SIZE, CubeStackingWorld

#: a spot on the table away from the arm (its links' bounding boxes overlap no cube there)
AWAY = (0.10, -0.25)


def _tower(scene, colours, xy=AWAY):
    client = scene.world.client
    for level, colour in enumerate(colours):
        p.resetBasePositionAndOrientation(scene.cubes[colour], (*xy, CUBE_SIZE / 2 + level * CUBE_SIZE),
                                          (0, 0, 0, 1), physicsClientId=client)


def _poses(scene, colours):
    return [p.getBasePositionAndOrientation(scene.cubes[c], physicsClientId=scene.world.client) for c in colours]


def _asleep(scene, colours, steps=24):
    """Whether none of ``colours`` moved at all over ``steps`` physics steps."""
    before = _poses(scene, colours)
    scene.world.step(steps)
    return _poses(scene, colours) == before


def test_a_tower_left_alone_goes_to_sleep_after_the_timeout_and_stands_where_it_stood():
    assert cube_stacking.CUBE_SLEEP_TIMEOUT == 0.5
    with CubeStackingWorld(11, cubes=6) as scene:
        colours = list(scene.cubes)
        _tower(scene, colours)
        scene.world.run_for(0.25)
        assert not _asleep(scene, colours)  # still settling, inside the world's 0.5 s timeout
        scene.world.run_for(1.0)
        assert _asleep(scene, colours)  # long before Bullet's own 2 s
        top = np.array(_poses(scene, colours)[-1][0])
        np.testing.assert_allclose(top, [*AWAY, CUBE_SIZE / 2 + 5 * CUBE_SIZE], atol=1e-3)


def test_with_bullets_own_timeout_the_same_tower_is_still_solved_after_one_and_a_quarter_seconds(monkeypatch):
    # what the world's shorter wait (stop 15) removes: Bullet sleeps a resting cube only after 2 s
    monkeypatch.setattr(cube_stacking, "CUBE_SLEEP_TIMEOUT", None)
    with CubeStackingWorld(11, cubes=6) as scene:
        colours = list(scene.cubes)
        _tower(scene, colours)
        scene.world.run_for(1.25)
        assert not _asleep(scene, colours)
        scene.world.run_for(2.25)
        assert _asleep(scene, colours)


def test_a_cube_is_put_to_sleep_only_after_resting_the_whole_timeout(monkeypatch):
    # the timer restarts whenever the cube moves faster than the threshold: a cube pushed along
    # the table every 0.4 s (less than the 0.5 s timeout) is never put to sleep while it is pushed
    with CubeStackingWorld(11, cubes=3) as scene:
        client = scene.world.client
        body = scene.cubes["green"]
        scene.move_cube("green", (0.10, -0.25, CUBE_SIZE / 2))
        slept = []
        real = p.changeDynamics

        def spy(b, link, **kw):
            if b == body and kw.get("activationState") == p.ACTIVATION_STATE_SLEEP:
                slept.append(scene.world.time)
            return real(b, link, **kw)

        monkeypatch.setattr(cube_stacking.p, "changeDynamics", spy)
        scene.world.run_for(1.0)  # it settles and is put to sleep
        assert len(slept) == 1
        for _ in range(4):
            p.resetBaseVelocity(body, [0.05, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=client)
            scene.wake_cubes()
            scene.world.run_for(0.4)
        assert len(slept) == 1
        scene.world.run_for(1.0)
        assert len(slept) == 2


def test_without_sleeping_the_same_tower_never_comes_to_rest_in_the_solver(monkeypatch):
    # what the speed-up removes: the tower's contacts keep moving it by tiny amounts every step
    monkeypatch.setattr(cube_stacking, "CUBE_SLEEP_THRESHOLD", None)
    with CubeStackingWorld(11, cubes=6) as scene:
        colours = list(scene.cubes)
        _tower(scene, colours)
        scene.world.run_for(3.5)
        assert not _asleep(scene, colours)


def _knock(scene, tower, thrown):
    """Throw ``thrown`` at the top of ``tower`` (1 cm beside it, 3 m/s); the top's pose before and after."""
    client = scene.world.client
    top_before = np.array(_poses(scene, tower)[-1][0])
    # the thrown cube alone is woken (moved by hand, it would keep still asleep) and given a step to
    # wake in (Bullet clears a waking sleeper's velocity on that step); the tower sleeps on
    p.changeDynamics(scene.cubes[thrown], -1, activationState=p.ACTIVATION_STATE_WAKE_UP, physicsClientId=client)
    scene.world.step(1)
    start = top_before + np.array([0.0, CUBE_SIZE + 0.01, 0.0])
    p.resetBasePositionAndOrientation(scene.cubes[thrown], start.tolist(), (0, 0, 0, 1), physicsClientId=client)
    p.resetBaseVelocity(scene.cubes[thrown], [0.0, -3.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=client)
    scene.world.run_for(1.0)
    return top_before, np.array(_poses(scene, tower)[-1][0])


@pytest.mark.parametrize("sleeping", [True, False])
def test_a_sleeping_tower_is_woken_by_a_cube_thrown_at_it_and_knocked_as_an_awake_one(sleeping, monkeypatch):
    if not sleeping:
        monkeypatch.setattr(cube_stacking, "CUBE_SLEEP_THRESHOLD", None)
    with CubeStackingWorld(11, cubes=6) as scene:
        colours = list(scene.cubes)
        tower, thrown = colours[:3], colours[3]
        _tower(scene, tower)
        scene.world.run_for(3.5)
        assert _asleep(scene, tower) == sleeping
        before, after = _knock(scene, tower, thrown)
        # the top cube is knocked off its tower (an immovable sleeper would not have moved)
        assert np.hypot(*(after[:2] - before[:2])) > CUBE_SIZE / 2


def test_a_cube_held_still_for_longer_than_the_timeout_still_goes_where_the_hand_goes(cube_world):
    # the hand is never asleep (only cubes may sleep), and a cube it touches shares its island
    from skills.base import SkillStatus
    from skills.perception import locate_cube
    from skills.pick_place import Grasp, TransportEmpty, TransportLoaded

    scene = cube_world(seed=2)
    red = locate_cube(scene.top_camera.capture(), "red")
    blue = locate_cube(scene.top_camera.capture(), "blue")

    def run(skill):
        skill.start()
        while (result := skill.step()).status is SkillStatus.RUNNING:
            scene.world.step(4)
        assert result.status is SkillStatus.SUCCESS, result.reason

    run(TransportEmpty(scene.arm, red))
    run(Grasp(scene.arm, red))
    scene.world.run_for(3.0)  # the hand holds red still, longer than the world's 0.5 s sleep timeout (and Bullet's 2 s)
    run(TransportLoaded(scene.arm, "red", blue))
    held = scene.cube_pose("red").position
    hand = scene.arm.forward_kinematics(scene.arm.joint_positions()).position
    assert scene.arm.gripper.finger_contact()
    assert held[2] > 2 * CUBE_SIZE  # carried up over blue, not left on the table
    assert np.hypot(*(held[:2] - hand[:2])) < 0.01


@pytest.mark.parametrize("woken", [True, False])
def test_a_sleeper_moved_with_move_cube_lets_the_cube_on_it_fall_and_one_moved_by_a_bare_reset_does_not(woken):
    with CubeStackingWorld(3) as scene:
        _tower(scene, ["red", "blue"])
        scene.world.run_for(3.0)
        assert _asleep(scene, ["red", "blue"])
        away = (AWAY[0], AWAY[1] + 0.12, CUBE_SIZE / 2)
        if woken:
            scene.move_cube("red", away)
        else:  # what move_cube does without waking the cubes first
            p.resetBasePositionAndOrientation(scene.cubes["red"], away, (0, 0, 0, 1), physicsClientId=scene.world.client)
        scene.world.run_for(1.0)
        assert np.allclose(scene.cube_pose("red").position, away, atol=2e-3)
        fallen = scene.cube_pose("blue").position[2] < CUBE_SIZE
        assert fallen == woken  # a bare reset leaves blue hanging where red held it up
