"""Trajectory types: a :class:`JointTrajectory` is a time-indexed chain of pieces.

Every motion a skill starts is a :class:`JointTrajectory`; each of its pieces knows its
position, velocity and acceleration at any local time:

* :class:`RuckigSegment` -- a precomputed time-optimal, jerk-limited ruckig trajectory between
  two joint states (:mod:`skills.motion.joint` plans them);
* :class:`PathSegment` -- a joint path ``q(u)`` along a straight Cartesian line (a C2 cubic
  spline through IK solutions) timed by a 1-DOF ruckig profile of ``u`` in [0, 1]
  (:mod:`skills.motion.cartesian` plans them).

Other pieces (the benchmark's quintic baseline) subclass :class:`Segment`.
"""

from __future__ import annotations

import bisect
from typing import Iterable, Sequence

import numpy as np
import ruckig
from scipy.interpolate import CubicSpline

from skills.errors import MotionError
from skills.motion.limits import MotionInputError, check_limits
from skills.robot import JointLimits

__all__ = ["JOIN_TOLERANCE", "Segment", "RuckigSegment", "PathSegment", "JointTrajectory", "compose",
           "sample_profile"]

#: Joint states at the join of two pieces must agree this closely to be concatenated.
JOIN_TOLERANCE = {"position": 1e-6, "velocity": 1e-6, "acceleration": 1e-5}
#: Step used for the central finite difference of acceleration that yields jerk.  Ruckig's
#: acceleration is piecewise linear, so the difference is exact away from the switching times.
_JERK_STEP = 1e-5


class Segment:
    """A piece of a trajectory on local time [0, duration]."""

    duration: float
    optimal_duration: float
    dof: int

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def position_at(self, t: float) -> list[float]:
        """The joint positions of :meth:`at` as floats (an arm's controller needs only these, every step)."""
        return np.asarray(self.at(t)[0], dtype=float).tolist()

    def jerk(self, t: float) -> np.ndarray:
        """Jerk by a central difference of acceleration, kept inside this piece."""
        lo, hi = max(0.0, t - _JERK_STEP), min(self.duration, t + _JERK_STEP)
        if hi <= lo:
            return np.zeros(self.dof)
        return (self.at(hi)[2] - self.at(lo)[2]) / (hi - lo)

    def sample_many(self, ts: np.ndarray):
        """``q, qd, qdd, qddd`` at local times ``ts`` (arrays of shape (len(ts), dof))."""
        out = np.empty((4, len(ts), self.dof))
        for k, t in enumerate(ts):
            out[0, k], out[1, k], out[2, k] = self.at(t)
            out[3, k] = self.jerk(t)
        return tuple(out)

    @property
    def start_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.at(0.0)

    @property
    def final_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.at(self.duration)


class RuckigSegment(Segment):
    """A precomputed ruckig trajectory; ``at`` calls ruckig's own ``at_time`` (about 1 µs)."""

    def __init__(self, trajectory: ruckig.Trajectory):
        self.trajectory = trajectory
        self.duration = float(trajectory.duration)
        #: ruckig's result is time-optimal for its boundary states and limits.
        self.optimal_duration = self.duration
        self.dof = int(trajectory.degrees_of_freedom)

    def at(self, t: float):
        p, v, a = self.trajectory.at_time(min(max(t, 0.0), self.duration))
        return np.array(p), np.array(v), np.array(a)

    def position_at(self, t: float) -> list[float]:
        return list(self.trajectory.at_time(min(max(t, 0.0), self.duration))[0])

    def position_extrema(self) -> list[tuple[float, float]]:
        return [(b.min, b.max) for b in self.trajectory.position_extrema]


