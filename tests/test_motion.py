"""Jerk-limited motion generation: limits hold, pieces join, lines stay straight, bad input is named."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skills.errors import ConfigurationError, MotionError, UnreachableError
from benchmarks.quintic import plan_quintic_path, plan_quintic_through
from skills.motion.cartesian import line_deviation, plan_cartesian_line, quaternion_angle, quaternion_multiply, slerp
from skills.motion.joint import plan_joint_motion, plan_stop, plan_through
from skills.motion.limits import MotionInputError, check_limits, peak_jerk
from skills.motion.trajectory import JointTrajectory, PathSegment, RuckigSegment
from skills.robot import JointLimits, Pose

PI = math.pi
DT = 0.001  # dense check step (the simulation steps at 240 Hz, ~4.2 ms)

# Limits of a small six-axis arm (180 and 360 deg/s; 5 rad/s², 50 rad/s³): the shape of the arms this plans for.
ARM_LIMITS = JointLimits(
    lower=np.full(6, -2 * PI),
    upper=np.full(6, 2 * PI),
    max_velocity=np.array([PI, PI, PI, 2 * PI, 2 * PI, 2 * PI]),
    max_acceleration=np.full(6, 5.0),
    max_jerk=np.full(6, 50.0),
)

WAYPOINTS = np.array([
    [0.0, -1.2, 1.0, -1.4, -1.57, 0.0],
    [0.6, -1.0, 1.3, -1.9, -1.2, 0.8],
    [1.3, -0.7, 1.6, -2.2, -0.9, 1.9],
    [1.8, -1.1, 1.1, -1.6, -1.4, 2.6],
    [1.5, -1.5, 0.7, -1.0, -1.8, 1.5],
])


def dense(traj: JointTrajectory, dt: float = DT):
    return traj.sample(dt)


def assert_within_limits(traj: JointTrajectory, limits: JointLimits = ARM_LIMITS) -> None:
    t, q, qd, qdd, _ = dense(traj)
    # Jerk is checked independently of the implementation: differences of sampled acceleration.
    jerk = np.diff(qdd, axis=0) / np.diff(t)[:, None]
    assert check_limits(t, q, qd, qdd, limits) == []
    assert np.all(np.abs(jerk) <= np.asarray(limits.max_jerk) * (1 + 1e-6) + 1e-6)


def assert_consistent_derivatives(traj: JointTrajectory, dt: float = 5e-4) -> None:
    """Velocities and accelerations returned by at() are the derivatives of its positions."""
    t, q, qd, qdd, _ = traj.sample(dt)
    mid = slice(1, -1)
    fd_v = (q[2:] - q[:-2]) / (t[2:] - t[:-2])[:, None]
    fd_a = (qd[2:] - qd[:-2]) / (t[2:] - t[:-2])[:, None]
    # With jerk <= 50 rad/s³ the central-difference errors are O(jmax * dt²) and O(jmax * dt).
    assert np.max(np.abs(fd_v - qd[mid])) < 1e-4
    assert np.max(np.abs(fd_a - qdd[mid])) < 50 * dt * 1.01 + 1e-6


# --------------------------------------------------------------------------- test arms


class PlanarArm:
    """Three revolute joints in the x-y plane; the TCP pose is (x, y, 0) with yaw q1 + q2 + q3."""

    links = (0.3, 0.25, 0.1)

    def fk(self, q) -> Pose:
        a = np.cumsum(q)
        x = sum(l * math.cos(t) for l, t in zip(self.links, a))
        y = sum(l * math.sin(t) for l, t in zip(self.links, a))
        return Pose([x, y, 0.0], [0.0, 0.0, math.sin(a[2] / 2), math.cos(a[2] / 2)])

    def ik(self, pose: Pose, seed) -> np.ndarray:
        x, y = pose.position[:2]
        qz, qw = pose.orientation[2], pose.orientation[3]
        phi = 2 * math.atan2(qz, qw)
        l1, l2, l3 = self.links
        wx, wy = x - l3 * math.cos(phi), y - l3 * math.sin(phi)
        c2 = (wx * wx + wy * wy - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        if abs(c2) > 1:
            raise UnreachableError(f"({x:.3f}, {y:.3f}) is out of reach")
        best = None
        for q2 in (math.acos(c2), -math.acos(c2)):
            q1 = math.atan2(wy, wx) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
            q = np.array([q1, q2, phi - q1 - q2])
            q = seed + (q - seed + PI) % (2 * PI) - PI  # the 2π-equivalent closest to the seed
            if best is None or np.linalg.norm(q - seed) < np.linalg.norm(best - seed):
                best = q
        return best


PLANAR_LIMITS = JointLimits(
    lower=np.full(3, -2 * PI), upper=np.full(3, 2 * PI), max_velocity=np.full(3, PI),
    max_acceleration=np.full(3, 5.0), max_jerk=np.full(3, 50.0),
)


class DHArm:
    """A 6-DOF arm from a standard DH table (a small industrial arm's), with damped-least-squares IK."""

    a = (0.0, -0.24365, -0.21325, 0.0, 0.0, 0.0)
    d = (0.1519, 0.0, 0.0, 0.11235, 0.08535, 0.0819)
    alpha = (PI / 2, 0.0, 0.0, PI / 2, -PI / 2, 0.0)

    def frames(self, q):
        T = np.eye(4)
        out = [T]
        for qi, a, d, al in zip(q, self.a, self.d, self.alpha):
            ct, st, ca, sa = math.cos(qi), math.sin(qi), math.cos(al), math.sin(al)
            T = T @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                              [0, sa, ca, d], [0, 0, 0, 1]])
            out.append(T)
        return out

    def fk(self, q) -> Pose:
        T = self.frames(q)[-1]
        return Pose(T[:3, 3], _quat_from_matrix(T[:3, :3]))

    def ik(self, pose: Pose, seed) -> np.ndarray:
        target = pose.matrix()
        q = np.array(seed, dtype=float)
        for _ in range(100):
            fr = self.frames(q)
            T = fr[-1]
            e_p = target[:3, 3] - T[:3, 3]
            R_err = target[:3, :3] @ T[:3, :3].T
            e_r = 0.5 * np.array([R_err[2, 1] - R_err[1, 2], R_err[0, 2] - R_err[2, 0], R_err[1, 0] - R_err[0, 1]])
            err = np.concatenate([e_p, e_r])
            if np.linalg.norm(err) < 1e-12:
                return q
            J = np.zeros((6, 6))
            for i in range(6):
                z, o = fr[i][:3, 2], fr[i][:3, 3]
                J[:3, i] = np.cross(z, T[:3, 3] - o)
                J[3:, i] = z
            q = q + np.linalg.solve(J.T @ J + 1e-10 * np.eye(6), J.T @ err)
        raise UnreachableError("DLS IK did not converge")


