"""Straight Cartesian lines: the TCP moves on a line, orientation interpolated, rest to rest.

:func:`plan_cartesian_line` turns a line into a :class:`~skills.motion.trajectory.PathSegment`
(IK at closely spaced knots, a C2 spline through them, a 1-DOF ruckig timing) that keeps the
joint limits; the quaternion helpers (scipy's :class:`~scipy.spatial.transform.Rotation`,
quaternions ``(x, y, z, w)``) interpolate and compare orientations.  The module needs forward and
inverse kinematics only as callables, so it runs with any arm.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import ruckig
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, Slerp

from skills.errors import MotionError, UnreachableError
from skills.motion.joint import plan_joint_motion, ruckig_piece
from skills.motion.limits import MotionInputError, as_vector, check_in_range, check_limits_object
from skills.motion.trajectory import JointTrajectory, PathSegment, compose, sample_profile
from skills.robot import JointLimits, Pose

__all__ = ["plan_cartesian_line", "line_deviation", "orientation_path", "slerp", "quaternion_multiply", "quaternion_angle",
           "JUMP_BISECTIONS", "IK_ORIENTATION_TOLERANCE", "ROTATION_RADIUS"]


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of quaternions (x, y, z, w): rotate by ``b``, then by ``a``."""
    return (Rotation.from_quat(a) * Rotation.from_quat(b)).as_quat()


def quaternion_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Rotation angle (rad) between two unit quaternions (x, y, z, w).

    Plain numpy (the planner asks it thousands of times a line, where building scipy Rotations
    cost more than the arithmetic): the angle of ``a⁻¹ ⊗ b`` is ``2 atan2(|v|, |w|)`` of that
    product, well conditioned near zero.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a = a / np.sqrt(a @ a)
    b = b / np.sqrt(b @ b)
    w = a[3] * b[3] + a[:3] @ b[:3]
    # a × b written out: np.cross's axis handling cost more than the product (the same operations)
    ax, ay, az = a[0], a[1], a[2]
    bx, by, bz = b[0], b[1], b[2]
    cross = np.array([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx])
    v = a[3] * b[:3] - b[3] * a[:3] - cross
    return float(2.0 * math.atan2(math.sqrt(v @ v), abs(w)))


def _slerp_between(a: np.ndarray, b: np.ndarray) -> Callable[[float], np.ndarray]:
    """``u -> slerp(a, b, u)`` in plain numpy, the short way (what :func:`orientation_path` gives)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a = a / np.sqrt(a @ a)
    b = b / np.sqrt(b @ b)
    d = float(a @ b)
    if d < 0.0:
        b, d = -b, -d
    theta = math.acos(min(d, 1.0))
    if theta < 1e-9:
        return lambda u: a.copy()
    s = math.sin(theta)

    def at(u: float) -> np.ndarray:
        q = (math.sin((1.0 - u) * theta) / s) * a + (math.sin(u * theta) / s) * b
        return q / np.sqrt(q @ q)

    return at


def orientation_path(a: np.ndarray, b: np.ndarray) -> Slerp:
    """Spherical interpolation from orientation ``a`` (u = 0) to ``b`` (u = 1), the short way."""
    return Slerp([0.0, 1.0], Rotation.from_quat(np.stack([np.asarray(a, float), np.asarray(b, float)])))


def slerp(a: np.ndarray, b: np.ndarray, u: float) -> np.ndarray:
    """Spherical interpolation of unit quaternions (x, y, z, w) at ``u`` in [0, 1], the short way.

    ``u`` is clamped to [0, 1] (a timing profile may overshoot 1 by a rounding error).
    """
    return orientation_path(a, b)(min(max(float(u), 0.0), 1.0)).as_quat()


def line_deviation(start: Pose, goal: Pose, position) -> float:
    """Distance (m) of ``position`` from the straight segment between two poses' positions."""
    p0, p1, p = start.position, goal.position, np.asarray(position, dtype=float)
    d = p1 - p0
    L2 = float(d @ d)
    u = 0.0 if L2 == 0 else min(max(float((p - p0) @ d) / L2, 0.0), 1.0)
    return float(np.linalg.norm(p - (p0 + u * d)))


#: How often a knot interval with a large joint step is halved before the step counts as a jump.
JUMP_BISECTIONS = 4
#: Largest orientation error (rad) accepted from ``ik`` at a knot of a straight line.
IK_ORIENTATION_TOLERANCE = 1e-3
#: Orientation errors between knots count as the displacement of a point this far from the TCP
#: (metres), so that one ``path_tolerance`` bounds both position and orientation drift.
ROTATION_RADIUS = 0.1


