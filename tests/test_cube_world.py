"""The cube-stacking world: seeded layout, reachability, calibrated cameras, a physical grasp."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from scenes.robots.kinematics import pose_from_matrix
from scenes.worlds import CubeStackingWorld
from scenes.worlds.cube_stacking import MIN_CUBE_DISTANCE, PLACEMENT_RADIUS
from skills.errors import ConfigurationError
from benchmarks.quintic import QuinticSegment
from skills.motion.trajectory import JointTrajectory
from skills.robot import Camera, Pose


def quintic_motion(q0, q1, duration):
    """A rest-to-rest quintic joint trajectory (the motion module's baseline piece)."""
    return JointTrajectory([QuinticSegment(np.asarray(q0, float), np.asarray(q1, float), duration)])


def tool_down(position, yaw: float) -> Pose:
    """TCP pose with the gripper pointing straight down, jaws closing across the yawed cube."""
    c, s = math.cos(yaw), math.sin(yaw)
    t = np.eye(4)
    t[:3, :3] = [[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]]
    t[:3, 3] = position
    return pose_from_matrix(t)


def move_to(scene, pose: Pose, duration: float) -> None:
    arm = scene.arm
    q0 = arm.joint_positions()
    arm.execute(quintic_motion(q0, arm.inverse_kinematics(pose, q0), duration))
    while arm.is_executing():
        scene.world.step()
    scene.world.run_for(0.05)


def cube_yaw(scene, colour: str) -> float:
    m = scene.cube_pose(colour).matrix()
    return math.atan2(m[1, 0], m[0, 0])


@pytest.fixture(scope="module")
def scene():
    with CubeStackingWorld(seed=5) as world:
        yield world


def test_the_same_seed_builds_the_same_world_and_another_seed_another():
    with CubeStackingWorld(seed=5) as a, CubeStackingWorld(seed=5) as b, CubeStackingWorld(seed=6) as c:
        for colour in a.cubes:
            assert np.array_equal(a.cube_pose(colour).position, b.cube_pose(colour).position)
            assert np.array_equal(a.cube_pose(colour).orientation, b.cube_pose(colour).orientation)
        assert not np.allclose(a.cube_pose("red").position, c.cube_pose("red").position)


@pytest.mark.parametrize("seed", range(8))
def test_cubes_lie_apart_on_the_table_and_every_one_can_carry_a_stack(seed):
    with CubeStackingWorld(seed) as scene:
        assert set(scene.cubes) == {"green", "red", "blue"}
        centres = {c: scene.cube_pose(c).position for c in scene.cubes}
        for colour, centre in centres.items():
            assert centre[2] == pytest.approx(scene.cube_size / 2, abs=1e-6)
            assert PLACEMENT_RADIUS[0] <= np.hypot(*centre[:2]) <= PLACEMENT_RADIUS[1]
            assert centre[0] > 0.0  # in front of the arm
            for other, other_centre in centres.items():
                if other != colour:
                    assert np.linalg.norm(centre[:2] - other_centre[:2]) >= MIN_CUBE_DISTANCE
            # grasp height, the top of a three-cube stack and an approach above it, from home
            yaw = cube_yaw(scene, colour)
            for height in (0.0, 2 * scene.cube_size, 2 * scene.cube_size + 0.12):
                q = scene.arm.inverse_kinematics(tool_down(centre + [0, 0, height], yaw), scene.home_q)
                assert scene.arm.limits.contains(q)
        # at home the arm leaves the top camera a clear view of every cube
        image = scene.top_camera.capture()
        for colour, rgb in scene.colours.items():
            u, v = scene.top_camera.project([centres[colour] + [0, 0, scene.cube_size / 2]])[0]
            assert int(np.argmax(image.rgb[int(round(v)), int(round(u))])) == int(np.argmax(rgb))


@pytest.mark.parametrize("seed", [0, 4, 9])
def test_ik_answers_stay_on_one_branch_along_descents_and_transports(seed):
    with CubeStackingWorld(seed) as scene:
        arm, size = scene.arm, scene.cube_size
        colours = list(scene.cubes)
        q = scene.home_q
        for picked, target in zip(colours, colours[1:] + colours[:1]):
            a, b = scene.cube_pose(picked).position, scene.cube_pose(target).position
            yaw_a, yaw_b = cube_yaw(scene, picked), cube_yaw(scene, target)
            q = arm.inverse_kinematics(tool_down(a + [0, 0, 0.12], yaw_a), q)
            # descend, lift, carry to above the target at the top of a 3-stack, descend onto it
            path = [tool_down(a + [0, 0, h], yaw_a) for h in np.linspace(0.12, 0.0, 13)]
            path += [tool_down(a + [0, 0, h], yaw_a) for h in np.linspace(0.0, 0.22, 23)]
            top = 2 * size + 0.1
            path += [tool_down(a + s * (b - a) + [0, 0, 0.22 + s * (top - 0.22)], yaw_a + s * (yaw_b - yaw_a))
                     for s in np.linspace(0.0, 1.0, 31)]
            path += [tool_down(b + [0, 0, h], yaw_b) for h in np.linspace(top, 2 * size, 11)]
            for pose in path:
                q_next = arm.inverse_kinematics(pose, q)
                assert np.max(np.abs(q_next - q)) < 0.25, f"IK jumped between neighbouring poses at {pose.position}"
                q = q_next


def test_an_unknown_colour_is_refused_naming_the_valid_ones(scene):
    with pytest.raises(ConfigurationError, match="green, red, blue"):
        scene.cube_pose("purple")


def test_the_top_camera_back_projects_a_cube_top_onto_the_ground_truth(scene):
    camera = scene.arm.cameras["top"]
    assert isinstance(camera, Camera) and camera is scene.top_camera
    image = camera.capture()
    assert image.rgb.shape == (200, 200, 3) and image.rgb.dtype == np.uint8
    assert image.depth.shape == (200, 200)
    for colour, rgb in scene.colours.items():
        top = scene.cube_pose(colour).position + [0.0, 0.0, scene.cube_size / 2]
        u, v = camera.project([top])[0]
        pixel = image.rgb[int(round(v)), int(round(u))].astype(float)
        assert int(np.argmax(pixel)) == int(np.argmax(rgb))  # the image is not flipped
        point = image.backproject(u, v)[0]
        assert np.linalg.norm(point - top) < 0.003
    # the table far from every cube reads the table's depth
    corner = image.backproject(5, 5)[0]
    assert corner[2] == pytest.approx(0.0, abs=0.003)


def test_colour_blobs_in_the_top_image_centre_on_the_cubes(scene):
    image = scene.top_camera.capture()
    rgb = image.rgb.astype(int)
    for colour, reference in scene.colours.items():
        k = int(np.argmax(reference))
        others = [i for i in range(3) if i != k]
        mask = (rgb[:, :, k] > 80) & (rgb[:, :, k] > 2 * rgb[:, :, others].max(axis=2))
        top_face = mask & (image.depth < image.depth[mask].min() + 0.003)  # not the sides
        v, u = np.nonzero(top_face)
        centre = image.backproject(u.mean(), v.mean())[0]
        truth = scene.cube_pose(colour).position
        assert np.linalg.norm(centre[:2] - truth[:2]) < 0.002


def test_a_friction_grasp_lifts_and_carries_the_cube(scene):
    colour = "green"
    centre = scene.cube_pose(colour).position
    yaw = cube_yaw(scene, colour)
    gripper = scene.arm.gripper
    move_to(scene, tool_down(centre + [0, 0, 0.12], yaw), 2.0)
    # the wrist camera sees the cube below, where its extrinsics say it is
    wrist = scene.arm.cameras["wrist"].capture()
    top = centre + [0.0, 0.0, scene.cube_size / 2]
    u, v = scene.wrist_camera.project([top])[0]
    assert 0 <= u < wrist.intrinsics.width and 0 <= v < wrist.intrinsics.height
    assert int(np.argmax(wrist.rgb[int(round(v)), int(round(u))])) == 1  # green
    assert np.linalg.norm(wrist.backproject(u, v)[0] - top) < 0.003

    move_to(scene, tool_down(centre, yaw), 1.0)
    gripper.close()
    assert gripper.is_moving()
    while gripper.is_moving():
        scene.world.step()
    assert gripper.finger_contact()
    assert gripper.width() == pytest.approx(scene.cube_size, abs=1e-3)

    move_to(scene, tool_down(centre + [0, 0, 0.10], yaw), 1.0)
    lifted = scene.cube_pose(colour).position
    assert lifted[2] - centre[2] == pytest.approx(0.10, abs=0.003)
    assert gripper.finger_contact()

    # transport 0.3 m sideways, peaking at 0.3 m/s (quintic: peak = 1.875 * mean speed)
    goal = np.array([0.05, 0.30 if centre[1] < 0 else -0.30, lifted[2]])
    start = scene.arm.forward_kinematics(scene.arm.joint_positions()).position
    move_to(scene, tool_down(goal, yaw), 1.875 * np.linalg.norm(goal - start) / 0.3)
    tcp = scene.arm.forward_kinematics(scene.arm.joint_positions()).position
    assert np.linalg.norm(scene.cube_pose(colour).position - tcp) < 0.004  # held, barely creeping
    assert gripper.finger_contact()

    gripper.open()
    while gripper.is_moving():
        scene.world.step()
    scene.world.run_for(0.5)
    assert not gripper.finger_contact()
    assert scene.cube_pose(colour).position[2] == pytest.approx(scene.cube_size / 2, abs=1e-3)  # dropped


def test_closing_on_nothing_reports_no_contact_and_a_shut_jaw(scene):
    gripper = scene.arm.gripper
    move_to(scene, tool_down([0.15, 0.15, 0.25], 0.0), 1.0)
    gripper.close()
    while gripper.is_moving():
        scene.world.step()
    assert not gripper.finger_contact()
    assert gripper.width() < 1e-3
    gripper.open()
    while gripper.is_moving():
        scene.world.step()
    assert gripper.width() == pytest.approx(gripper.max_width, abs=1e-3)


def test_snapshot_writes_an_oblique_png(scene, tmp_path):
    path = scene.snapshot_png(str(tmp_path / "scene.png"))
    with Image.open(path) as picture:
        assert picture.size == (480, 360)
        pixels = np.asarray(picture.convert("RGB"))
    assert pixels.std() > 10  # there is something in it, not a blank frame
