"""Fault injection: each fault does what it says to a cube-stacking scene; the benchmark's classes."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pybullet as p
import pytest

from benchmarks.faults import classify, is_named, summarise
from scenes import faults as f
import scenes.worlds.cube_stacking as cube_stacking
from scenes.worlds.cube_stacking import CubeStackingWorld
from skills.errors import ConfigurationError
from skills.motion.joint import plan_joint_motion


@pytest.fixture
def scene():
    with CubeStackingWorld(3) as s:
        yield s


def xy(scene, colour):
    return scene.cube_pose(colour).position[:2].copy()


def fire(effect, scene):
    effect.apply(scene, f.SceneWatch(scene))


def test_knock_pushes_a_cube_sideways(scene):
    before = xy(scene, "red")
    fire(f.KnockCube("red", speed=0.5, bearing=0.0), scene)
    scene.world.run_for(0.5)
    moved = xy(scene, "red") - before
    assert moved[0] > 0.01 and abs(moved[1]) < moved[0]


def _asleep(scene, colours, steps=24):
    """Whether none of ``colours`` moved at all over ``steps`` physics steps (a sleeper is not integrated)."""
    poses = lambda: [p.getBasePositionAndOrientation(scene.cubes[c], physicsClientId=scene.world.client)
                     for c in colours]
    before = poses()
    scene.world.step(steps)
    return poses() == before


def _knock_after_rest(scene):
    """How far (x, y) a 0.5 m/s knock moves red that has rested 3 s (past the 2 s sleep timeout)."""
    scene.world.run_for(3.0)
    asleep = _asleep(scene, ["red"])
    before = xy(scene, "red")
    fire(f.KnockCube("red", speed=0.5, bearing=0.0), scene)
    scene.world.run_for(0.5)
    return xy(scene, "red") - before, asleep


def test_knock_pushes_a_cube_that_has_gone_to_sleep_as_far_as_an_awake_one(scene, monkeypatch):
    # cubes at rest sleep (CUBE_SLEEP_THRESHOLD); Bullet clears a sleeper's velocity on the step
    # that wakes it, so the knock is given again on the next step if it was lost
    moved, asleep = _knock_after_rest(scene)
    assert asleep  # the knock hits a sleeper
    monkeypatch.setattr(cube_stacking, "CUBE_SLEEP_THRESHOLD", None)  # the same scene, cubes never sleep
    with CubeStackingWorld(3) as awake_scene:
        awake_moved, awake_asleep = _knock_after_rest(awake_scene)
    assert not awake_asleep
    assert moved[0] > 0.01 and abs(moved[1]) < moved[0]
    assert np.linalg.norm(moved) == pytest.approx(np.linalg.norm(awake_moved), rel=0.05)


def test_a_cube_moved_from_under_a_sleeping_one_lets_it_fall(scene):
    # blue put on red by hand, left to sleep; then red is moved away: blue must fall to the table
    red = scene.cube_pose("red").position
    p.resetBasePositionAndOrientation(scene.cubes["blue"], [*red[:2], red[2] + scene.cube_size], [0, 0, 0, 1],
                                      physicsClientId=scene.world.client)
    scene.world.run_for(3.0)
    assert scene.cube_pose("blue").position[2] > scene.cube_size
    assert _asleep(scene, ["red", "blue"])  # both sleep: moved by hand, red would not wake them
    fire(f.MoveCube("red", offset=(0.0, 0.12)), scene)
    scene.world.run_for(1.0)
    assert scene.cube_pose("blue").position[2] < scene.cube_size  # on the table, not hanging in the air


def test_move_puts_a_cube_at_an_offset_and_remove_takes_it_out_of_view(scene):
    before = xy(scene, "green")
    fire(f.MoveCube("green", offset=(0.0, 0.04)), scene)
    scene.world.run_for(0.2)
    assert np.allclose(xy(scene, "green"), before + [0.0, 0.04], atol=2e-3)
    fire(f.RemoveCube("blue"), scene)
    scene.world.run_for(0.2)
    assert np.allclose(scene.cube_pose("blue").position, f.REMOVED_AT)
    blue = np.array([0.05, 0.15, 0.90]) * 255
    rgb = scene.top_camera.capture().rgb.reshape(-1, 3).astype(float)
    assert not np.any(np.linalg.norm(rgb - blue, axis=1) < 60)


def test_swap_exchanges_two_cubes(scene):
    red, green = xy(scene, "red"), xy(scene, "green")
    fire(f.SwapCubes("red", "green"), scene)
    assert np.allclose(xy(scene, "red"), green) and np.allclose(xy(scene, "green"), red)


def test_tip_leaves_a_cube_fallen_onto_a_side_away_from_its_spot(scene):
    before = xy(scene, "blue")
    fire(f.TipCube("blue"), scene)
    assert f.ground_truth_stack(scene, ["blue"])["stacked"] is False  # tilted on its edge
    scene.world.run_for(1.0)
    pose = scene.cube_pose("blue")
    assert abs(pose.position[2] - scene.cube_size / 2) < 0.003  # fell flat onto a face
    assert np.linalg.norm(pose.position[:2] - before) > 0.005


def test_zero_grip_friction_sets_both_pads_to_zero(scene):
    fire(f.ZeroGripFriction(), scene)
    for link in ("finger_left", "finger_right"):
        info = p.getDynamicsInfo(scene.arm.body, scene.arm.links[link], physicsClientId=scene.world.client)
        assert info[1] == 0.0


def test_dropped_tactile_samples_read_no_contact():
    inner = SimpleNamespace(finger_contact=lambda: True, width=lambda: 0.05)
    scene = SimpleNamespace(arm=SimpleNamespace(gripper=inner))
    f.DropTactileSamples(rate=1.0).apply(scene, None)
    assert scene.arm.gripper.finger_contact() is False and scene.arm.gripper.width() == 0.05
    f.DropTactileSamples(rate=0.0).apply(scene, None)  # a second, lossless layer
    assert scene.arm.gripper.finger_contact() is False
    with pytest.raises(ConfigurationError):
        f.DropTactileSamples(rate=1.5)


def test_dropped_stream_samples_never_reach_the_front_end():
    got = []
    stream = f.DropSamples(SimpleNamespace(push=lambda t, s: got.append(t) or [], reset=lambda: "reset"), 0.5, seed=1)
    for t in range(200):
        stream.push(float(t), np.zeros(3))
    assert len(got) + stream.dropped == 200 and 60 < stream.dropped < 140
    assert stream.reset() == "reset"


def test_delayed_frames_are_older_and_blank_frames_are_black_until_they_end(scene):
    fire(f.DelayFrames("top", frames=2), scene)
    stamps = []
    for _ in range(4):
        stamps.append(scene.arm.cameras["top"].capture().timestamp)
        scene.world.run_for(0.1)
    assert stamps[0] == stamps[1] == stamps[2] == 0.0 and math.isclose(stamps[3], 0.1, abs_tol=1e-6)
    fire(f.BlankFrames("wrist", seconds=0.2), scene)
    image = scene.arm.cameras["wrist"].capture()
    assert image.rgb.max() == 0 and np.all(image.depth == scene.wrist_camera.far)
    scene.world.run_for(0.25)
    assert scene.arm.cameras["wrist"].capture().rgb.max() > 0
    with pytest.raises(ConfigurationError, match="no camera"):
        fire(f.BlankFrames("side"), scene)


def test_a_held_joint_stays_put_while_the_others_follow_the_trajectory(scene):
    fire(f.HoldJoint(0), scene)
    q0 = scene.arm.joint_positions()
    goal = q0 + np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.3])
    traj = plan_joint_motion(q0, goal, scene.arm.limits)
    scene.arm.execute(traj)
    scene.world.run_for(traj.duration + 0.3)
    q = scene.arm.joint_positions()
    assert abs(q[0] - q0[0]) < 0.01 and abs(q[5] - goal[5]) < 0.01


def test_triggers_come_at_their_time_or_event():
    watch = SimpleNamespace(scene=SimpleNamespace(world=SimpleNamespace(time=0.0)), start_time=0.0,
                            counts={e: 0 for e in f.EVENTS})
    at, on = f.AtTime(1.0), f.OnEvent("grasp_closed", nth=2, delay=0.5)
    assert not at.due(watch) and not on.due(watch)
    watch.scene.world.time, watch.counts["grasp_closed"] = 1.0, 1
    assert at.due(watch) and not on.due(watch)
    watch.scene.world.time, watch.counts["grasp_closed"] = 2.0, 2
    assert not on.due(watch)  # the second grasp just began: half a second to go
    watch.scene.world.time = 2.5
    assert on.due(watch)
    with pytest.raises(ConfigurationError):
        f.OnEvent("sneezing")
    with pytest.raises(ConfigurationError):
        f.AtTime(float("nan"))


def test_ground_truth_sees_a_stack_only_when_it_stands(scene):
    size = scene.cube_size
    for level, colour in enumerate(["green", "red", "blue"]):
        f._place(scene, colour, (0.25, 0.0, size * (level + 0.5) + 1e-4))
    assert f.ground_truth_stack(scene, ["green", "red", "blue"]) == {"stacked": True, "why": ""}
    f._place(scene, "blue", (0.25, 0.02, size * 2.5 + 1e-4))
    verdict = f.ground_truth_stack(scene, ["green", "red", "blue"])
    assert not verdict["stacked"] and "blue" in verdict["why"]


def test_the_limit_monitor_counts_steps_beyond_the_limits():
    lim = SimpleNamespace(lower=np.array([-1.0]), upper=np.array([1.0]), max_velocity=np.array([1.0]),
                          max_acceleration=np.array([2.0]), max_jerk=np.array([10.0]))
    arm = SimpleNamespace(limits=lim, add_observer=lambda o: None)
    monitor = f.LimitMonitor(arm)
    fast = SimpleNamespace(at=lambda t: (np.array([0.0]), np.array([0.5]), np.array([3.0])),
                           jerk_at=lambda t: np.array([0.0]))
    monitor(f.MotionEvent("start", 0.0, fast))
    monitor(f.MotionEvent("step", 0.1, fast, positions=np.array([0.0]), velocities=np.array([0.5])))
    monitor(f.MotionEvent("step", 0.2, None, positions=np.array([1.5]), velocities=np.array([0.0])))
    monitor(f.MotionEvent("step", 0.3, None, positions=np.array([0.0]), velocities=np.array([0.5])))
    assert monitor.violations == {"position": 1, "velocity": 0, "acceleration": 1, "jerk": 0}
    assert monitor.steps == 3 and monitor.total == 2


def record(**fields):
    base = {"fault": "x", "success": False, "truth_stacked": False, "failure_reason": "", "timed_out": False,
            "hang": False, "error_type": None, "error_named": False, "limit_violations": 0,
            "steps_checked": 10, "fired_at_s": 1.0}
    return {**base, **fields}


@pytest.mark.parametrize("fields, expected", [
    ({"success": True, "truth_stacked": True}, "recovered"),
    ({"success": True, "truth_stacked": False}, "false_success"),
    ({"failure_reason": "G red: not held: the cube slipped out"}, "named_failure"),
    ({"failure_reason": "G red"}, "unnamed_failure"),          # where, not why
    ({"failure_reason": ""}, "unnamed_failure"),
    ({"timed_out": True, "failure_reason": "timed out after 150 s"}, "hang"),
    ({"hang": True}, "hang"),
    ({"error_type": "MotionError", "error_named": True, "failure_reason": "trajectory starts 0.2 rad away"},
     "named_failure"),
    ({"error_type": "KeyError", "failure_reason": "KeyError: 'x'"}, "unnamed_failure"),
])
def test_runs_are_classified_by_what_the_physics_and_the_reason_say(fields, expected):
    assert classify(record(**fields)) == expected


def test_the_summary_counts_every_class_and_the_violations():
    runs = [record(**fields) for fields in ({"success": True, "truth_stacked": True}, {"hang": True},
                                            {"failure_reason": "R: the cube fell"})]
    for r in runs:
        r["class"] = classify(r)
    runs[0]["limit_violations"] = 3
    s = summarise(runs)
    assert (s["runs"], s["recovered"], s["hangs"], s["named_failures"], s["false_successes"],
            s["unnamed_failures"], s["limit_violations"]) == (3, 1, 1, 1, 0, 0, 3)
    assert s["per_fault"]["x"]["runs"] == 3
    assert is_named("a: b") and not is_named("a:") and not is_named("")
