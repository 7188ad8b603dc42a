"""Jerk-limited body-velocity profiles for a mobile base (ruckig's velocity interface) and the
skills that drive a :class:`skills.mobile_base.MobileBase` with them.

A :class:`VelocityProfile` takes the 2-DOF body velocity ``(v, ω)`` from its current value and
acceleration to a target velocity within the acceleration and jerk limits, time-optimally;
after its end the target velocity is held.  The "position" ruckig integrates alongside is the
distance travelled and the heading turned, which gives the braking distance of a stop.
"""

from __future__ import annotations

import numpy as np
import ruckig

from skills.base import Skill, SkillResult
from skills.errors import ConfigurationError, MotionError
from skills.mobile_base import BaseLimits, MobileBase

__all__ = ["VelocityProfile", "plan_velocity", "braking_distance", "DriveAtVelocity", "StopBase"]

#: Factors by which acceleration and jerk limits are lowered when ruckig trips on a boundary.
_LIMIT_SHRINKS = (1.0, 1.0 - 1e-9, 1.0 - 1e-7)
AT_REST = 1e-3  # m/s and rad/s: slower than this counts as standing still


class VelocityProfile:
    """A planned change of body velocity; ``at(t)`` is relative to the profile's start."""

    def __init__(self, trajectory: ruckig.Trajectory, target: np.ndarray):
        self.trajectory = trajectory
        self.duration = float(trajectory.duration)
        self.target = np.asarray(target, dtype=float)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(travelled [m, rad], velocity (v, ω), acceleration) at time ``t`` after the start."""
        t = max(0.0, float(t))
        if t <= self.duration:
            p, v, a = self.trajectory.at_time(t)
            return np.array(p), np.array(v), np.array(a)
        p, _, _ = self.trajectory.at_time(self.duration)
        return np.array(p) + self.target * (t - self.duration), self.target.copy(), np.zeros(2)

    @property
    def travelled(self) -> np.ndarray:
        """Distance and heading change until the target velocity is reached."""
        return self.at(self.duration)[0]


def _check_velocity(name: str, value, bound: np.ndarray) -> np.ndarray:
    v = np.asarray(value, dtype=float).reshape(-1)
    if v.shape != (2,) or not np.all(np.isfinite(v)):
        raise ConfigurationError(f"{name} must be two finite numbers (v, ω), got {value!r}")
    if np.any(np.abs(v) > bound + 1e-9):
        raise ConfigurationError(f"{name} {v.tolist()} exceeds the base's speed limits {bound.tolist()}")
    return v


def plan_velocity(velocity, acceleration, target, limits: BaseLimits) -> VelocityProfile:
    """The time-optimal jerk-limited profile from ``(velocity, acceleration)`` to ``target``."""
    target = _check_velocity("target velocity", target, limits.max_velocity)
    v0 = np.asarray(velocity, dtype=float).reshape(2)
    a0 = np.asarray(acceleration, dtype=float).reshape(2)
    inp = ruckig.InputParameter(2)
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.current_position = [0.0, 0.0]
    inp.current_velocity = v0.tolist()
    inp.current_acceleration = a0.tolist()
    inp.target_velocity = target.tolist()
    inp.target_acceleration = [0.0, 0.0]
    inp.max_velocity = limits.max_velocity.tolist()
    failure = ""
    for shrink in _LIMIT_SHRINKS:
        inp.max_acceleration = (limits.max_acceleration * shrink).tolist()
        inp.max_jerk = (limits.max_jerk * shrink).tolist()
        traj = ruckig.Trajectory(2)
        try:
            result = ruckig.Ruckig(2).calculate(inp, traj)
        except ruckig.RuckigError as exc:
            failure = str(exc).strip().splitlines()[0]
            continue
        if result in (ruckig.Result.Working, ruckig.Result.Finished):
            return VelocityProfile(traj, target)
        failure = result.name
    raise MotionError(f"ruckig could not plan the velocity change ({failure})")


def braking_distance(base: MobileBase) -> float:
    """How far (m, signed along the body's x axis) the base rolls if it stops now."""
    profile = plan_velocity(base.velocity(), base.acceleration(), [0.0, 0.0], base.limits)
    return float(profile.travelled[0])


class DriveAtVelocity(Skill):
    """Reach the body velocity ``(v, ω)`` with a jerk-limited profile and hold it.

    The skill keeps RUNNING while it holds the velocity: it ends only when it is cancelled
    (preempted) by whatever decides what the base does next.  Cancelling stops the base only
    if no one else has given the base a new profile since.
    """

    name = "drive_at_velocity"

    def __init__(self, base: MobileBase, velocity):
        self.base = base
        self.target = _check_velocity("drive velocity", velocity, base.limits.max_velocity)
        self.profile: VelocityProfile | None = None

    def start(self) -> None:
        self.profile = plan_velocity(self.base.velocity(), self.base.acceleration(), self.target, self.base.limits)
        self.base.execute_velocity(self.profile)

    def step(self) -> SkillResult:
        if self.profile is None:
            return SkillResult.failure("the drive was not started")
        if self.base.active_profile() is not self.profile:
            return SkillResult.failure("another controller took over the base")
        return SkillResult.running()

    def cancel(self) -> None:
        if self.profile is not None and self.base.active_profile() is self.profile:
            self.base.stop()


class StopBase(Skill):
    """Bring the base to rest within its jerk limits; succeeds once it stands still."""

    name = "stop_base"

    def __init__(self, base: MobileBase):
        self.base = base

    def start(self) -> None:
        self.base.stop()

    def step(self) -> SkillResult:
        moving = np.any(np.abs(self.base.velocity()) > AT_REST) or np.any(np.abs(self.base.acceleration()) > 1e-2)
        return SkillResult.running("decelerating") if moving else SkillResult.success()