class PathSegment(Segment):
    """A geometric joint path ``q(u)`` (cubic spline, u in [0, 1]) timed by a 1-DOF ruckig profile.

    ``q'(u)`` and ``q''(u)`` are exact spline derivatives, so velocity and acceleration follow by
    the chain rule: ``qd = q' ud`` and ``qdd = q'' ud² + q' udd``.
    """

    def __init__(self, knots: np.ndarray, q_knots: np.ndarray, timing: ruckig.Trajectory,
                 max_path_deviation: float = float("nan"), slowdown: float = 1.0,
                 u_limits: np.ndarray | None = None):
        #: nominal velocity, acceleration and jerk limits of the path parameter u (before slowdown).
        self.u_limits = None if u_limits is None else np.asarray(u_limits, dtype=float)
        self.knots = np.asarray(knots, dtype=float)
        self.q_knots = np.asarray(q_knots, dtype=float)
        self.spline = CubicSpline(self.knots, self.q_knots, axis=0, bc_type="not-a-knot")
        c = self.spline.c  # (4, n_intervals, dof), c[m] multiplies (u - u_i)^(3 - m)
        self._coef = [np.ascontiguousarray(c[:, i, :]) for i in range(c.shape[1])]
        self._knot_list = self.knots.tolist()
        self.timing = timing
        self.duration = float(timing.duration)
        #: the timing profile is ruckig-optimal along this path for the (slowed) path limits.
        self.optimal_duration = self.duration
        self.dof = self.q_knots.shape[1]
        #: largest distance of the TCP from the line found between IK knots (metres).
        self.max_path_deviation = max_path_deviation
        #: factor by which the nominal Cartesian profile was slowed to respect joint limits.
        self.slowdown = slowdown

    def at(self, t: float):
        (u,), (ud,), (udd,) = self.timing.at_time(min(max(t, 0.0), self.duration))
        i = min(max(bisect.bisect_right(self._knot_list, u) - 1, 0), len(self._coef) - 1)
        d = u - self._knot_list[i]
        basis = np.array([[d * d * d, d * d, d, 1.0], [3.0 * d * d, 2.0 * d, 1.0, 0.0], [6.0 * d, 2.0, 0.0, 0.0]])
        q, dq, ddq = basis @ self._coef[i]
        return q, dq * ud, ddq * (ud * ud) + dq * udd

    def position_at(self, t: float) -> list[float]:
        (u,), _, _ = self.timing.at_time(min(max(t, 0.0), self.duration))
        i = min(max(bisect.bisect_right(self._knot_list, u) - 1, 0), len(self._coef) - 1)
        d = u - self._knot_list[i]
        # two rows, not one: the product's first row is then bit for bit that of at()'s three-row
        # basis (BLAS takes another kernel for a single row, which rounds differently)
        basis = np.array([[d * d * d, d * d, d, 1.0], [3.0 * d * d, 2.0 * d, 1.0, 0.0]])
        return (basis @ self._coef[i])[0].tolist()

    def sample_many(self, ts: np.ndarray):
        """Vectorised samples with the exact chain-rule jerk (the profile's jerk is piecewise constant)."""
        u, ud, udd, uddd = sample_profile(self.timing, np.clip(np.asarray(ts, dtype=float), 0.0, self.duration))
        return compose(self.spline, u, ud, udd, uddd)


