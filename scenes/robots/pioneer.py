"""The Pioneer 3-DX differential-drive base with a ring of 16 sonars, as data.

The figures come from ../shared/facts/robots.md (datasheet values, approximate) and live in
:data:`PIONEER_3DX` (also :data:`ROBOT`, as the registry lists it).  The wheel track and the
acceleration and jerk limits are not published; the values below are conservative choices.
The simulated base that reads them is :class:`scenes.sim.diff_drive.DiffDriveBase`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from skills.mobile_base import BaseLimits

__all__ = ["PioneerSpec", "PIONEER_3DX", "ROBOT"]


@dataclass(frozen=True)
class PioneerSpec:
    """Published and chosen figures of the Pioneer 3-DX (all SI)."""

    name: str = "pioneer3dx"             # registry name
    title: str = "Pioneer 3-DX"
    kind: str = "mobile_base"
    body_length: float = 0.455            # published
    body_width: float = 0.381             # published
    body_height: float = 0.237            # published
    wheel_diameter: float = 0.195         # published
    mass: float = 9.0                     # published (kg)
    payload: float = 17.0                 # published (kg)
    max_linear_velocity: float = 1.2      # published (m/s)
    max_angular_velocity: float = math.radians(300.0)  # published (rad/s)
    wheel_track: float = 0.33             # APPROXIMATE: distance between the drive wheels
    max_linear_acceleration: float = 0.8  # chosen (m/s²)
    max_angular_acceleration: float = 3.0  # chosen (rad/s²)
    max_linear_jerk: float = 4.0          # chosen (m/s³)
    max_angular_jerk: float = 15.0        # chosen (rad/s³)
    ground_clearance: float = 0.04        # chosen: underside of the body box above the floor
    sonar_height: float = 0.20            # chosen: height of the sonar rings
    sonar_max_range: float = 5.0          # chosen (m)
    sonar_cone_deg: float = 10.0          # chosen: half-angle of a sonar's beam (3 rays: -10, 0, +10 deg)
    # front ring at ±10, ±30, ±50, ±90 degrees; the rear ring mirrors it
    front_sonars_deg: tuple[float, ...] = (90.0, 50.0, 30.0, 10.0, -10.0, -30.0, -50.0, -90.0)

    @property
    def limits(self) -> BaseLimits:
        return BaseLimits(self.max_linear_velocity, self.max_angular_velocity, self.max_linear_acceleration,
                          self.max_angular_acceleration, self.max_linear_jerk, self.max_angular_jerk)

    @property
    def sonar_angles(self) -> np.ndarray:
        front = np.deg2rad(self.front_sonars_deg)
        rear = np.pi - front
        return np.concatenate([front, np.arctan2(np.sin(rear), np.cos(rear))])


PIONEER_3DX = PioneerSpec()

#: The Pioneer 3-DX, as the registry lists it.
ROBOT = PIONEER_3DX
