"""The motion benchmark's baseline: rest-to-rest quintic polynomials stretched to the limits.

A joint move becomes one quintic ``q0 + Δ(10τ³ − 15τ⁴ + 6τ⁵)`` (τ = t / T) per segment, a
straight line keeps its joint path and gets a quintic timing of its path parameter; each is
stretched until the same velocity and acceleration limits hold.  Jerk is not limited.  Only
:mod:`benchmarks.motion` compares against it; the skills never plan with it.
"""

from __future__ import annotations

import math

import numpy as np

from skills.motion.limits import MotionInputError, check_limits_object, check_waypoints
from skills.motion.trajectory import JointTrajectory, PathSegment, Segment, compose
from skills.robot import JointLimits

__all__ = ["QuinticSegment", "QuinticPathSegment", "plan_quintic_through", "plan_quintic_path"]


class QuinticSegment(Segment):
    """Rest-to-rest quintic ``q0 + Δ(10τ³ − 15τ⁴ + 6τ⁵)``, τ = t / T (the benchmark baseline)."""

    #: peak of ds/dτ and |d²s/dτ²| of the quintic blend: 15/8 and 10/√3.
    PEAK_VELOCITY = 1.875
    PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)

    def __init__(self, q0: np.ndarray, q1: np.ndarray, duration: float):
        self.q0 = np.asarray(q0, dtype=float)
        self.delta = np.asarray(q1, dtype=float) - self.q0
        self.duration = float(duration)
        #: the shortest duration for which this quintic respects the limits it was stretched to.
        self.optimal_duration = self.duration
        self.dof = len(self.q0)

    def _tau(self, t: float) -> float:
        return 0.0 if self.duration <= 0 else min(max(t / self.duration, 0.0), 1.0)

    def at(self, t: float):
        x, T = self._tau(t), self.duration
        if T <= 0:
            return self.q0 + self.delta, np.zeros(self.dof), np.zeros(self.dof)
        s = x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
        sd = 30.0 * x * x * (1.0 - x) ** 2 / T
        sdd = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / (T * T)
        return self.q0 + self.delta * s, self.delta * sd, self.delta * sdd

    def sample_many(self, ts: np.ndarray):
        ts = np.asarray(ts, dtype=float)
        if self.duration <= 0:
            q = np.tile(self.q0 + self.delta, (len(ts), 1))
            return q, np.zeros_like(q), np.zeros_like(q), np.zeros_like(q)
        T = self.duration
        x = np.clip(ts / T, 0.0, 1.0)[:, None]
        s = x**3 * (10.0 + x * (-15.0 + 6.0 * x))
        sd = 30.0 * x**2 * (1.0 - x) ** 2 / T
        sdd = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / T**2
        sddd = (60.0 - 360.0 * x + 360.0 * x**2) / T**3
        return self.q0 + self.delta * s, self.delta * sd, self.delta * sdd, self.delta * sddd

    def jerk(self, t: float) -> np.ndarray:
        x, T = self._tau(t), self.duration
        if T <= 0:
            return np.zeros(self.dof)
        return self.delta * (60.0 - 360.0 * x + 360.0 * x * x) / T**3


def plan_quintic_through(waypoints, limits: JointLimits) -> JointTrajectory:
    """The benchmark baseline: stop at every waypoint, one quintic per segment.

    A rest-to-rest quintic over Δ in time T peaks at 15/8·|Δ|/T in velocity and 10/√3·|Δ|/T² in
    acceleration, so the shortest T that keeps every joint within its velocity and acceleration
    limits follows in closed form.  Jerk is not limited (it is 60·|Δ|/T³ at the ends).
    """
    dof = check_limits_object(limits)
    wps = check_waypoints(waypoints, dof, limits)
    vmax, amax = np.asarray(limits.max_velocity, float), np.asarray(limits.max_acceleration, float)
    pieces = []
    for k in range(len(wps) - 1):
        delta = np.abs(wps[k + 1] - wps[k])
        T = float(max(np.max(QuinticSegment.PEAK_VELOCITY * delta / vmax),
                      np.max(np.sqrt(QuinticSegment.PEAK_ACCELERATION * delta / amax))))
        pieces.append(QuinticSegment(wps[k], wps[k + 1], T))
    return JointTrajectory(pieces)


class QuinticPathSegment(Segment):
    """The baseline on a straight line: the same joint path ``q(u)`` timed by a quintic blend.

    ``u(t) = 10τ³ − 15τ⁴ + 6τ⁵`` with ``τ = t / T``: rest to rest like the ruckig profile, but
    with unbounded jerk; ``T`` is stretched until the path's velocity and acceleration limits and
    the joints' velocity and acceleration limits hold.
    """

    def __init__(self, path: "PathSegment", duration: float):
        self.spline = path.spline
        self.duration = float(duration)
        self.optimal_duration = self.duration
        self.dof = path.dof

    def _profile(self, ts: np.ndarray):
        T = self.duration
        x = np.clip(np.asarray(ts, dtype=float) / T, 0.0, 1.0)
        u = x**3 * (10.0 + x * (-15.0 + 6.0 * x))
        ud = 30.0 * x**2 * (1.0 - x) ** 2 / T
        udd = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / T**2
        uddd = (60.0 - 360.0 * x + 360.0 * x**2) / T**3
        return u, ud, udd, uddd

    def at(self, t: float):
        q, qd, qdd, _ = self.sample_many(np.array([t]))
        return q[0], qd[0], qdd[0]

    def jerk(self, t: float) -> np.ndarray:
        return self.sample_many(np.array([t]))[3][0]

    def sample_many(self, ts: np.ndarray):
        return compose(self.spline, *self._profile(ts))


def plan_quintic_path(path: "PathSegment", limits: JointLimits, check_dt: float = 0.001) -> JointTrajectory:
    """Baseline for a straight line: the shortest quintic timing of ``path`` within the same limits.

    The path parameter's limits are the ones the ruckig line was planned with
    (``path.u_limits``); joint velocity and acceleration scale as 1/T and 1/T², so the
    stretch that makes them hold follows from the peaks at T = 1.
    """
    if path.u_limits is None:
        raise MotionInputError("plan_quintic_path needs a PathSegment from plan_cartesian_line")
    v_u, a_u = float(path.u_limits[0]), float(path.u_limits[1])
    T = max(QuinticSegment.PEAK_VELOCITY / v_u, math.sqrt(QuinticSegment.PEAK_ACCELERATION / a_u))
    unit = QuinticPathSegment(path, 1.0)
    ts = np.linspace(0.0, 1.0, max(200, int(1.0 / check_dt)))
    _, qd, qdd, _ = unit.sample_many(ts)
    vmax, amax = np.asarray(limits.max_velocity, float), np.asarray(limits.max_acceleration, float)
    T = max(T, float(np.max(np.abs(qd) / vmax)), math.sqrt(float(np.max(np.abs(qdd) / amax))))
    return JointTrajectory([QuinticPathSegment(path, T * 1.001)])
