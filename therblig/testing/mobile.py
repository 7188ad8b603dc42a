"""A fake mobile base: the Pioneer's interface without physics, for base skills and teleoperation trees."""

from __future__ import annotations

import numpy as np

from skills.errors import ConfigurationError
from skills.mobile_base import BaseLimits, BasePose, RangeScan

__all__ = ["FakeMobileBase"]

TICK = 0.1  # s: the default step, one tree tick


class FakeMobileBase:
    """A differential drive that follows every velocity profile exactly; :meth:`step` advances it.

    It implements :class:`skills.mobile_base.MobileBase`.  Range readings are scripted:
    ``base.see_obstacle(0.4)`` makes every sensor read 0.4 m until ``base.clear_view()``.
    """

    def __init__(self, limits: BaseLimits | None = None, *, name: str = "fake-base",
                 footprint: tuple[float, float] = (0.45, 0.38), sensor_angles=None, max_range: float = 5.0):
        self.name, self.footprint = name, footprint
        self.limits = limits or BaseLimits(0.8, 1.5, 0.6, 2.0, 3.0, 8.0)
        self.angles = np.radians(np.asarray(sensor_angles if sensor_angles is not None
                                            else (-90, -50, -30, -10, 10, 30, 50, 90), dtype=float))
        self.max_range = float(max_range)
        self.clock = 0.0
        self._pose = np.zeros(3)
        self._profile = None
        self._t0 = 0.0
        self._held = np.zeros(2)  # velocity held with no profile (after stop: zero)
        self._ranges = np.full(len(self.angles), self.max_range)
        self.stops = 0

    def time(self) -> float:
        return self.clock

    def pose(self) -> BasePose:
        return BasePose(*(float(x) for x in self._pose))

    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        if self._profile is None:
            return self._held.copy(), np.zeros(2)
        _, v, a = self._profile.at(self.clock - self._t0)
        return np.asarray(v, float), np.asarray(a, float)

    def velocity(self) -> np.ndarray:
        return self._state()[0]

    def acceleration(self) -> np.ndarray:
        return self._state()[1]

    def execute_velocity(self, profile) -> None:
        self._profile, self._t0 = profile, self.clock

    def active_profile(self):
        return self._profile

    def stop(self) -> None:
        from skills.velocity import plan_velocity

        self.stops += 1
        v, a = self._state()
        self.execute_velocity(plan_velocity(v, a, np.zeros(2), self.limits))

    def ranges(self) -> RangeScan:
        origins = np.zeros((len(self.angles), 2))
        return RangeScan(self.angles.copy(), self._ranges.copy(), origins, self.max_range)

    def see_obstacle(self, distance: float) -> None:
        if not 0.0 <= distance <= self.max_range:
            raise ConfigurationError(f"obstacle distance must lie in [0, {self.max_range}] m, got {distance}")
        self._ranges[:] = distance

    def clear_view(self) -> None:
        self._ranges[:] = self.max_range

    def step(self, dt: float = TICK) -> None:
        """Advance the clock by ``dt`` and move the base with its commanded velocity (midpoint rule)."""
        if dt <= 0:
            raise ConfigurationError(f"step: dt must be positive, got {dt}")
        v0 = self.velocity()
        self.clock += dt
        v1 = self.velocity()
        v, w = (v0 + v1) / 2
        yaw = self._pose[2] + w * dt / 2
        self._pose += (v * np.cos(yaw) * dt, v * np.sin(yaw) * dt, w * dt)
