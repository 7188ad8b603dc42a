"""The simulated UR3: PyBullet model vs DH kinematics, inverse kinematics, limits, trajectory following."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from scenes.robots.dh import DHChain, DHJoint, urdf_file, urdf_from_dh
from scenes.robots.ur3 import GRIPPER, UR3_DH, ur3_limits
from scenes.robots.ur3 import UR3_IK
from scenes.sim.arm import PyBulletArm
from scenes.sim.world import World
from skills.errors import ConfigurationError, MotionError, UnreachableError
from benchmarks.quintic import QuinticSegment
from skills.motion.trajectory import JointTrajectory
from skills.robot import Arm, Gripper, Pose


def quintic_motion(q0, q1, duration):
    """A rest-to-rest quintic joint trajectory (the motion module's baseline piece)."""
    return JointTrajectory([QuinticSegment(np.asarray(q0, float), np.asarray(q1, float), duration)])


@pytest.fixture(scope="module")
def arm():
    world = World()
    yield PyBulletArm(world, base_pose=Pose([0.1, -0.2, 0.05], [0.0, 0.0, math.sin(0.35), math.cos(0.35)]))
    world.close()


def _rotation_angle(r_a: np.ndarray, r_b: np.ndarray) -> float:
    return math.acos(max(-1.0, min(1.0, (np.trace(r_a.T @ r_b) - 1.0) / 2.0)))


def test_the_simulated_arm_implements_the_robot_interface(arm):
    assert isinstance(arm, Arm)
    assert isinstance(arm.gripper, Gripper)
    assert len(arm.joint_names) == arm.limits.dof == 6


def test_pybullet_model_matches_dh_forward_kinematics_at_100_random_configurations(arm):
    rng = np.random.default_rng(7)
    worst_position = worst_angle = worst_flange = 0.0
    for _ in range(100):
        q = rng.uniform(arm.limits.lower, arm.limits.upper)
        for idx, value in zip(arm.joint_indices, q):
            p.resetJointState(arm.body, idx, float(value), physicsClientId=arm.world.client)
        simulated = arm.link_pose("tcp").matrix()
        analytic = arm.forward_kinematics(q).matrix()
        worst_position = max(worst_position, float(np.linalg.norm(simulated[:3, 3] - analytic[:3, 3])))
        worst_angle = max(worst_angle, _rotation_angle(simulated[:3, :3], analytic[:3, :3]))
        flange = arm.link_pose("flange").matrix()
        worst_flange = max(worst_flange, float(np.linalg.norm(flange[:3, 3] - arm.chain.flange(q)[:3, 3])))
    assert worst_position < 1e-6
    assert worst_flange < 1e-6
    assert worst_angle < 1e-5


def test_the_tcp_lies_midway_between_the_finger_pads(arm):
    q = np.zeros(6)
    for idx in arm.joint_indices:
        p.resetJointState(arm.body, idx, 0.0, physicsClientId=arm.world.client)
    arm.gripper.reset(0.06)
    left, right = arm.link_pose("finger_left").position, arm.link_pose("finger_right").position
    tcp = arm.forward_kinematics(q).matrix()
    # the finger frames sit on their pads at the palm; the TCP is on their midline, further out
    mid_in_tcp = np.linalg.inv(tcp) @ np.r_[(left + right) / 2, 1.0]
    assert np.allclose(mid_in_tcp[:2], 0.0, atol=1e-6)
    assert mid_in_tcp[2] == pytest.approx(-(GRIPPER.finger_size[2] - GRIPPER.tcp_above_tip), abs=1e-6)
    assert np.linalg.norm(left - right) == pytest.approx(0.06, abs=1e-6)
    arm.gripper.reset(GRIPPER.max_width)


def test_inverse_kinematics_round_trips_within_tolerance_and_limits(arm):
    rng = np.random.default_rng(11)
    for _ in range(40):
        q = rng.uniform(-math.pi, math.pi, 6)
        target = arm.forward_kinematics(q)
        solution = arm.inverse_kinematics(target, seed=q + rng.normal(0.0, 0.2, 6))
        reached = arm.forward_kinematics(solution).matrix()
        assert arm.limits.contains(solution)
        assert np.linalg.norm(reached[:3, 3] - target.position) <= UR3_IK.position_tolerance
        assert _rotation_angle(reached[:3, :3], target.matrix()[:3, :3]) <= UR3_IK.orientation_tolerance


def test_inverse_kinematics_prefers_the_solution_next_to_the_seed(arm):
    q = np.array([0.4, -1.9, -1.2, 1.0, -1.57, 0.3])
    solution = arm.inverse_kinematics(arm.forward_kinematics(q), seed=q + 0.05)
    assert np.max(np.abs(solution - q)) < 1e-3
    # a seed a whole turn away on joint 6 gets that alias, not the one at 0.3 rad
    seed = q.copy()
    seed[5] -= 2 * math.pi
    solution = arm.inverse_kinematics(arm.forward_kinematics(q), seed=seed)
    assert solution[5] == pytest.approx(q[5] - 2 * math.pi, abs=1e-3)


def test_inverse_kinematics_refuses_a_pose_out_of_reach(arm):
    far = Pose(arm.base_pose.position + np.array([0.9, 0.0, 0.2]))
    with pytest.raises(UnreachableError, match="reach"):
        arm.inverse_kinematics(far)
    with pytest.raises(ConfigurationError):
        arm.inverse_kinematics(far, seed=np.zeros(4))


def test_limits_are_the_published_ur3_figures():
    limits = ur3_limits()
    assert np.allclose(limits.lower, -2 * math.pi) and np.allclose(limits.upper, 2 * math.pi)
    assert np.allclose(limits.max_velocity, np.radians([180, 180, 180, 360, 360, 360]))
    assert np.allclose(limits.max_acceleration, 5.0) and np.allclose(limits.max_jerk, 50.0)
    assert [row[0] for row in UR3_DH] == [0.0, -0.24365, -0.21325, 0.0, 0.0, 0.0]
    assert [row[1] for row in UR3_DH] == [0.1519, 0.0, 0.0, 0.11235, 0.08535, 0.0819]


def test_the_dh_generator_is_generic_a_barrett_wam_table_matches_too():
    # Barrett WAM, Spong DH (shared/facts/robots.md): 7 joints, offsets along z and x.
    rows = [(0, -math.pi / 2, 0), (0, math.pi / 2, 0), (0.045, -math.pi / 2, 0.55), (-0.045, math.pi / 2, 0),
            (0, -math.pi / 2, 0.3), (0, math.pi / 2, 0), (0, 0, 0.06)]
    chain = DHChain([DHJoint(a=a, d=d, alpha=alpha, lower=-3.0, upper=3.0) for a, alpha, d in rows])
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(urdf_file(urdf_from_dh("wam", chain), stem="wam-test"), useFixedBase=True,
                          physicsClientId=client)
        tcp = [i for i in range(p.getNumJoints(body, physicsClientId=client))
               if p.getJointInfo(body, i, physicsClientId=client)[12] == b"tcp"][0]
        rng = np.random.default_rng(3)
        for _ in range(20):
            q = rng.uniform(-3.0, 3.0, 7)
            for i, value in enumerate(q):
                p.resetJointState(body, i, float(value), physicsClientId=client)
            s = p.getLinkState(body, tcp, computeForwardKinematics=True, physicsClientId=client)
            assert np.linalg.norm(np.array(s[4]) - chain.tcp(q)[:3, 3]) < 1e-6
    finally:
        p.disconnect(client)


# -- trajectory following -------------------------------------------------------------------
@pytest.fixture()
def fresh_arm():
    world = World()
    yield PyBulletArm(world, initial_positions=[0.0, -1.6, -1.2, -1.0, 1.57, 0.0])
    world.close()


def test_execute_is_non_blocking_and_tracks_the_trajectory_at_every_step(fresh_arm):
    arm = fresh_arm
    q0 = arm.joint_positions()
    # peak speed of a quintic is 1.875 * distance / duration: 0.9 of the joint 1 limit (pi rad/s)
    q1 = q0 + np.array([0.9 * math.pi * 1.0 / 1.875, 0.5, -0.6, 0.8, 0.4, -1.0])
    trajectory = quintic_motion(q0, q1, 1.0)
    recorder = arm.record()
    start = arm.time()
    arm.execute(trajectory)
    assert arm.is_executing() and arm.time() == start  # returned at once, nothing simulated
    while arm.is_executing():
        arm.world.step()
    arm.world.run_for(0.2)
    recorder.stop()
    t, q, qd = recorder.times, recorder.positions, recorder.velocities
    assert len(t) == arm.world.steps + 1 - int(round(start / arm.world.timestep))
    expected = np.array([trajectory.at(ti - start)[0] for ti in t])
    assert np.max(np.abs(q - expected)) < 1e-4  # rad, at every step
    assert np.all(np.abs(qd) <= arm.limits.max_velocity)
    assert np.max(np.abs(arm.joint_positions() - q1)) < 1e-4
    assert np.max(np.abs(arm.joint_velocities())) < 1e-3


def test_execute_refuses_a_trajectory_that_does_not_start_where_the_arm_is(fresh_arm):
    arm = fresh_arm
    q0 = arm.joint_positions()
    with pytest.raises(MotionError, match="away from"):
        arm.execute(quintic_motion(q0 + 0.3, q0, 1.0))
    with pytest.raises(MotionError, match="joints"):
        arm.execute(quintic_motion(q0[:5], q0[:5], 1.0))
    assert not arm.is_executing()


def test_stop_abandons_the_motion_and_comes_to_rest(fresh_arm):
    arm = fresh_arm
    q0 = arm.joint_positions()
    arm.execute(quintic_motion(q0, q0 + 1.0, 2.0))
    arm.world.run_for(1.0)  # mid-way, at full speed
    assert np.max(np.abs(arm.joint_velocities())) > 0.5
    arm.stop()
    arm.world.run_for(2.0)
    assert not arm.is_executing()
    assert np.max(np.abs(arm.joint_velocities())) < 1e-3
    assert np.max(np.abs(arm.joint_positions() - (q0 + 1.0))) > 0.1  # it did not finish the motion