def _quat_from_matrix(R: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(R).as_quat()  # (x, y, z, w)


# ------------------------------------------------------------------------ single target


def test_joint_motion_respects_all_limits_and_reaches_the_goal_at_rest():
    q0, q1 = WAYPOINTS[0], WAYPOINTS[2]
    traj = plan_joint_motion(q0, q1, ARM_LIMITS)
    assert traj.dof == 6 and len(traj.segments) == 1 and isinstance(traj.segments[0], RuckigSegment)
    assert_within_limits(traj)
    assert_consistent_derivatives(traj)
    q, qd, qdd = traj.at(0.0)
    np.testing.assert_allclose(q, q0, atol=1e-12)
    np.testing.assert_allclose(qd, 0, atol=1e-12)
    for state in (traj.at(traj.duration), traj.final_state):
        np.testing.assert_allclose(state[0], q1, atol=1e-9)
        np.testing.assert_allclose(state[1], 0, atol=1e-9)
        np.testing.assert_allclose(state[2], 0, atol=1e-9)
    assert traj.optimal_duration == pytest.approx(traj.duration)


def test_joint_motion_is_time_optimal_for_its_slowest_joint_and_synchronises_the_others():
    # Joint 1 moves 3 rad from rest to rest and reaches its top speed: the duration of the
    # 7-phase jerk-limited profile follows by hand (jerk phase a/j, then constant acceleration).
    d, v, a, j = 3.0, PI, 5.0, 50.0
    t_j, t_a = a / j, v / a - a / j  # jerk phase; constant-acceleration phase
    d_accel = v * (t_a + 2 * t_j) / 2  # distance to reach v from rest (symmetric profile)
    expected = 2 * (t_a + 2 * t_j) + (d - 2 * d_accel) / v
    q1 = np.array([d, 0.5, -0.5, 0.2, 0.0, 0.0])
    traj = plan_joint_motion(np.zeros(6), q1, ARM_LIMITS)
    assert traj.duration == pytest.approx(expected, rel=1e-9)
    # Time synchronisation: every moving joint is still on its way 50 ms before the end.
    q_late, qd_late, _ = traj.at(traj.duration - 0.05)
    assert np.all(np.abs(qd_late[:4]) > 1e-3)
    assert np.all(np.abs(q_late[:4] - q1[:4]) > 1e-5)


def test_joint_motion_from_a_moving_state_continues_smoothly():
    v0, a0 = np.array([1.0, -0.5, 0.3, 2.0, 0.0, -1.0]), np.array([2.0, 0.0, -1.0, 0.0, 3.0, 0.0])
    traj = plan_joint_motion(WAYPOINTS[0], WAYPOINTS[1], ARM_LIMITS, v_start=v0, a_start=a0)
    q, qd, qdd = traj.at(0.0)
    np.testing.assert_allclose(qd, v0, atol=1e-12)
    np.testing.assert_allclose(qdd, a0, atol=1e-12)
    assert_within_limits(traj)


def test_at_is_clamped_outside_the_trajectory():
    traj = plan_joint_motion(WAYPOINTS[0], WAYPOINTS[1], ARM_LIMITS)
    np.testing.assert_allclose(traj.at(-5.0)[0], WAYPOINTS[0])
    np.testing.assert_allclose(traj.at(traj.duration + 10.0)[0], WAYPOINTS[1], atol=1e-9)
    np.testing.assert_allclose(traj.at(traj.duration + 10.0)[1], 0, atol=1e-9)


def test_zero_length_motion_is_an_empty_trajectory():
    traj = plan_joint_motion(WAYPOINTS[1], WAYPOINTS[1], ARM_LIMITS)
    assert traj.duration == 0.0
    np.testing.assert_allclose(traj.at(0.3)[0], WAYPOINTS[1])


# ------------------------------------------------------------------------- chained pieces


def test_chain_through_waypoints_passes_each_one_and_respects_all_limits():
    traj = plan_through(WAYPOINTS, ARM_LIMITS)
    assert len(traj.segments) == len(WAYPOINTS) - 1
    assert_within_limits(traj)
    assert_consistent_derivatives(traj)
    t0 = 0.0
    for k, seg in enumerate(traj.segments):
        np.testing.assert_allclose(traj.at(t0)[0], WAYPOINTS[k], atol=1e-9)
        t0 += seg.duration
    np.testing.assert_allclose(traj.final_state[0], WAYPOINTS[-1], atol=1e-9)
    np.testing.assert_allclose(traj.final_state[1], 0, atol=1e-9)


def test_chain_does_not_stop_at_inner_waypoints_and_is_continuous_there():
    traj = plan_through(WAYPOINTS, ARM_LIMITS)
    t0, moving = 0.0, 0
    for a, b in zip(traj.segments[:-1], traj.segments[1:]):
        t0 += a.duration
        end, start = a.final_state, b.start_state
        for x, y in zip(end, start):
            np.testing.assert_allclose(x, y, atol=1e-9)
        before, after = traj.at(t0 - 1e-7), traj.at(t0 + 1e-7)
        for x, y in zip(before, after):
            np.testing.assert_allclose(x, y, atol=1e-4)
        moving += np.linalg.norm(end[1]) > 0.05
    assert moving >= 2  # most inner waypoints are passed at speed


def test_chain_is_faster_than_stopping_at_every_waypoint():
    chained = plan_through(WAYPOINTS, ARM_LIMITS)
    stopping = plan_through(WAYPOINTS, ARM_LIMITS, scales=[0.0])
    assert all(np.allclose(s.final_state[1], 0) for s in stopping.segments)
    assert chained.duration < 0.95 * stopping.duration
    assert chained.optimal_duration == pytest.approx(chained.duration)


def test_chain_keeps_reversing_joints_inside_the_range_near_a_limit():
    limits = JointLimits(lower=np.full(6, -1.0), upper=np.full(6, 1.0), max_velocity=ARM_LIMITS.max_velocity,
                         max_acceleration=ARM_LIMITS.max_acceleration, max_jerk=ARM_LIMITS.max_jerk)
    wps = np.array([[-0.9] * 6, [0.0] * 6, [0.99] * 6, [0.2] * 6])
    traj = plan_through(wps, limits)
    assert_within_limits(traj, limits)


def test_explicit_via_velocities_are_used():
    vias = np.zeros((len(WAYPOINTS) - 2, 6))
    vias[1, 0] = 0.4
    traj = plan_through(WAYPOINTS, ARM_LIMITS, via_velocities=vias)
    np.testing.assert_allclose(traj.segments[1].final_state[1], vias[1], atol=1e-9)


def test_concatenation_joins_matching_trajectories_and_refuses_a_gap():
    a = plan_joint_motion(WAYPOINTS[0], WAYPOINTS[1], ARM_LIMITS)
    b = plan_joint_motion(WAYPOINTS[1], WAYPOINTS[2], ARM_LIMITS)
    ab = a.then(b)
    assert ab.duration == pytest.approx(a.duration + b.duration)
    assert ab.optimal_duration == pytest.approx(ab.duration)
    np.testing.assert_allclose(ab.at(a.duration + 0.1)[0], b.at(0.1)[0])
    back = plan_joint_motion(WAYPOINTS[2], WAYPOINTS[0], ARM_LIMITS)
    assert len(JointTrajectory.concatenate([a, b, back]).segments) == 3
    with pytest.raises(MotionError, match=r"pieces 0 and 1 do not join: joint \d position"):
        JointTrajectory.concatenate([a, plan_joint_motion(WAYPOINTS[2], WAYPOINTS[3], ARM_LIMITS)])


# ---------------------------------------------------------------------------------- stop


def test_stop_comes_to_rest_within_the_limits():
    q, qd, qdd = WAYPOINTS[1], np.array([3.0, -2.5, 1.0, 6.0, -4.0, 0.5]), np.array([-2.0, 3.0, -5.0, 0.0, 2.0, -1.0])
    # (A state whose acceleration pushes a joint past its speed limit faster than the jerk limit
    # can take the acceleration off cannot be stopped within the limits; this one can.)
    stop = plan_stop(q, qd, qdd, ARM_LIMITS)
    s_q, s_qd, s_qdd = stop.at(0.0)
    np.testing.assert_allclose(s_qd, qd)
    np.testing.assert_allclose(s_qdd, qdd)
    np.testing.assert_allclose(stop.final_state[1], 0, atol=1e-9)
    np.testing.assert_allclose(stop.final_state[2], 0, atol=1e-9)
    assert_within_limits(stop)
    # As fast as the limits allow: joint 4 needs at least 6 / 5 s of full deceleration.
    assert 1.2 < stop.duration < 1.2 + 2 * 5.0 / 50.0 + 0.05


def test_stop_of_a_preempted_motion_joins_the_motion_where_it_was():
    move = plan_joint_motion(WAYPOINTS[0], WAYPOINTS[3], ARM_LIMITS)
    t_preempt = 0.4 * move.duration
    stop = plan_stop(*move.at(t_preempt), ARM_LIMITS)
    np.testing.assert_allclose(stop.start_state[0], move.at(t_preempt)[0])
    assert np.linalg.norm(stop.final_state[1]) < 1e-9


# -------------------------------------------------------------------------- Cartesian line


def _check_line(traj, fk, start: Pose, goal: Pose, limits, tol=1e-3):
    seg = traj.segments[0]
    assert isinstance(seg, PathSegment)
    t, q, qd, qdd, _ = traj.sample(0.002)
    worst_pos, worst_rot = 0.0, 0.0
    for tk, qk in zip(t, q):
        pose = fk(qk)
        worst_pos = max(worst_pos, line_deviation(start, goal, pose.position))
        u = seg.timing.at_time(min(tk, seg.duration))[0][0]
        worst_rot = max(worst_rot, quaternion_angle(pose.orientation, slerp(start.orientation, goal.orientation, u)))
    assert worst_pos < tol
    assert worst_rot < 1e-3
    assert_within_limits(traj, limits)
    end = fk(traj.final_state[0])
    assert np.linalg.norm(end.position - goal.position) < 1e-6
    assert quaternion_angle(end.orientation, goal.orientation) < 1e-6
    np.testing.assert_allclose(traj.final_state[1], 0, atol=1e-9)
    return worst_pos


def test_planar_line_stays_on_the_line_and_moves_at_the_requested_speed():
    arm = PlanarArm()
    q0 = np.array([0.3, 1.2, -0.8])
    start = arm.fk(q0)
    goal = Pose(start.position + [0.12, -0.10, 0.0], start.orientation)
    traj = plan_cartesian_line(arm.fk, arm.ik, q0, goal, PLANAR_LIMITS, max_speed=0.10)
    dev = _check_line(traj, arm.fk, start, goal, PLANAR_LIMITS)
    assert dev < 1e-4
    # The TCP speed peaks at (but not above) the requested 0.10 m/s when the joints allow it.
    _, q, *_ = traj.sample(0.002)
    speeds = np.linalg.norm(np.diff([arm.fk(x).position for x in q], axis=0), axis=1) / 0.002
    assert 0.095 < speeds.max() <= 0.1 + 1e-3
    assert_consistent_derivatives(traj)


def test_line_is_slowed_down_where_the_joints_cannot_keep_up():
    arm = PlanarArm()
    # Near the stretched-out configuration a fast line needs large joint speeds.
    q0 = np.array([0.0, 0.25, -0.25])
    start = arm.fk(q0)
    goal = Pose(start.position + [-0.15, 0.02, 0.0], start.orientation)
    slow = JointLimits(lower=PLANAR_LIMITS.lower, upper=PLANAR_LIMITS.upper, max_velocity=np.full(3, 0.3),
                       max_acceleration=np.full(3, 1.0), max_jerk=np.full(3, 10.0))
    traj = plan_cartesian_line(arm.fk, arm.ik, q0, goal, slow, max_speed=0.5)
    assert traj.segments[0].slowdown > 1.0
    _check_line(traj, arm.fk, start, goal, slow)
    _, _, qd, _, _ = traj.sample(0.002)
    assert np.max(np.abs(qd)) > 0.9 * 0.3  # slowed just enough, not far more


def test_six_axis_approach_line_with_rotation_stays_on_the_line():
    arm = DHArm()
    q0 = np.array([0.2, -1.4, 1.6, -1.8, -1.57, 0.3])
    start = arm.fk(q0)
    tilt = np.array([math.sin(0.15), 0.0, 0.0, math.cos(0.15)])  # 0.3 rad about x
    goal = Pose(start.position + [0.0, 0.03, -0.08], quaternion_multiply(tilt, start.orientation))
    traj = plan_cartesian_line(arm.fk, arm.ik, q0, goal, ARM_LIMITS, max_speed=0.10)
    dev = _check_line(traj, arm.fk, start, goal, ARM_LIMITS)
    assert dev < 1e-4
    assert traj.segments[0].max_path_deviation < 1e-4
    # Joins a joint motion that ends where the line starts.
    approach = plan_joint_motion(WAYPOINTS[0], q0, ARM_LIMITS).then(traj)
    assert approach.duration == pytest.approx(approach.segments[0].duration + traj.duration)


def test_unreachable_line_names_where_it_fails():
    arm = PlanarArm()
    q0 = np.array([0.3, 1.2, -0.8])
    start = arm.fk(q0)
    goal = Pose(start.position + [0.6, 0.0, 0.0], start.orientation)
    with pytest.raises(UnreachableError, match="% of the way"):
        plan_cartesian_line(arm.fk, arm.ik, q0, goal, PLANAR_LIMITS)


def test_line_refuses_an_ik_that_jumps_branches():
    arm = PlanarArm()
    q0 = np.array([0.3, 1.2, -0.8])
    start = arm.fk(q0)
    goal = Pose(start.position + [0.05, 0.0, 0.0], start.orientation)

    def flipping_ik(pose, seed):  # returns the other elbow from halfway on
        q = arm.ik(pose, seed)
        if pose.position[0] > start.position[0] + 0.025 and q[1] > 0:
            q = arm.ik(pose, np.array([q[0] + 1.5, -q[1], q[2]]))
        return q

    with pytest.raises(UnreachableError, match="jumps"):
        plan_cartesian_line(arm.fk, flipping_ik, q0, goal, PLANAR_LIMITS)


# ------------------------------------------------------------------------ quintic baseline


def test_quintic_baseline_respects_velocity_and_acceleration_and_is_slower_than_ruckig():
    base = plan_quintic_through(WAYPOINTS, ARM_LIMITS)
    t, q, qd, qdd, qddd = base.sample(DT)
    assert check_limits(t, q, qd, qdd, ARM_LIMITS) == []
    # Stretched to the limit: some joint reaches its velocity or acceleration bound in each segment.
    ratio = np.maximum(np.abs(qd) / ARM_LIMITS.max_velocity, np.abs(qdd) / ARM_LIMITS.max_acceleration)
    assert ratio.max() > 0.99
    assert_consistent_derivatives(base)
    for k, seg in enumerate(base.segments):
        np.testing.assert_allclose(seg.final_state[0], WAYPOINTS[k + 1], atol=1e-12)
        np.testing.assert_allclose(seg.final_state[1], 0, atol=1e-12)
    ruck = plan_through(WAYPOINTS, ARM_LIMITS)
    assert base.duration > ruck.duration
    # Jerk is not limited in the baseline; it starts each segment with a jerk step.
    assert peak_jerk(base) > 0
    assert peak_jerk(ruck) <= 50.0 + 1e-6
    assert np.max(np.abs(qddd[0])) > 0


def test_peak_jerk_of_a_quintic_matches_its_closed_form():
    q0, q1 = np.zeros(6), np.array([1.0, 0, 0, 0, 0, 0])
    base = plan_quintic_through([q0, q1], ARM_LIMITS)
    T = base.duration
    assert peak_jerk(base) == pytest.approx(60.0 / T**3, rel=1e-6)


# ----------------------------------------------------------------------------- checking


def test_check_limits_names_joint_quantity_time_and_excess():
    t = np.array([0.0, 0.1, 0.2])
    q = np.zeros((3, 6))
    qd, qdd = np.zeros((3, 6)), np.zeros((3, 6))
    q[2, 4] = 7.0
    qd[1, 1] = -4.0
    qdd[0, 5] = 5.5
    problems = check_limits(t, q, qd, qdd, ARM_LIMITS)
    assert len(problems) == 3
    assert any(p.startswith("joint 5 position") and "t=0.2000" in p for p in problems)
    assert any(p.startswith("joint 2 velocity") and "by 0.858" in p and "t=0.1000" in p for p in problems)
    assert any(p.startswith("joint 6 acceleration") and "by 0.5" in p for p in problems)
    assert check_limits(t, np.zeros((3, 6)), np.zeros((3, 6)), np.zeros((3, 6)), ARM_LIMITS) == []
    jerk = np.zeros((3, 6))
    jerk[1, 0] = -60.0
    assert check_limits(t, np.zeros((3, 6)), np.zeros((3, 6)), np.zeros((3, 6)), ARM_LIMITS, qddd=jerk) == [
        "joint 1 jerk -60 rad/s³ exceeds 50 by 10 at t=0.1000 s"]
    q[0, 0] = float("nan")
    assert any(p.startswith("joint 1 position nan") for p in check_limits(t, q, qd, qdd, ARM_LIMITS))


# ----------------------------------------------------------------------------- bad input


def test_goal_outside_the_joint_range_names_the_joint():
    goal = WAYPOINTS[1].copy()
    goal[3] = 7.0
    with pytest.raises(MotionError, match="q_goal of joint 4 is 7 rad, outside its range"):
        plan_joint_motion(WAYPOINTS[0], goal, ARM_LIMITS)


@pytest.mark.parametrize("bad, message", [
    ([0.0, 0.1, float("nan"), 0.0, 0.0, 0.0], "q_goal of joint 3 is nan"),
    ([0.0, 0.1, 0.2], r"q_goal must have shape \(6,\), got shape \(3,\)"),
    ("home", "q_goal must be 6 numbers"),
])
def test_malformed_goal_is_refused_with_a_specific_error(bad, message):
    with pytest.raises(MotionInputError, match=message) as info:
        plan_joint_motion(WAYPOINTS[0], bad, ARM_LIMITS)
    assert isinstance(info.value, ConfigurationError) and isinstance(info.value, MotionError)


def test_start_velocity_above_the_limit_is_refused():
    with pytest.raises(MotionInputError, match="v_start of joint 1 is 4 rad/s, above its limit 3.14159"):
        plan_joint_motion(WAYPOINTS[0], WAYPOINTS[1], ARM_LIMITS, v_start=[4.0, 0, 0, 0, 0, 0])


def test_bad_waypoints_and_limits_are_refused():
    with pytest.raises(MotionInputError, match=r"shape \(n >= 2, 6\)"):
        plan_through(WAYPOINTS[:1], ARM_LIMITS)
    bad = WAYPOINTS.copy()
    bad[2, 0] = -9.0
    with pytest.raises(MotionInputError, match="waypoint 2 of joint 1 is -9 rad"):
        plan_through(bad, ARM_LIMITS)
    with pytest.raises(MotionInputError, match="waypoint 2 of joint 1"):
        plan_quintic_through(bad, ARM_LIMITS)
    zero_jerk = JointLimits(ARM_LIMITS.lower, ARM_LIMITS.upper, ARM_LIMITS.max_velocity,
                            ARM_LIMITS.max_acceleration, np.array([50.0, 50, 0, 50, 50, 50]))
    with pytest.raises(MotionInputError, match="max_jerk of joint 3 must be positive"):
        plan_joint_motion(WAYPOINTS[0], WAYPOINTS[1], zero_jerk)
    with pytest.raises(MotionInputError, match="max_speed must be a positive number"):
        arm = PlanarArm()
        plan_cartesian_line(arm.fk, arm.ik, np.zeros(3), arm.fk(np.zeros(3)), PLANAR_LIMITS, max_speed=0.0)


def test_move_on_a_ruckig_profile_boundary_still_plans():
    # 0.1 rad from rest with a = 5, j = 50 is exactly 2a³/j², where ruckig 0.19 alone gives up.
    q1 = np.array([0.0, 0.0, 0.1, 0.0, 0.0, 0.0])
    traj = plan_joint_motion(np.zeros(6), q1, ARM_LIMITS)
    assert traj.duration == pytest.approx(4 * 5.0 / 50.0, rel=1e-4)
    assert_within_limits(traj)


def test_chain_through_a_repeated_waypoint_waits_nowhere():
    wps = np.vstack([WAYPOINTS[:2], WAYPOINTS[1:3]])
    traj = plan_through(wps, ARM_LIMITS)
    assert traj.segments[1].duration == 0.0
    assert_within_limits(traj)
    np.testing.assert_allclose(traj.final_state[0], WAYPOINTS[2], atol=1e-9)


def test_nan_waypoint_and_nan_state_are_refused():
    bad = WAYPOINTS.copy()
    bad[1, 5] = float("nan")
    with pytest.raises(MotionInputError, match="waypoint 1 of joint 6 is nan"):
        plan_through(bad, ARM_LIMITS)
    with pytest.raises(MotionInputError, match="qd of joint 2 is inf"):
        plan_stop(WAYPOINTS[0], [0.0, float("inf"), 0, 0, 0, 0], np.zeros(6), ARM_LIMITS)


def test_at_agrees_with_sample_for_every_kind_of_piece():
    arm = PlanarArm()
    q0 = np.array([0.3, 1.2, -0.8])
    start = arm.fk(q0)
    line = plan_cartesian_line(arm.fk, arm.ik, q0, Pose(start.position + [0.05, 0.04, 0.0], start.orientation),
                               PLANAR_LIMITS)
    chain = plan_through(WAYPOINTS, ARM_LIMITS)
    quintic = plan_quintic_through(WAYPOINTS, ARM_LIMITS)
    rng = np.random.default_rng(0)
    for traj in (line, chain, quintic):
        t, q, qd, qdd, qddd = traj.sample(0.0137)
        for k in rng.choice(len(t), size=min(40, len(t)), replace=False):
            for sampled, direct in zip((q[k], qd[k], qdd[k]), traj.at(t[k])):
                np.testing.assert_allclose(sampled, direct, atol=1e-9)
            if 0 < t[k] < traj.duration:  # jerk by difference of at() where it is smooth enough
                np.testing.assert_allclose(qddd[k], traj.jerk_at(t[k]), atol=1e-3 * np.max(ARM_LIMITS.max_jerk))


def test_fast_but_continuous_joint_motion_on_a_line_is_refined_not_refused():
    arm = PlanarArm()
    q0 = np.array([0.3, 1.2, -0.8])
    start = arm.fk(q0)
    goal = Pose(start.position + [0.06, -0.05, 0.0], start.orientation)
    coarse = plan_cartesian_line(arm.fk, arm.ik, q0, goal, PLANAR_LIMITS)
    steps = np.abs(np.diff(coarse.segments[0].q_knots, axis=0)).max()
    fine = plan_cartesian_line(arm.fk, arm.ik, q0, goal, PLANAR_LIMITS, max_joint_step=0.6 * steps)
    assert len(fine.segments[0].knots) > len(coarse.segments[0].knots)
    assert np.abs(np.diff(fine.segments[0].q_knots, axis=0)).max() <= 0.6 * steps
    _check_line(fine, arm.fk, start, goal, PLANAR_LIMITS)


def test_random_chains_and_stops_never_break_the_limits():
    rng = np.random.default_rng(7)
    for trial in range(20):
        n = int(rng.integers(2, 6))
        wps = rng.uniform(-2.5, 2.5, (n, 6)) if trial % 2 else np.cumsum(rng.normal(0, 0.3, (n, 6)), axis=0)
        if trial % 4 == 0:
            wps = np.round(wps, 1)  # round numbers land on ruckig's profile boundaries
        traj = plan_through(wps, ARM_LIMITS)
        assert traj.violations(ARM_LIMITS, dt=0.002) == []
        assert traj.duration <= plan_through(wps, ARM_LIMITS, scales=[0.0]).duration + 1e-9
        np.testing.assert_allclose(traj.final_state[0], wps[-1], atol=1e-9)
        stop = plan_stop(*traj.at(rng.uniform(0, traj.duration)), ARM_LIMITS)
        assert stop.violations(ARM_LIMITS, dt=0.002) == []
        assert np.linalg.norm(stop.final_state[1]) < 1e-9


def test_quintic_timing_of_a_line_keeps_the_path_and_the_limits_and_is_slower_than_ruckig():
    arm = PlanarArm()
    q0 = np.array([0.3, 1.2, -0.8])
    start = arm.fk(q0)
    goal = Pose(start.position + [0.12, -0.10, 0.0], start.orientation)
    line = plan_cartesian_line(arm.fk, arm.ik, q0, goal, PLANAR_LIMITS, max_speed=0.10)
    base = plan_quintic_path(line.segments[0], PLANAR_LIMITS)
    t, q, qd, qdd, _ = base.sample(0.002)
    assert max(line_deviation(start, goal, arm.fk(x).position) for x in q) < 1e-4  # the same line
    assert check_limits(t, q, qd, qdd, PLANAR_LIMITS) == []
    speeds = np.linalg.norm(np.diff([arm.fk(x).position for x in q], axis=0), axis=1) / 0.002
    assert speeds.max() <= 0.1 + 1e-3  # the same tool speed limit
    np.testing.assert_allclose(base.final_state[0], line.final_state[0], atol=1e-9)
    assert base.duration > line.duration


def test_line_jerk_stays_within_the_limit_at_the_profile_switches():
    # Joint jerk jumps where the path profile switches phase, so its peak can sit exactly on a
    # switch; sampled on both sides of every switch it must stay within the limit.  (The full
    # stacking task once showed 50.03 rad/s³ against 50 before the planner checked switches;
    # these lines do not bind on jerk that hard, so this pins the property, not that case.)
    arm = DHArm()
    q0 = np.array([0.2, -1.4, 1.6, -1.8, -1.57, 0.3])
    start = arm.fk(q0)
    for offset in ([0.0, 0.0, -0.10], [0.05, -0.04, -0.06], [0.0, 0.08, 0.02]):
        goal = Pose(start.position + offset, start.orientation)
        traj = plan_cartesian_line(arm.fk, arm.ik, q0, goal, ARM_LIMITS, max_speed=0.15)
        seg = traj.segments[0]
        switches = np.cumsum(seg.timing.profiles[0][0].t)[:-1]
        ts = np.concatenate([switches - 1e-9, switches + 1e-9, np.linspace(0, seg.duration, 20001)])
        _, _, _, qddd = seg.sample_many(np.clip(ts, 0, seg.duration))
        assert np.max(np.abs(qddd) / ARM_LIMITS.max_jerk) <= 1.0 + 1e-6
