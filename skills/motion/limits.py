"""Checks of motion requests and of sampled motions against joint limits.

Input checks (shapes, finite numbers, the joint range, speeds) raise :class:`MotionInputError`
naming the joint; :func:`check_limits` names every joint and quantity that leaves its limit in a
sampled motion, :func:`peak_jerk` measures the largest jerk of a trajectory.
"""

from __future__ import annotations

import numpy as np

from skills.errors import ConfigurationError, MotionError
from skills.robot import JointLimits

__all__ = ["MotionInputError", "as_vector", "check_limits_object", "check_in_range", "check_speed",
           "check_waypoints", "check_limits", "peak_jerk"]


class MotionInputError(MotionError, ConfigurationError):
    """A motion request is malformed (wrong shape, NaN, outside the joint limits, bad limits).

    It is both a :class:`MotionError` (planning failed) and a :class:`ConfigurationError`
    (a ``ValueError``: the caller passed a value the planner cannot use).
    """



def as_vector(name: str, value, dof: int) -> np.ndarray:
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


def check_limits_object(limits: JointLimits) -> int:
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


def check_in_range(name: str, q: np.ndarray, limits: JointLimits, tol: float = 1e-9) -> None:
    for j in range(len(q)):
        if q[j] < limits.lower[j] - tol or q[j] > limits.upper[j] + tol:
            raise MotionInputError(
                f"{name} of joint {j + 1} is {q[j]:.6g} rad, outside its range "
                f"[{limits.lower[j]:.6g}, {limits.upper[j]:.6g}]"
            )


def check_speed(name: str, v: np.ndarray, bound: np.ndarray, unit: str, tol: float = 1e-9) -> None:
    for j in range(len(v)):
        if abs(v[j]) > bound[j] + tol:
            raise MotionInputError(f"{name} of joint {j + 1} is {v[j]:.6g} {unit}, above its limit {bound[j]:.6g}")


def check_waypoints(waypoints, dof: int, limits: JointLimits) -> np.ndarray:
    """``waypoints`` as an (n >= 2, dof) array of finite configurations inside the joint range."""
    try:
        wps = np.asarray(waypoints, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MotionInputError(f"waypoints must be an (n, {dof}) array of numbers") from exc
    if wps.ndim != 2 or wps.shape[1] != dof or wps.shape[0] < 2:
        raise MotionInputError(f"waypoints must have shape (n >= 2, {dof}), got {wps.shape}")
    for k, wp in enumerate(wps):
        as_vector(f"waypoint {k}", wp, dof)
        check_in_range(f"waypoint {k}", wp, limits)
    return wps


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
