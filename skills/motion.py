"""Robot-agnostic, jerk-limited motion generation with ruckig.

Every motion a skill starts is a :class:`JointTrajectory`: a time-indexed chain of pieces, each
of which knows its position, velocity and acceleration at any local time.  Three kinds of
pieces exist:

* :class:`RuckigSegment` -- a time-optimal, jerk-limited, time-synchronised ruckig trajectory
  between two joint states (the community edition of ruckig has no intermediate waypoints, so
  motions through waypoints are chains of these, with non-zero velocities at the joins);
* :class:`PathSegment` -- a straight Cartesian line: a 1-DOF ruckig profile on the normalised
  path parameter ``u`` in [0, 1], composed with a C2 cubic spline ``q(u)`` through inverse-
  kinematics solutions at closely spaced points of the line;
* :class:`QuinticSegment` -- the benchmark's baseline, a rest-to-rest quintic polynomial
  stretched until the velocity and acceleration limits hold (jerk is not limited).

The module only needs forward/inverse kinematics as callables, so it runs with any arm (the
tests use small analytic arms).  Planning never returns a trajectory that breaks the limits it
was given: ruckig guarantees velocity, acceleration and jerk for its pieces, the position
extrema of every piece are checked against the joint range, straight lines are checked at dense
samples, and a planner that cannot comply raises :class:`~skills.errors.MotionError` (or a
subclass) naming the joint.  Chained pieces do not share ruckig's guarantee of time-optimality
for the whole chain: each piece is optimal for its own boundary states.
"""

from __future__ import annotations

import bisect
import math
from typing import Callable, Iterable, Sequence

import numpy as np
import ruckig
from scipy.interpolate import CubicSpline

from skills.errors import ConfigurationError, MotionError, UnreachableError
from skills.robot import JointLimits, Pose

__all__ = [
    "MotionInputError",
    "JointTrajectory",
    "RuckigSegment",
    "PathSegment",
    "QuinticSegment",
    "plan_joint_motion",
    "plan_through",
    "plan_cartesian_line",
    "plan_stop",
    "plan_quintic_through",
    "plan_quintic_path",
    "check_limits",
    "peak_jerk",
    "line_deviation",
    "slerp",
    "quaternion_multiply",
    "quaternion_angle",
]

#: Joint states at the join of two pieces must agree this closely to be concatenated.
JOIN_TOLERANCE = {"position": 1e-6, "velocity": 1e-6, "acceleration": 1e-5}
#: Step used for the central finite difference of acceleration that yields jerk.  Ruckig's
#: acceleration is piecewise linear, so the difference is exact away from the switching times.
_JERK_STEP = 1e-5


class MotionInputError(MotionError, ConfigurationError):
    """A motion request is malformed (wrong shape, NaN, outside the joint limits, bad limits).

    It is both a :class:`MotionError` (planning failed) and a :class:`ConfigurationError`
    (a ``ValueError``: the caller passed a value the planner cannot use).
    """


# --------------------------------------------------------------------------- input checking


