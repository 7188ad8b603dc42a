"""Joint-space planning with ruckig: time-optimal, jerk-limited, time-synchronised motion.

:func:`plan_joint_motion` goes from one joint state to another, :func:`plan_through` passes
through waypoints without stopping (the community edition of ruckig has no intermediate
waypoints, so such a motion is a chain of single-target pieces with non-zero velocities at the
joins), :func:`plan_stop` comes to rest as fast as the jerk limits allow.  Ruckig guarantees
velocity, acceleration and jerk for its pieces; the position extrema of every piece are checked
against the joint range, and a planner that cannot comply raises
:class:`~skills.errors.MotionError` (or :class:`~skills.motion.limits.MotionInputError`) naming
the joint.  Chained pieces do not share ruckig's guarantee of time-optimality for the whole
chain: each piece is optimal for its own boundary states.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import ruckig

from skills.errors import MotionError
from skills.motion.limits import (as_vector, check_in_range, check_limits_object, check_speed,
                                  check_waypoints)
from skills.motion.trajectory import JointTrajectory, RuckigSegment
from skills.robot import JointLimits

__all__ = ["ruckig_piece", "plan_joint_motion", "plan_through", "plan_stop", "VIA_VELOCITY_SCALES",
           "VIA_REFINE_FACTORS"]


def ruckig_piece(q0, v0, a0, q1, v1, limits: JointLimits, interface=None) -> RuckigSegment:
    dof = limits.dof
    inp = ruckig.InputParameter(dof)
    inp.current_position = list(q0)
    inp.current_velocity = list(v0)
    inp.current_acceleration = list(a0)
    inp.target_position = list(q1)
    inp.target_velocity = list(v1)
    inp.target_acceleration = [0.0] * dof
    if interface is not None:
        inp.control_interface = interface
    traj = ruckig.Trajectory(dof)
    vmax = np.asarray(limits.max_velocity, dtype=float)
    amax = np.asarray(limits.max_acceleration, dtype=float)
    jmax = np.asarray(limits.max_jerk, dtype=float)
    failure = ""
    for shrink in _LIMIT_SHRINKS:
        # Ruckig 0.19 fails ("error in step 1") on exact profile-type boundaries, e.g. a 0.1 rad
        # rest-to-rest move with a = 5, j = 50 (2a³/j² = 0.1).  Retrying with the acceleration
        # and jerk limits a hair lower steps off the boundary and still respects the limits.
        inp.max_velocity = list(vmax)
        inp.max_acceleration = list(amax * shrink)
        inp.max_jerk = list(jmax * shrink)
        try:
            result = ruckig.Ruckig(dof).calculate(inp, traj)
        except ruckig.RuckigError as exc:
            failure = str(exc).strip().splitlines()[0]
            continue
        if result in (ruckig.Result.Working, ruckig.Result.Finished):
            return RuckigSegment(traj)
        failure = result.name
        if result != ruckig.Result.ErrorExecutionTimeCalculation:
            break
    raise MotionError(f"ruckig could not plan the motion ({failure})")


#: Factors by which the acceleration and jerk limits are lowered when ruckig trips on a boundary.
_LIMIT_SHRINKS = (1.0, 1.0 - 1e-9, 1.0 - 1e-7, 1.0 - 1e-5)


def check_extrema(seg: RuckigSegment, limits: JointLimits, what: str, tol: float = 1e-9) -> None:
    for j, (lo, hi) in enumerate(seg.position_extrema()):
        if lo < limits.lower[j] - tol or hi > limits.upper[j] + tol:
            raise MotionError(
                f"{what}: joint {j + 1} would travel to [{lo:.4g}, {hi:.4g}] rad, "
                f"outside its range [{limits.lower[j]:.4g}, {limits.upper[j]:.4g}]"
            )


def plan_joint_motion(q_start, q_goal, limits: JointLimits, v_start=None, a_start=None,
                      v_goal=None) -> JointTrajectory:
    """Time-optimal, jerk-limited, time-synchronised motion from one joint state to another."""
    dof = check_limits_object(limits)
    q0 = as_vector("q_start", q_start, dof)
    q1 = as_vector("q_goal", q_goal, dof)
    v0 = np.zeros(dof) if v_start is None else as_vector("v_start", v_start, dof)
    a0 = np.zeros(dof) if a_start is None else as_vector("a_start", a_start, dof)
    v1 = np.zeros(dof) if v_goal is None else as_vector("v_goal", v_goal, dof)
    check_in_range("q_start", q0, limits)
    check_in_range("q_goal", q1, limits)
    check_speed("v_start", v0, limits.max_velocity, "rad/s")
    check_speed("a_start", a0, limits.max_acceleration, "rad/s²")
    check_speed("v_goal", v1, limits.max_velocity, "rad/s")
    seg = ruckig_piece(q0, v0, a0, q1, v1, limits)
    check_extrema(seg, limits, "joint motion")
    return JointTrajectory([seg])


def _via_velocities(waypoints: np.ndarray, limits: JointLimits, scale: float) -> np.ndarray:
    """Direction-consistent velocities at the inner waypoints.

    Each segment's mean joint velocity is taken from its rest-to-rest ruckig duration.  A joint
    keeps moving through a waypoint only where it moves the same way before and after; it then
    gets ``scale`` times the smaller of the two mean velocities (a minmod rule that never aims
    past a neighbour), clipped to the joint's limit.
    """
    n, dof = waypoints.shape
    means = np.zeros((n - 1, dof))
    for k in range(n - 1):
        seg = ruckig_piece(waypoints[k], np.zeros(dof), np.zeros(dof), waypoints[k + 1], np.zeros(dof), limits)
        if seg.duration > 0:
            means[k] = (waypoints[k + 1] - waypoints[k]) / seg.duration
    before, after = means[:-1], means[1:]
    same_way = np.sign(before) * np.sign(after) > 0
    v = np.where(same_way, np.sign(after) * np.minimum(np.abs(before), np.abs(after)) * scale, 0.0)
    return np.clip(v, -np.asarray(limits.max_velocity), np.asarray(limits.max_velocity))


#: Candidate scales of the via-point velocities; 0 is the stop-at-every-waypoint chain, so the
#: chosen chain is never slower than stopping.
VIA_VELOCITY_SCALES = (0.0, 0.5, 1.0, 1.5, 2.0)


def plan_through(waypoints, limits: JointLimits, v_start=None, a_start=None,
                 via_velocities=None, scales: Sequence[float] = VIA_VELOCITY_SCALES,
                 refine_passes: int = 2) -> JointTrajectory:
    """Pass through joint waypoints without stopping, ending at rest on the last one.

    Ruckig's community edition has no intermediate waypoints, so the motion is a chain of
    single-target ruckig pieces whose target velocities at inner waypoints are non-zero.
    Unless ``via_velocities`` (shape (n-2, dof)) are given, the heuristic of
    :func:`_via_velocities` is tried at each scale in ``scales`` and the fastest chain that stays
    within the joint range is kept; then each waypoint's velocity is refined on its own
    (``refine_passes`` rounds of :data:`VIA_REFINE_FACTORS`), keeping only changes that shorten
    the two pieces meeting there.  Stopping at every waypoint is always among the candidates, so
    the chain is never slower than that.
    """
    dof = check_limits_object(limits)
    wps = check_waypoints(waypoints, dof, limits)
    v0 = np.zeros(dof) if v_start is None else as_vector("v_start", v_start, dof)
    a0 = np.zeros(dof) if a_start is None else as_vector("a_start", a_start, dof)
    check_speed("v_start", v0, limits.max_velocity, "rad/s")
    check_speed("a_start", a0, limits.max_acceleration, "rad/s²")
    n = wps.shape[0]

    def piece(k: int, vel: np.ndarray) -> RuckigSegment:
        seg = ruckig_piece(wps[k], vel[k], a0 if k == 0 else np.zeros(dof), wps[k + 1], vel[k + 1], limits)
        check_extrema(seg, limits, f"motion from waypoint {k} to {k + 1}")
        return seg

    def velocities(vias: np.ndarray) -> np.ndarray:
        return np.vstack([v0, vias, np.zeros(dof)])

    if via_velocities is not None:
        vias = np.asarray(via_velocities, dtype=float).reshape(n - 2, dof) if n > 2 else np.zeros((0, dof))
        for k, v in enumerate(vias):
            check_speed(f"via velocity {k + 1}", as_vector(f"via velocity {k + 1}", v, dof),
                         limits.max_velocity, "rad/s")
        vel = velocities(vias)
        return JointTrajectory([piece(k, vel) for k in range(n - 1)])

    # 1. The heuristic at several global scales (0 = stop everywhere, always feasible).
    best, errors = None, []
    for scale in sorted(set(float(s) for s in scales) | {0.0}):
        vel = velocities(_via_velocities(wps, limits, scale))
        try:
            pieces = [piece(k, vel) for k in range(n - 1)]
        except MotionError as exc:  # e.g. an overshoot would leave the joint range
            errors.append(str(exc))
            continue
        if best is None or sum(p.duration for p in pieces) < sum(p.duration for p in best[1]) - 1e-9:
            best = (vel, pieces)
    if best is None:
        raise MotionError("no chain through the waypoints stays within the limits: " + "; ".join(errors))
    vel, pieces = best[0].copy(), list(best[1])
    # 2. Refine each waypoint's velocity alone: it only changes the two pieces that meet there.
    vmax = np.asarray(limits.max_velocity, dtype=float)
    for _ in range(refine_passes):
        for i in range(1, n - 1):
            if not np.any(vel[i]):
                continue
            current = pieces[i - 1].duration + pieces[i].duration
            for factor in VIA_REFINE_FACTORS:
                trial = vel.copy()
                trial[i] = np.clip(vel[i] * factor, -vmax, vmax)
                try:
                    before, after = piece(i - 1, trial), piece(i, trial)
                except MotionError:
                    continue
                if before.duration + after.duration < current - 1e-9:
                    vel, pieces[i - 1], pieces[i] = trial, before, after
                    current = before.duration + after.duration
    return JointTrajectory(pieces)


#: Factors tried on one waypoint's velocity while refining a chain.
VIA_REFINE_FACTORS = (0.0, 0.6, 0.85, 1.2, 1.6)


def plan_stop(q, qd, qdd, limits: JointLimits) -> JointTrajectory:
    """Come to rest from the state ``(q, qd, qdd)`` as fast as the jerk limits allow.

    Uses ruckig's velocity interface (target velocity and acceleration zero).  It never refuses
    for reasons of range: a stop near a joint limit is still the best thing to do.  A state whose
    acceleration drives a joint past its speed limit faster than the jerk limit can remove that
    acceleration overshoots the speed limit briefly; states taken from a trajectory planned here
    never do.
    """
    dof = check_limits_object(limits)
    q = as_vector("q", q, dof)
    qd = as_vector("qd", qd, dof)
    qdd = as_vector("qdd", qdd, dof)
    seg = ruckig_piece(q, qd, qdd, q, np.zeros(dof), limits, interface=ruckig.ControlInterface.Velocity)
    return JointTrajectory([seg])
