"""A simulated differential-drive base in PyBullet: kinematic, with a ring of sonars.

It implements :class:`skills.mobile_base.MobileBase` from a robot file's figures (default: the
Pioneer 3-DX of :mod:`scenes.robots.pioneer`).  Simplifications, on purpose: the body is one box
of the published footprint (the wheels and the caster are drawn but the box is the collision
shape), and the base is kinematic -- every physics step its pose integrates the body velocity
``(v, ω)`` of the profile it follows (no wheel slip, no dynamics).
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from scenes.robots import DEFAULT_MOBILE_BASE, get_robot
from scenes.robots.pioneer import PioneerSpec
from scenes.sim.world import World
from skills.errors import ConfigurationError
from skills.mobile_base import BasePose, RangeScan
from skills.velocity import VelocityProfile, plan_velocity

__all__ = ["DiffDriveBase"]


def _quat(yaw: float) -> list[float]:
    return [0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)]


class DiffDriveBase:
    """A :class:`skills.mobile_base.MobileBase` in a :class:`World`.

    ``robot`` is a registry name (default ``"pioneer3dx"``) or a spec with the fields of
    :class:`~scenes.robots.pioneer.PioneerSpec`.  ``obstacles`` are body ids whose contacts with
    the body are counted as collisions (:attr:`collisions`, one per contact episode).
    """

    def __init__(self, world: World, pose: BasePose = BasePose(0.0, 0.0, 0.0),
                 robot: str | PioneerSpec = DEFAULT_MOBILE_BASE, obstacles: tuple[int, ...] = ()):
        spec = get_robot(robot, kind="mobile_base") if isinstance(robot, str) else robot
        self.world = world
        self.spec = spec
        self.name = spec.name
        self.limits = spec.limits
        self.footprint = (spec.body_length, spec.body_width)
        self._c = world.client
        self._x, self._y, self._yaw = float(pose.x), float(pose.y), float(pose.yaw)
        self._profile: VelocityProfile | None = None
        self._profile_t0 = 0.0
        self._vel = np.zeros(2)
        self._acc = np.zeros(2)
        self.obstacles = tuple(obstacles)
        self.collisions = 0
        self.in_contact = False
        self.body = self._build()
        self._half_z = (spec.body_height - spec.ground_clearance) / 2.0
        self._z = spec.ground_clearance + self._half_z
        self._place()
        world.add_step_callback(self._on_step)

    # -- model ---------------------------------------------------------------------------
    def _build(self) -> int:
        s, c = self.spec, self._c
        half = [s.body_length / 2, s.body_width / 2, (s.body_height - s.ground_clearance) / 2]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.75, 0.1, 0.1, 1], physicsClientId=c)
        r = s.wheel_diameter / 2
        wheel_vis = p.createVisualShape(p.GEOM_CYLINDER, radius=r, length=0.05, rgbaColor=[0.1, 0.1, 0.1, 1],
                                        physicsClientId=c)
        caster_vis = p.createVisualShape(p.GEOM_SPHERE, radius=0.04, rgbaColor=[0.2, 0.2, 0.2, 1], physicsClientId=c)
        z_axle = r - (s.ground_clearance + half[2])
        roll = p.getQuaternionFromEuler([math.pi / 2, 0, 0])
        return p.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
            linkMasses=[0.0, 0.0, 0.0], linkCollisionShapeIndices=[-1, -1, -1],
            linkVisualShapeIndices=[wheel_vis, wheel_vis, caster_vis],
            linkPositions=[[0, s.wheel_track / 2, z_axle], [0, -s.wheel_track / 2, z_axle],
                           [-0.18, 0, 0.04 - (s.ground_clearance + half[2])]],
            linkOrientations=[roll, roll, [0, 0, 0, 1]], linkInertialFramePositions=[[0, 0, 0]] * 3,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * 3, linkParentIndices=[0, 0, 0],
            linkJointTypes=[p.JOINT_FIXED] * 3, linkJointAxis=[[0, 0, 1]] * 3, physicsClientId=c)

    def _place(self) -> None:
        p.resetBasePositionAndOrientation(self.body, [self._x, self._y, self._z], _quat(self._yaw),
                                          physicsClientId=self._c)

    def _on_step(self, world: World) -> None:
        dt = world.timestep
        if self._profile is not None:
            _, v_new, a_new = self._profile.at(world.time + dt - self._profile_t0)
        else:
            v_new, a_new = np.zeros(2), np.zeros(2)
        v_mid = 0.5 * (self._vel + v_new)
        yaw_mid = self._yaw + 0.5 * v_mid[1] * dt
        self._x += v_mid[0] * math.cos(yaw_mid) * dt
        self._y += v_mid[0] * math.sin(yaw_mid) * dt
        self._yaw = math.atan2(math.sin(self._yaw + v_mid[1] * dt), math.cos(self._yaw + v_mid[1] * dt))
        self._vel, self._acc = np.asarray(v_new, dtype=float), np.asarray(a_new, dtype=float)
        self._place()
        touching = any(p.getClosestPoints(self.body, o, 0.0, physicsClientId=self._c) for o in self.obstacles)
        if touching and not self.in_contact:
            self.collisions += 1
        self.in_contact = bool(touching)

    def wheel_speeds(self, velocity) -> np.ndarray:
        """Left and right wheel rim speeds (m/s) for the body velocity ``(v, ω)``."""
        v, w = np.asarray(velocity, dtype=float)
        half = self.spec.wheel_track / 2.0
        return np.array([v - w * half, v + w * half])

    # -- MobileBase ----------------------------------------------------------------------
    def time(self) -> float:
        return self.world.time

    def pose(self) -> BasePose:
        return BasePose(self._x, self._y, self._yaw)

    def velocity(self) -> np.ndarray:
        return self._vel.copy()

    def acceleration(self) -> np.ndarray:
        return self._acc.copy()

    def execute_velocity(self, profile: VelocityProfile) -> None:
        if np.any(np.abs(self.wheel_speeds(profile.target)) > self.spec.max_linear_velocity + 1e-9):
            raise ConfigurationError(f"body velocity {profile.target.tolist()} needs wheel speeds beyond "
                                     f"{self.spec.max_linear_velocity} m/s")
        self._profile = profile
        self._profile_t0 = self.world.time

    def active_profile(self) -> VelocityProfile | None:
        return self._profile

    def stop(self) -> None:
        self.execute_velocity(plan_velocity(self._vel, self._acc, [0.0, 0.0], self.limits))

    def ranges(self) -> RangeScan:
        s = self.spec
        angles = s.sonar_angles
        hl, hw = s.body_length / 2, s.body_width / 2
        with np.errstate(divide="ignore"):
            reach = np.minimum(hl / np.abs(np.cos(angles)), hw / np.abs(np.sin(angles)))
        origins = (reach + 1e-3)[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        c, sn = math.cos(self._yaw), math.sin(self._yaw)
        rot = np.array([[c, -sn], [sn, c]])
        start = origins @ rot.T + [self._x, self._y]
        # a sonar reports the nearest echo within its beam: three rays across the cone
        cone = np.deg2rad(s.sonar_cone_deg) * np.array([-1.0, 0.0, 1.0])
        ray_angles = (angles[:, None] + cone[None, :] + self._yaw).ravel()
        ray_start = np.repeat(start, len(cone), axis=0)
        end = ray_start + s.sonar_max_range * np.stack([np.cos(ray_angles), np.sin(ray_angles)], axis=1)
        z = np.full((len(ray_angles), 1), s.sonar_height)
        hits = p.rayTestBatch(np.hstack([ray_start, z]).tolist(), np.hstack([end, z]).tolist(),
                              physicsClientId=self._c)
        ray_ranges = np.array([h[2] * s.sonar_max_range if h[0] >= 0 else s.sonar_max_range for h in hits])
        ranges = ray_ranges.reshape(len(angles), len(cone)).min(axis=1)
        return RangeScan(angles, ranges, origins, s.sonar_max_range)