def _vector(name: str, value, dof: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MotionInputError(f"{name} must be {dof} numbers, got {value!r}") from exc
    if arr.shape != (dof,):
        raise MotionInputError(f"{name} must have shape ({dof},), got shape {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise MotionInputError(f"{name} of joint {int(bad[0]) + 1} is {arr[bad[0]]} (not a finite number)")
    return arr


def _check_limits_object(limits: JointLimits) -> int:
    if not isinstance(limits, JointLimits):
        raise MotionInputError(f"limits must be a JointLimits, got {type(limits).__name__}")
    dof = limits.dof
    if dof < 1:
        raise MotionInputError("limits describe no joints")
    for field in ("lower", "upper", "max_velocity", "max_acceleration", "max_jerk"):
        arr = np.asarray(getattr(limits, field), dtype=float)
        if arr.shape != (dof,) or not np.all(np.isfinite(arr)):
            raise MotionInputError(f"limits.{field} must be {dof} finite numbers, got {arr!r}")
        if field.startswith("max_") and np.any(arr <= 0):
            j = int(np.flatnonzero(arr <= 0)[0])
            raise MotionInputError(f"limits.{field} of joint {j + 1} must be positive, got {arr[j]}")
    if np.any(np.asarray(limits.lower) >= np.asarray(limits.upper)):
        j = int(np.flatnonzero(np.asarray(limits.lower) >= np.asarray(limits.upper))[0])
        raise MotionInputError(f"joint {j + 1}: lower limit {limits.lower[j]} is not below upper {limits.upper[j]}")
    return dof


def _check_in_range(name: str, q: np.ndarray, limits: JointLimits, tol: float = 1e-9) -> None:
    for j in range(len(q)):
        if q[j] < limits.lower[j] - tol or q[j] > limits.upper[j] + tol:
            raise MotionInputError(
                f"{name} of joint {j + 1} is {q[j]:.6g} rad, outside its range "
                f"[{limits.lower[j]:.6g}, {limits.upper[j]:.6g}]"
            )


def _check_speed(name: str, v: np.ndarray, bound: np.ndarray, unit: str, tol: float = 1e-9) -> None:
    for j in range(len(v)):
        if abs(v[j]) > bound[j] + tol:
            raise MotionInputError(f"{name} of joint {j + 1} is {v[j]:.6g} {unit}, above its limit {bound[j]:.6g}")


# --------------------------------------------------------------------------------- pieces


class _Segment:
    """A piece of a trajectory on local time [0, duration]."""

    duration: float
    optimal_duration: float
    dof: int

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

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


class RuckigSegment(_Segment):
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

    def position_extrema(self) -> list[tuple[float, float]]:
        return [(b.min, b.max) for b in self.trajectory.position_extrema]


class PathSegment(_Segment):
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

    def sample_many(self, ts: np.ndarray):
        """Vectorised samples with the exact chain-rule jerk (the profile's jerk is piecewise constant)."""
        u, ud, udd, uddd = _sample_profile(self.timing, np.clip(np.asarray(ts, dtype=float), 0.0, self.duration))
        return _compose(self.spline, u, ud, udd, uddd)


class QuinticSegment(_Segment):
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


# ----------------------------------------------------------------------------- trajectory


class JointTrajectory:
    """A chain of pieces on one clock; ``at(t)`` is clamped to the end states outside [0, duration]."""

    def __init__(self, segments: Sequence[_Segment]):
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
        segments: list[_Segment] = []
        for traj in trajectories:
            segments.extend(traj.segments)
        return cls(segments)

    def then(self, other: "JointTrajectory") -> "JointTrajectory":
        return JointTrajectory.concatenate([self, other])

    # -- queries

    @property
    def segments(self) -> tuple[_Segment, ...]:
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

    def _locate(self, t: float) -> tuple[_Segment, float]:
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


# ------------------------------------------------------------------------------- checking


def check_limits(t, q, qd, qdd, limits: JointLimits, tol: float = 1e-6, qddd=None) -> list[str]:
    """Name every joint and quantity that leaves its limit in the samples (empty when fine).

    One message per joint and quantity, at the worst sample: joint, quantity, time and excess.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    checks = [
        ("position", np.asarray(q, dtype=float), None, "rad"),
        ("velocity", np.asarray(qd, dtype=float), np.asarray(limits.max_velocity), "rad/s"),
        ("acceleration", np.asarray(qdd, dtype=float), np.asarray(limits.max_acceleration), "rad/s²"),
    ]
    if qddd is not None:
        checks.append(("jerk", np.asarray(qddd, dtype=float), np.asarray(limits.max_jerk), "rad/s³"))
    problems: list[str] = []
    lower, upper = np.asarray(limits.lower), np.asarray(limits.upper)
    for name, values, bound, unit in checks:
        if values.shape != (t.size, limits.dof):
            raise MotionInputError(f"{name} samples must have shape ({t.size}, {limits.dof}), got {values.shape}")
        if bound is None:
            excess = np.maximum(values - upper, lower - values)
        else:
            excess = np.abs(values) - bound
        excess = np.where(np.isfinite(excess), excess, np.inf)
        for j in np.flatnonzero(np.max(excess, axis=0) > tol) if t.size else []:
            k = int(np.argmax(excess[:, j]))
            limit = f"[{lower[j]:.6g}, {upper[j]:.6g}]" if bound is None else f"{bound[j]:.6g}"
            problems.append(
                f"joint {j + 1} {name} {values[k, j]:.6g} {unit} exceeds {limit} "
                f"by {excess[k, j]:.3g} at t={t[k]:.4f} s"
            )
    return problems


def peak_jerk(trajectory: JointTrajectory, dt: float = 0.0005) -> float:
    """Largest absolute joint jerk (rad/s³) over dense samples of ``trajectory``."""
    qddd = trajectory.sample(dt)[4]
    return float(np.max(np.abs(qddd))) if qddd.size else 0.0


# ------------------------------------------------------------------------ ruckig planning


def _ruckig_piece(q0, v0, a0, q1, v1, limits: JointLimits, interface=None) -> RuckigSegment:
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


def _check_extrema(seg: RuckigSegment, limits: JointLimits, what: str, tol: float = 1e-9) -> None:
    for j, (lo, hi) in enumerate(seg.position_extrema()):
        if lo < limits.lower[j] - tol or hi > limits.upper[j] + tol:
            raise MotionError(
                f"{what}: joint {j + 1} would travel to [{lo:.4g}, {hi:.4g}] rad, "
                f"outside its range [{limits.lower[j]:.4g}, {limits.upper[j]:.4g}]"
            )


def plan_joint_motion(q_start, q_goal, limits: JointLimits, v_start=None, a_start=None,
                      v_goal=None) -> JointTrajectory:
    """Time-optimal, jerk-limited, time-synchronised motion from one joint state to another."""
    dof = _check_limits_object(limits)
    q0 = _vector("q_start", q_start, dof)
    q1 = _vector("q_goal", q_goal, dof)
    v0 = np.zeros(dof) if v_start is None else _vector("v_start", v_start, dof)
    a0 = np.zeros(dof) if a_start is None else _vector("a_start", a_start, dof)
    v1 = np.zeros(dof) if v_goal is None else _vector("v_goal", v_goal, dof)
    _check_in_range("q_start", q0, limits)
    _check_in_range("q_goal", q1, limits)
    _check_speed("v_start", v0, limits.max_velocity, "rad/s")
    _check_speed("a_start", a0, limits.max_acceleration, "rad/s²")
    _check_speed("v_goal", v1, limits.max_velocity, "rad/s")
    seg = _ruckig_piece(q0, v0, a0, q1, v1, limits)
    _check_extrema(seg, limits, "joint motion")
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
        seg = _ruckig_piece(waypoints[k], np.zeros(dof), np.zeros(dof), waypoints[k + 1], np.zeros(dof), limits)
        if seg.duration > 0:
            means[k] = (waypoints[k + 1] - waypoints[k]) / seg.duration
    before, after = means[:-1], means[1:]
    same_way = np.sign(before) * np.sign(after) > 0
    v = np.where(same_way, np.sign(after) * np.minimum(np.abs(before), np.abs(after)) * scale, 0.0)
    return np.clip(v, -np.asarray(limits.max_velocity), np.asarray(limits.max_velocity))


#: Candidate scales of the via-point velocities; 0 is the stop-at-every-waypoint chain, so the
#: chosen chain is never slower than stopping.
VIA_VELOCITY_SCALES = (0.0, 0.5, 1.0, 1.5, 2.0)


def _waypoints(waypoints, dof: int, limits: JointLimits) -> np.ndarray:
    """``waypoints`` as an (n >= 2, dof) array of finite configurations inside the joint range."""
    try:
        wps = np.asarray(waypoints, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MotionInputError(f"waypoints must be an (n, {dof}) array of numbers") from exc
    if wps.ndim != 2 or wps.shape[1] != dof or wps.shape[0] < 2:
        raise MotionInputError(f"waypoints must have shape (n >= 2, {dof}), got {wps.shape}")
    for k, wp in enumerate(wps):
        _vector(f"waypoint {k}", wp, dof)
        _check_in_range(f"waypoint {k}", wp, limits)
    return wps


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
    dof = _check_limits_object(limits)
    wps = _waypoints(waypoints, dof, limits)
    v0 = np.zeros(dof) if v_start is None else _vector("v_start", v_start, dof)
    a0 = np.zeros(dof) if a_start is None else _vector("a_start", a_start, dof)
    _check_speed("v_start", v0, limits.max_velocity, "rad/s")
    _check_speed("a_start", a0, limits.max_acceleration, "rad/s²")
    n = wps.shape[0]

    def piece(k: int, vel: np.ndarray) -> RuckigSegment:
        seg = _ruckig_piece(wps[k], vel[k], a0 if k == 0 else np.zeros(dof), wps[k + 1], vel[k + 1], limits)
        _check_extrema(seg, limits, f"motion from waypoint {k} to {k + 1}")
        return seg

    def velocities(vias: np.ndarray) -> np.ndarray:
        return np.vstack([v0, vias, np.zeros(dof)])

    if via_velocities is not None:
        vias = np.asarray(via_velocities, dtype=float).reshape(n - 2, dof) if n > 2 else np.zeros((0, dof))
        for k, v in enumerate(vias):
            _check_speed(f"via velocity {k + 1}", _vector(f"via velocity {k + 1}", v, dof),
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
    dof = _check_limits_object(limits)
    q = _vector("q", q, dof)
    qd = _vector("qd", qd, dof)
    qdd = _vector("qdd", qdd, dof)
    seg = _ruckig_piece(q, qd, qdd, q, np.zeros(dof), limits, interface=ruckig.ControlInterface.Velocity)
    return JointTrajectory([seg])


# --------------------------------------------------------------------- Cartesian straight line


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of quaternions (x, y, z, w): rotate by ``b``, then by ``a``."""
    ax, ay, az, aw = np.asarray(a, dtype=float)
    bx, by, bz, bw = np.asarray(b, dtype=float)
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


def quaternion_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Rotation angle (rad) between two unit quaternions (x, y, z, w)."""
    return 2.0 * math.acos(min(1.0, abs(float(np.dot(a, b)))))


def slerp(a: np.ndarray, b: np.ndarray, u: float) -> np.ndarray:
    """Spherical interpolation of unit quaternions (x, y, z, w) at ``u`` in [0, 1], the short way."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    d = float(np.dot(a, b))
    if d < 0.0:  # take the short way round
        b, d = -b, -d
    if d > 0.9999995:
        out = a + u * (b - a)
        return out / np.linalg.norm(out)
    theta = math.acos(d)
    return (math.sin((1 - u) * theta) * a + math.sin(u * theta) * b) / math.sin(theta)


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
    dof = _check_limits_object(limits)
    q0 = _vector("q_start", q_start, dof)
    _check_in_range("q_start", q0, limits)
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

    def pose_at(u: float) -> Pose:
        return Pose(p0 + u * (p1 - p0), slerp(start.orientation, goal_pose.orientation, u))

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
        _check_in_range(f"IK solution on the line ({100 * knots[k]:.0f}%)", q, limits)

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
        _, qd, qdd, qddd = _compose(spline, *_sample_profile(timing, ts))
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
        return _ruckig_piece(zero, zero, zero, np.ones(1), zero, limits).trajectory
    except MotionError as exc:
        raise MotionError(f"straight line: {exc}") from exc


def _compose(spline: CubicSpline, u, ud, udd, uddd):
    """Joint ``q, qd, qdd, qddd`` of the path ``spline(u)`` timed by ``u(t)`` (chain rule)."""
    qp, qpp, qppp = spline(u, 1), spline(u, 2), spline(u, 3)
    ud, udd, uddd = ud[:, None], udd[:, None], uddd[:, None]
    return (spline(u), qp * ud, qpp * ud**2 + qp * udd, qppp * ud**3 + 3 * qpp * ud * udd + qp * uddd)


def _sample_profile(timing: ruckig.Trajectory, ts: np.ndarray):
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


# ------------------------------------------------------------------------ quintic baseline


def plan_quintic_through(waypoints, limits: JointLimits) -> JointTrajectory:
    """The benchmark baseline: stop at every waypoint, one quintic per segment.

    A rest-to-rest quintic over Δ in time T peaks at 15/8·|Δ|/T in velocity and 10/√3·|Δ|/T² in
    acceleration, so the shortest T that keeps every joint within its velocity and acceleration
    limits follows in closed form.  Jerk is not limited (it is 60·|Δ|/T³ at the ends).
    """
    dof = _check_limits_object(limits)
    wps = _waypoints(waypoints, dof, limits)
    vmax, amax = np.asarray(limits.max_velocity, float), np.asarray(limits.max_acceleration, float)
    pieces = []
    for k in range(len(wps) - 1):
        delta = np.abs(wps[k + 1] - wps[k])
        T = float(max(np.max(QuinticSegment.PEAK_VELOCITY * delta / vmax),
                      np.max(np.sqrt(QuinticSegment.PEAK_ACCELERATION * delta / amax))))
        pieces.append(QuinticSegment(wps[k], wps[k + 1], T))
    return JointTrajectory(pieces)


class QuinticPathSegment(_Segment):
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
        return _compose(self.spline, *self._profile(ts))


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