class JointTrajectory:
    """A chain of pieces on one clock; ``at(t)`` is clamped to the end states outside [0, duration]."""

    def __init__(self, segments: Sequence[Segment]):
        segments = tuple(segments)
        if not segments:
            raise MotionInputError("a trajectory needs at least one piece")
        dof = segments[0].dof
        for k, seg in enumerate(segments):
            if seg.dof != dof:
                raise MotionInputError(f"piece {k} has {seg.dof} joints, piece 0 has {dof}")
        for k in range(1, len(segments)):
            _check_join(segments[k - 1].final_state, segments[k].start_state, k)
        self._segments = segments
        starts = np.concatenate([[0.0], np.cumsum([s.duration for s in segments])])
        self._starts = starts[:-1].tolist()
        self.duration = float(starts[-1])
        self.dof = dof
        self._start = segments[0].start_state
        self._final = segments[-1].final_state

    # -- construction

    @classmethod
    def concatenate(cls, trajectories: Iterable["JointTrajectory"]) -> "JointTrajectory":
        """One trajectory that runs the given ones back to back (their joins must match)."""
        segments: list[Segment] = []
        for traj in trajectories:
            segments.extend(traj.segments)
        return cls(segments)

    def then(self, other: "JointTrajectory") -> "JointTrajectory":
        return JointTrajectory.concatenate([self, other])

    # -- queries

    @property
    def segments(self) -> tuple[Segment, ...]:
        return self._segments

    @property
    def optimal_duration(self) -> float:
        """Sum of the optimal durations of the pieces (equals ``duration`` for ruckig pieces)."""
        return float(sum(s.optimal_duration for s in self._segments))

    @property
    def start_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return tuple(x.copy() for x in self._start)

    @property
    def final_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return tuple(x.copy() for x in self._final)

    def _locate(self, t: float) -> tuple[Segment, float]:
        i = bisect.bisect_right(self._starts, t) - 1
        return self._segments[i], t - self._starts[i]

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions, velocities and accelerations at time ``t`` (s)."""
        if t <= 0.0:
            return self.start_state
        if t >= self.duration:
            return self.final_state
        seg, local = self._locate(t)
        return seg.at(local)

    def position_at(self, t: float) -> list[float]:
        """``at(t)[0]`` as floats, without the velocities and accelerations (the arm's per-step target)."""
        if t <= 0.0:
            return np.asarray(self._start[0], dtype=float).tolist()
        if t >= self.duration:
            return np.asarray(self._final[0], dtype=float).tolist()
        seg, local = self._locate(t)
        return seg.position_at(local)

    def jerk_at(self, t: float) -> np.ndarray:
        if t < 0.0 or t > self.duration:
            return np.zeros(self.dof)
        seg, local = self._locate(min(t, self.duration))
        return seg.jerk(local)

    def sample(self, dt: float = 0.001):
        """Dense samples ``(t, q, qd, qdd, qddd)`` every ``dt`` seconds, end point included."""
        if not dt > 0:
            raise MotionInputError(f"dt must be positive, got {dt}")
        t = np.arange(0.0, self.duration, dt)
        if t.size == 0 or t[-1] < self.duration - 1e-12:
            t = np.append(t, self.duration)
        out = np.empty((4, t.size, self.dof))
        starts = np.asarray(self._starts)
        index = np.searchsorted(starts, t, side="right") - 1
        index[t >= self.duration] = len(self._segments) - 1
        for i in np.unique(index):
            rows = np.flatnonzero(index == i)
            seg = self._segments[i]
            local = np.minimum(t[rows] - starts[i], seg.duration)
            for dst, values in zip(out, seg.sample_many(local)):
                dst[rows] = values
        return (t, *out)

    def violations(self, limits: JointLimits, dt: float = 0.001, tol: float = 1e-6) -> list[str]:
        """:func:`check_limits` on dense samples of this trajectory (jerk included)."""
        t, q, qd, qdd, qddd = self.sample(dt)
        return check_limits(t, q, qd, qdd, limits, tol=tol, qddd=qddd)

    def __repr__(self) -> str:
        kinds = ",".join(type(s).__name__.replace("Segment", "") for s in self._segments)
        return f"JointTrajectory(dof={self.dof}, duration={self.duration:.4f}s, pieces=[{kinds}])"


def _check_join(end, start, k: int) -> None:
    for name, a, b in zip(("position", "velocity", "acceleration"), end, start):
        gap = np.abs(np.asarray(a) - np.asarray(b))
        if np.any(gap > JOIN_TOLERANCE[name]):
            j = int(np.argmax(gap))
            raise MotionError(
                f"pieces {k - 1} and {k} do not join: joint {j + 1} {name} differs by {gap[j]:.3g}"
            )


def compose(spline: CubicSpline, u, ud, udd, uddd):
    """Joint ``q, qd, qdd, qddd`` of the path ``spline(u)`` timed by ``u(t)`` (chain rule)."""
    qp, qpp, qppp = spline(u, 1), spline(u, 2), spline(u, 3)
    ud, udd, uddd = ud[:, None], udd[:, None], uddd[:, None]
    return (spline(u), qp * ud, qpp * ud**2 + qp * udd, qppp * ud**3 + 3 * qpp * ud * udd + qp * uddd)


def sample_profile(timing: ruckig.Trajectory, ts: np.ndarray):
    """Exact ``u, ud, udd, uddd`` of a rest-to-rest 1-DOF ruckig profile at times ``ts``.

    Evaluated from the profile's seven constant-jerk phases, vectorised (no per-sample calls).
    """
    prof = timing.profiles[0][0]
    if prof.brake.duration > 0:  # pragma: no cover - a profile from rest never brakes
        raise MotionError("internal: the path profile starts with a brake phase")
    starts = np.concatenate([[0.0], np.cumsum(prof.t)])
    k = np.clip(np.searchsorted(starts, ts, side="right") - 1, 0, len(prof.t) - 1)
    dt = ts - starts[k]
    p0, v0, a0, j = (np.asarray(x, dtype=float)[k] for x in (prof.p, prof.v, prof.a, prof.j))
    return (p0 + dt * (v0 + dt * (a0 / 2 + dt * j / 6)), v0 + dt * (a0 + dt * j / 2), a0 + dt * j, j)
