"""The mobile-base interface that base skills are written against.

A :class:`MobileBase` is a planar, velocity-driven robot (a differential drive): it reports
its pose ``(x, y, yaw)`` in the world, follows a :class:`skills.velocity.VelocityProfile` of
its body velocity ``(v, ω)`` without blocking, comes to rest within its jerk limits on
:meth:`MobileBase.stop`, and reads its range sensors.  ``scenes`` implements it for a
simulated Pioneer 3-DX; a driver for a real base would implement the same protocol.

Units are SI; ``v`` is forward speed along the body's ``x`` axis, ``ω`` the yaw rate
(counter-clockwise positive, seen from above).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["BaseLimits", "BasePose", "RangeScan", "MobileBase"]


@dataclass(frozen=True)
class BaseLimits:
    """Speed, acceleration and jerk limits of the body velocity ``(v, ω)``."""

    max_linear_velocity: float
    max_angular_velocity: float
    max_linear_acceleration: float
    max_angular_acceleration: float
    max_linear_jerk: float
    max_angular_jerk: float

    @property
    def max_velocity(self) -> np.ndarray:
        return np.array([self.max_linear_velocity, self.max_angular_velocity])

    @property
    def max_acceleration(self) -> np.ndarray:
        return np.array([self.max_linear_acceleration, self.max_angular_acceleration])

    @property
    def max_jerk(self) -> np.ndarray:
        return np.array([self.max_linear_jerk, self.max_angular_jerk])


@dataclass(frozen=True)
class BasePose:
    """Planar pose of the base: position in metres, heading ``yaw`` in radians."""

    x: float
    y: float
    yaw: float

    def as_list(self) -> list[float]:
        return [float(self.x), float(self.y), float(self.yaw)]


@dataclass(frozen=True)
class RangeScan:
    """One reading of the range sensors.

    ``angles`` are the sensors' directions in the body frame (0 = straight ahead, positive to
    the left), ``ranges`` the free distance from each sensor along its direction (``max_range``
    when nothing is seen), and ``origins`` the sensors' positions in the body frame (n, 2).
    """

    angles: np.ndarray
    ranges: np.ndarray
    origins: np.ndarray
    max_range: float


@runtime_checkable
class MobileBase(Protocol):
    """A velocity-controlled planar base with range sensors."""

    name: str
    limits: BaseLimits
    footprint: tuple[float, float]  # length, width of the body in metres

    def time(self) -> float:
        """The base's clock in seconds (simulation time in simulation)."""
        ...

    def pose(self) -> BasePose:
        ...

    def velocity(self) -> np.ndarray:
        """Current body velocity ``(v, ω)``."""
        ...

    def acceleration(self) -> np.ndarray:
        """Current body acceleration ``(dv/dt, dω/dt)``."""
        ...

    def execute_velocity(self, profile) -> None:
        """Start following a velocity profile (non-blocking); it replaces any profile under way.

        The profile must start at the current velocity and acceleration; after its end the
        base holds the profile's target velocity.
        """
        ...

    def active_profile(self):
        """The profile being followed (``None`` at rest before any)."""
        ...

    def stop(self) -> None:
        """Come to rest as fast as the jerk limits allow, starting now."""
        ...

    def ranges(self) -> RangeScan:
        ...
