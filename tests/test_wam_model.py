"""The Barrett WAM: its PyBullet body against its DH chain, and IK that uses the seventh joint."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from scenes.robots.wam import WAM_DH, WAM_HOME, WAM_MAX_JERK, wam_limits, wam_model
from scenes.robots.wam_kinematics import WamKinematics
from scenes.sim.arm import PyBulletArm
from scenes.sim.world import World
from skills.errors import ConfigurationError, UnreachableError
from skills.robot import Pose


@pytest.fixture(scope="module")
def wam():
    world = World()
    base = Pose([0.0, -0.6, 0.1], [0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)])
    yield PyBulletArm(world, wam_model(), base_pose=base, initial_positions=WAM_HOME)
    world.close()


def test_the_wam_has_seven_joints_with_the_published_limits():
    limits = wam_limits()
    assert len(WAM_DH) == limits.dof == 7
    assert limits.lower[3] == -0.9 and limits.upper[3] == 3.1
    assert limits.lower[4] == -4.76 and limits.upper[4] == 1.24
    assert np.all(limits.max_jerk == WAM_MAX_JERK)
    assert limits.contains(np.array(WAM_HOME))


def test_pybullet_model_matches_the_dh_chain_at_100_random_configurations(wam):
    kin = WamKinematics(wam.base_pose.matrix())
    rng = np.random.default_rng(3)
    worst_tcp = worst_flange = worst_angle = 0.0
    for _ in range(100):
        q = rng.uniform(wam.limits.lower, wam.limits.upper)
        for idx, value in zip(wam.joint_indices, q):
            p.resetJointState(wam.body, idx, float(value), physicsClientId=wam.world.client)
        tcp = wam.link_pose("tcp").matrix()
        analytic = kin.forward(q)
        worst_tcp = max(worst_tcp, float(np.linalg.norm(tcp[:3, 3] - analytic[:3, 3])))
        worst_flange = max(worst_flange, float(np.linalg.norm(wam.link_pose("flange").position - kin.flange(q)[:3, 3])))
        cos = (np.trace(tcp[:3, :3].T @ analytic[:3, :3]) - 1.0) / 2.0
        worst_angle = max(worst_angle, math.acos(max(-1.0, min(1.0, cos))))
    assert worst_tcp < 1e-6
    assert worst_flange < 1e-6
    assert worst_angle < 1e-5


def test_ik_round_trip_and_the_null_space_keeps_the_joints_away_from_their_limits():
    kin, plain = WamKinematics(), WamKinematics(null_space=False)
    rng = np.random.default_rng(11)
    worst, margins = 0.0, []
    for _ in range(25):
        q_true = rng.uniform(kin.lower * 0.9, kin.upper * 0.9)
        target = kin.forward(q_true)
        # start next to a joint limit: plain least squares stays there, the null space moves away
        seed = q_true.copy()
        k = rng.integers(7)
        seed[k] = kin.upper[k] - 0.02
        ours, theirs = kin.inverse(target, seed), plain.inverse(target, seed)
        worst = max(worst, float(np.linalg.norm(kin.forward(ours.q)[:3, 3] - target[:3, 3])))
        margins.append((ours.limit_margin, theirs.limit_margin))
    assert worst < 1e-5
    ours_m, theirs_m = np.array(margins).T
    assert np.sum(ours_m > theirs_m + 1e-3) >= 15  # most answers sit farther from the nearest limit
    assert np.median(ours_m) > np.median(theirs_m) + 0.05


def test_the_null_space_changes_the_configuration_not_the_pose():
    kin = WamKinematics()
    target = kin.forward(np.array(WAM_HOME))
    seed = np.array(WAM_HOME) + np.array([0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0])  # shoulder yaw near its limit
    answer = kin.inverse(target, seed)
    assert abs(answer.q[2]) < 2.0 - 0.5  # the elbow swung back towards the middle of joint 3
    assert np.linalg.norm(kin.forward(answer.q)[:3, 3] - target[:3, 3]) < 1e-6


def test_out_of_reach_and_malformed_targets_are_refused():
    kin = WamKinematics()
    far = np.eye(4)
    far[:3, 3] = (3.0, 0.0, 0.0)
    with pytest.raises(UnreachableError, match="no WAM configuration"):
        kin.inverse(far, max_restarts=1)
    with pytest.raises(ConfigurationError):
        kin.inverse(np.full((4, 4), np.nan))


def test_one_newton_step_per_cycle_tracks_a_moving_magnet_as_the_iterated_ik_does():
    from scenes.sim.magnet_rig import MAGNET_ROTATION, WAM_BASE_POSE

    kin = WamKinematics(WAM_BASE_POSE.matrix())

    def target(x, y):
        t = np.eye(4)
        t[:3, :3] = MAGNET_ROTATION
        t[:3, 3] = (x, y, 0.235)
        return t

    path = [(0.1 * math.sin(0.7 * k / 120), 0.08 * math.sin(1.1 * k / 120)) for k in range(360)]
    q_step = q_track = kin.inverse(target(*path[0]), seed=np.array(WAM_HOME)).q
    stepped, tracked, worst_tcp = [], [], 0.0
    for x, y in path:  # 3 s at 120 Hz, up to 0.1 m/s
        q_step = kin.track_step(target(x, y), q_step)
        q_track = kin.track(target(x, y), q_track).q
        stepped.append(q_step)
        tracked.append(q_track)
        worst_tcp = max(worst_tcp, float(np.linalg.norm(kin.forward(q_step)[:3, 3] - (x, y, 0.235))))
    assert worst_tcp < 1e-5  # metres: Newton's residual of one step per cycle
    assert np.max(np.abs(np.array(stepped) - np.array(tracked))) < 1e-4
    jerk = [np.max(np.abs(np.diff(np.array(s)[10:], 3, axis=0))) * 120 ** 3 for s in (stepped, tracked)]
    assert jerk[0] == pytest.approx(jerk[1], rel=0.01)
    far = target(0.2, -0.1)  # a jump: the iterated solver takes over
    assert np.linalg.norm(kin.forward(kin.track_step(far, q_step))[:3, 3] - far[:3, 3]) < 1e-5
def test_the_tracking_ik_s_float_kinematics_agree_with_the_dh_chain():
    # the per-step IK runs on plain floats for speed; it must be the same chain
    kin = WamKinematics(Pose([0.62, 0.0, 0.5], [0.0, 0.0, 1.0, 0.0]).matrix())
    rng = np.random.default_rng(5)
    for _ in range(50):
        q = rng.uniform(kin.lower, kin.upper)
        tcp, jac = kin.chain.tcp_and_jacobian(q)
        axes, rot, pos = kin._scalar.frames(q)
        assert np.allclose(np.array(rot), tcp[:3, :3], atol=1e-12)
        assert np.allclose(np.array(pos), tcp[:3, 3], atol=1e-12)
        assert np.allclose(kin._scalar.jacobian(axes, pos), jac, atol=1e-12)


def test_tracking_a_moving_magnet_stays_on_its_path_within_the_joint_limits():
    kin = WamKinematics(Pose([0.62, 0.0, 0.5], [0.0, 0.0, 1.0, 0.0]).matrix())
    target = np.eye(4)
    target[:3, :3] = np.diag([1.0, -1.0, -1.0])
    target[:3, 3] = (0.0, 0.0, 0.232)
    q = kin.inverse(target, seed=np.array(WAM_HOME)).q
    worst = 0.0
    for i in range(240):  # 2 s at 120 Hz along a 5 cm arc
        target[:3, 3] = (0.05 * math.sin(i / 76.0), 0.03 * (1.0 - math.cos(i / 76.0)), 0.232)
        q = kin.track(target, q).q
        worst = max(worst, float(np.linalg.norm(kin.forward(q)[:3, 3] - target[:3, 3])))
    assert worst < 1e-6
    assert kin.lower[0] < q[0] < kin.upper[0]