def plan_cartesian_line(fk: Callable[[np.ndarray], Pose], ik: Callable[[Pose, np.ndarray], np.ndarray],
                        q_start, goal_pose: Pose, limits: JointLimits, max_speed: float = 0.10,
                        max_acceleration: float = 0.5, max_jerk: float = 5.0,
                        max_angular_speed: float = 1.0, max_angular_acceleration: float = 5.0,
                        max_angular_jerk: float = 50.0, knot_spacing: float = 0.005,
                        knot_angle: float = 0.05, path_tolerance: float = 1e-3,
                        max_joint_step: float = 0.25, check_dt: float = 0.001) -> JointTrajectory:
    """Move the TCP on a straight line to ``goal_pose`` (orientation slerped), from rest to rest.

    The line is cut into knots every ``knot_spacing`` metres (and ``knot_angle`` radians of
    rotation); IK at each knot, seeded with the previous solution, gives a joint path that a
    C2 cubic spline joins.  A 1-DOF ruckig profile times the path under the Cartesian limits
    (linear ones scaled by the line length, angular ones by the rotation angle, whichever is
    tighter).  If the joint path then breaks a joint velocity, acceleration or jerk limit, the
    profile is slowed uniformly: scaling its limits by (c, c², c³) stretches time by exactly
    1/c, so the slowdown that fits is computed, not searched for.

    Between knots the TCP may stray from the line; it is measured at the midpoints (position,
    plus orientation error times :data:`ROTATION_RADIUS`) and the knots are halved until it is
    within ``path_tolerance``.  ``ik`` must reach each knot within ``path_tolerance / 10`` and
    :data:`IK_ORIENTATION_TOLERANCE`; a joint step above ``max_joint_step`` radians between knots
    is bisected up to :data:`JUMP_BISECTIONS` times and refused as an IK branch change if it
    does not shrink; failures raise :class:`UnreachableError`.
    """
    dof = check_limits_object(limits)
    q0 = as_vector("q_start", q_start, dof)
    check_in_range("q_start", q0, limits)
    if not isinstance(goal_pose, Pose):
        raise MotionInputError(f"goal_pose must be a Pose, got {type(goal_pose).__name__}")
    if not (np.all(np.isfinite(goal_pose.position)) and np.all(np.isfinite(goal_pose.orientation))):
        raise MotionInputError(f"goal_pose has a non-finite component: {goal_pose}")
    for name, value in (("max_speed", max_speed), ("max_acceleration", max_acceleration),
                        ("max_jerk", max_jerk), ("max_angular_speed", max_angular_speed),
                        ("max_angular_acceleration", max_angular_acceleration),
                        ("max_angular_jerk", max_angular_jerk), ("knot_spacing", knot_spacing),
                        ("knot_angle", knot_angle), ("path_tolerance", path_tolerance)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise MotionInputError(f"{name} must be a positive number, got {value!r}")

    start = fk(q0)
    p0, p1 = start.position, goal_pose.position
    length = float(np.linalg.norm(p1 - p0))
    angle = quaternion_angle(start.orientation, goal_pose.orientation)
    if length < 1e-9 and angle < 1e-9:
        return plan_joint_motion(q0, q0, limits)

    turn = _slerp_between(start.orientation, goal_pose.orientation)

    def pose_at(u: float) -> Pose:
        return Pose(p0 + u * (p1 - p0), turn(u))

    def reach(u: float, seed: np.ndarray) -> np.ndarray:
        target = pose_at(u)
        try:
            q = np.asarray(ik(target, seed), dtype=float).reshape(dof)
        except UnreachableError as exc:
            raise UnreachableError(f"straight line to {goal_pose.position.round(4).tolist()}: "
                                   f"no IK solution {100 * u:.0f}% of the way ({exc})") from exc
        if not np.all(np.isfinite(q)):
            raise UnreachableError(f"straight line: IK returned {q} {100 * u:.0f}% of the way")
        reached = fk(q)
        err_p = float(np.linalg.norm(reached.position - target.position))
        err_r = quaternion_angle(reached.orientation, target.orientation)
        if err_p > 0.1 * path_tolerance or err_r > IK_ORIENTATION_TOLERANCE:
            raise UnreachableError(f"straight line: IK misses the line by {err_p:.3g} m and {err_r:.3g} rad "
                                   f"{100 * u:.0f}% of the way")
        return q

    def walk(u_a: float, q_a: np.ndarray, u_b: float, depth: int) -> list[tuple[float, np.ndarray]]:
        """Knots from u_a (exclusive) to u_b; a big joint step is bisected until it shrinks.

        A joint that merely moves fast takes proportionally smaller steps on finer knots; an IK
        branch change keeps its jump however fine the knots, and is refused.
        """
        q_b = reach(u_b, q_a)
        step = np.abs(q_b - q_a)
        if np.max(step) <= max_joint_step:
            return [(u_b, q_b)]
        if depth == 0:
            j = int(np.argmax(step))
            raise UnreachableError(
                f"straight line: joint {j + 1} jumps by {step[j]:.3f} rad {100 * u_b:.0f}% of the way "
                "(an IK branch change or a singularity on the line)")
        mid = 0.5 * (u_a + u_b)
        left = walk(u_a, q_a, mid, depth - 1)
        return left + walk(mid, left[-1][1], u_b, depth - 1)

    def solve(n_intervals: int):
        grid = np.linspace(0.0, 1.0, n_intervals + 1)
        found = [(0.0, q0)]
        for u in grid[1:]:
            found += walk(found[-1][0], found[-1][1], float(u), JUMP_BISECTIONS)
        knots = np.array([u for u, _ in found])
        qs = [q for _, q in found]
        q_knots = np.array(qs)
        spline = CubicSpline(knots, q_knots, axis=0, bc_type="not-a-knot")
        mids = 0.5 * (knots[:-1] + knots[1:])
        deviation = 0.0
        for u, q in zip(mids, spline(mids)):
            reached, wanted = fk(q), pose_at(float(u))
            deviation = max(deviation, float(np.linalg.norm(reached.position - wanted.position)),
                            ROTATION_RADIUS * quaternion_angle(reached.orientation, wanted.orientation))
        return knots, q_knots, deviation

    n_intervals = max(2, math.ceil(length / knot_spacing), math.ceil(angle / knot_angle))
    for _ in range(3):
        knots, q_knots, deviation = solve(n_intervals)
        if deviation <= path_tolerance:
            break
        n_intervals *= 2
    else:
        raise MotionError(f"straight line: the joint path strays {deviation:.3g} m from the line "
                          f"(tolerance {path_tolerance} m)")
    for k, q in enumerate(q_knots):
        check_in_range(f"IK solution on the line ({100 * knots[k]:.0f}%)", q, limits)

    # Limits on u: the tighter of the linear and the angular ones.
    def per_unit(linear: float, angular: float) -> float:
        out = math.inf
        if length > 1e-9:
            out = min(out, linear / length)
        if angle > 1e-9:
            out = min(out, angular / angle)
        return out

    u_limits = np.array([per_unit(max_speed, max_angular_speed),
                         per_unit(max_acceleration, max_angular_acceleration),
                         per_unit(max_jerk, max_angular_jerk)])
    spline = CubicSpline(knots, q_knots, axis=0, bc_type="not-a-knot")
    vmax, amax, jmax = (np.asarray(x, dtype=float) for x in
                        (limits.max_velocity, limits.max_acceleration, limits.max_jerk))
    slowdown = 1.0
    for _ in range(6):
        timing = _time_path(u_limits / np.array([slowdown, slowdown**2, slowdown**3]))
        # Dense samples plus both sides of every switch of the profile's constant-jerk phases:
        # joint jerk jumps there, so its peak can sit exactly on a switch.
        switches = np.cumsum(timing.profiles[0][0].t)[:-1]
        ts = np.unique(np.clip(np.concatenate([np.arange(0.0, timing.duration, check_dt), [timing.duration],
                                               switches - 1e-9, switches + 1e-9]), 0.0, timing.duration))
        _, qd, qdd, qddd = compose(spline, *sample_profile(timing, ts))
        need = max(np.max(np.abs(qd) / vmax), math.sqrt(np.max(np.abs(qdd) / amax)),
                   np.cbrt(np.max(np.abs(qddd) / jmax)))
        if need <= 1.0:
            break
        slowdown *= need * 1.02  # sampled peaks may hide a slightly higher one between samples
    else:
        raise MotionError("straight line: could not slow the motion enough to respect the joint limits")
    seg = PathSegment(knots, q_knots, timing, max_path_deviation=deviation, slowdown=slowdown, u_limits=u_limits)
    traj = JointTrajectory([seg])
    problems = traj.violations(limits, dt=2 * check_dt, tol=1e-6)  # independent, through at()
    if problems:
        raise MotionError("straight line breaks the joint limits: " + "; ".join(problems[:3]))
    return traj


def _time_path(u_limits: np.ndarray) -> ruckig.Trajectory:
    """The time-optimal rest-to-rest profile of the path parameter from 0 to 1."""
    v, a, j = (np.array([float(x)]) for x in u_limits)
    limits = JointLimits(lower=np.array([-1.0]), upper=np.array([2.0]), max_velocity=v,
                         max_acceleration=a, max_jerk=j)
    zero = np.zeros(1)
    try:
        return ruckig_piece(zero, zero, zero, np.ones(1), zero, limits).trajectory
    except MotionError as exc:
        raise MotionError(f"straight line: {exc}") from exc
