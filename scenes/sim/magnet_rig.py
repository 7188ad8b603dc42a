"""The WAM holding the camera's magnet: :class:`skills.endoscope.CameraRig` in simulation.

The WAM's base stands beside the abdominal simulator; its magnet's face stays ``clearance``
above the wall, axis down, yaw fixed (so the image's axes stay put in the world).  A magnet path
from a skill (``(x, y)`` along the wall, jerk-limited) is sampled at every physics step, turned
into joints by the pure-numpy IK that keeps the WAM away from its joint limits
(:mod:`scenes.robots.wam_kinematics`: one Newton step per physics step,
:meth:`~scenes.robots.wam_kinematics.WamKinematics.track_step`, none while the magnet rests), and followed by the arm's position drives through an
ordinary :class:`scenes.sim.arm.PyBulletArm` trajectory.  Every commanded sample is kept
(:attr:`WamMagnetRig.log`) so the scenario can check the jerk at every step.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
import pybullet as p

from scenes.robots.wam import WAM_HOME, wam_model
from scenes.robots.wam_kinematics import WamKinematics
from scenes.sim.arm import PyBulletArm
from scenes.sim.magnetic_camera import COUPLING, MagneticCamera, MagneticCoupling, coupling_limits, pose_matrix
from scenes.sim.world import World
from skills.endoscope import MagnetLimits, ViewPreset
from skills.errors import UnreachableError
from skills.robot import Pose, RGBDImage

__all__ = ["WamMagnetRig", "WAM_BASE_POSE"]

#: The WAM's DH frame 0 in the abdomen's frame: beyond the +x end of the simulator, shoulder
#: 50 cm above the cavity floor, facing it (-x); the open -y side stays free for the outside view.
WAM_BASE_POSE = Pose(np.array([0.62, 0.0, 0.50]), np.array([0.0, 0.0, 1.0, 0.0]))
#: The magnet keeps its face-down orientation with this yaw (magnet x along world x).
MAGNET_ROTATION = np.diag([1.0, -1.0, -1.0])
#: While the magnet rests, the IK is skipped once the joints move less than this per physics
#: step [rad] (the null-space drift decays geometrically; stopping it there is a velocity step
#: of 1.2e-6 rad/s, a jerk of 0.02 rad/s³ at 120 Hz against the WAM's 30).
RESTING_JOINT_STEP = 1e-8


class _Stream:
    """A joint trajectory computed on demand: IK of the rig's current magnet path at each sample."""

    duration = 1.0e9  # the rig replaces the path, never the trajectory

    def __init__(self, rig: "WamMagnetRig"):
        self.rig = rig
        self.t0 = rig.world.time

    def at(self, t: float):
        q = self.rig._joints_at(self.t0 + t)
        n = len(q)
        return q, np.zeros(n), np.zeros(n)


class WamMagnetRig:
    """The WAM, its magnet and the magnetic camera inside the abdomen.

    Parameters
    ----------
    world:
        The world, with the abdomen built in it.
    wall_z, wall_thickness:
        The wall's inner face height and thickness [m].
    start_xy:
        Where magnet and camera start on the wall [m].
    region:
        Where the magnet may go: ((x_min, x_max), (y_min, y_max)) [m].
    presets:
        The named views (:class:`ViewPreset`).
    """

    def __init__(self, world: World, wall_z: float, wall_thickness: float, start_xy, region,
                 presets: Mapping[str, ViewPreset], coupling: MagneticCoupling = COUPLING,
                 fov_deg: float = 70.0, rate_hz: float = 10.0, seed: int = 0):
        self.world = world
        self.coupling = coupling
        self._region = tuple(tuple(map(float, r)) for r in region)
        self._presets = dict(presets)
        self._limits = coupling_limits(wall_thickness, coupling)
        self.magnet_z = wall_z + wall_thickness + coupling.clearance
        self._magnet_template = np.eye(4)  # the magnet's pose but for its (x, y): face down, fixed yaw
        self._magnet_template[:3, :3] = MAGNET_ROTATION
        self._magnet_template[2, 3] = self.magnet_z
        self.kinematics = WamKinematics(WAM_BASE_POSE.matrix(), seed=seed)
        start_xy = np.asarray(start_xy, dtype=float)
        q0 = self.kinematics.inverse(self._magnet_matrix(start_xy), seed=np.array(WAM_HOME)).q
        self.arm = PyBulletArm(world, wam_model(), base_pose=WAM_BASE_POSE, initial_positions=q0, seed=seed)
        self._tcp_link = self.arm.links["tcp"]
        self._q = q0.copy()
        self._q_t = world.time
        self._q_xy = start_xy.copy()
        self._joint_step = 0.0
        self._path = None
        self._path_t0 = world.time
        self._hold_xy = start_xy.copy()
        self._fault = ""
        self._halted = ""
        self.log: list[tuple[float, np.ndarray, np.ndarray]] = []  # (t, magnet xy commanded, q commanded)
        self.camera = MagneticCamera(world, self._magnet_face_pose, start_xy, wall_z, wall_thickness, coupling,
                                     fov_deg=fov_deg, rate_hz=rate_hz, seed=seed, magnet_face=self._magnet_face)
        self.arm.execute(_Stream(self))

    # -- poses ---------------------------------------------------------------------------------
    def _magnet_matrix(self, xy) -> np.ndarray:
        out = self._magnet_template.copy()
        out[0, 3], out[1, 3] = xy[0], xy[1]
        return out

    def _magnet_face_pose(self) -> np.ndarray:
        """The measured pose of the magnet's face (the WAM's TCP as the physics has it)."""
        s = p.getLinkState(self.arm.body, self._tcp_link, computeForwardKinematics=True,
                           physicsClientId=self.world.client)
        return pose_matrix(s[4], s[5])

    def _magnet_face(self):
        """The magnet's face for the coupling's physics step: position and x axis, as floats."""
        s = p.getLinkState(self.arm.body, self._tcp_link, computeForwardKinematics=True,
                           physicsClientId=self.world.client)
        x, y, z, w = s[5]
        return s[4], (1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w))

    def _commanded_xy(self, t: float):
        if self._path is None:
            return self._hold_xy.copy(), np.zeros(2), np.zeros(2)
        p, v, a = self._path.at(t - self._path_t0)
        return np.asarray(p, float), np.asarray(v, float), np.asarray(a, float)

    def _commanded_position(self, t: float) -> np.ndarray:
        """The commanded magnet (x, y) at ``t`` (what the IK needs at every physics step)."""
        if self._path is None:
            return self._hold_xy.copy()
        return np.asarray(self._path.at(t - self._path_t0)[0], float)

    def _joints_at(self, t: float) -> np.ndarray:
        if abs(t - self._q_t) < 1e-9:
            return self._q.copy()
        xy = self._commanded_position(t)
        if self._joint_step < RESTING_JOINT_STEP and xy[0] == self._q_xy[0] and xy[1] == self._q_xy[1]:
            q = self._q  # the magnet rests and the elbow's drift has died out: nothing to solve
        else:
            try:
                q = self.kinematics.track_step(self._magnet_matrix(xy), self._q)
            except UnreachableError as exc:
                self._fault = self._fault or str(exc)
                return self._q.copy()
        if t > self._q_t:  # the arm asks for now and the next step: keep the latest
            self._joint_step = float(np.max(np.abs(q - self._q)))
            self._q, self._q_t, self._q_xy = q, t, xy
            self.log.append((t, xy, q))
        return q.copy()

    # -- CameraRig -----------------------------------------------------------------------------
    def time(self) -> float:
        return self.world.time

    def frame(self) -> RGBDImage | None:
        return self.camera.latest_frame()

    def limits(self) -> MagnetLimits:
        return self._limits

    def magnet_state(self):
        return self._commanded_xy(self.world.time)

    def follow(self, path) -> None:
        if self._halted:
            raise UnreachableError(f"the camera arm is halted ({self._halted})")
        (xlo, xhi), (ylo, yhi) = self._region
        end = np.asarray(path.at(path.duration)[0], dtype=float)
        if not (xlo - 1e-6 <= end[0] <= xhi + 1e-6 and ylo - 1e-6 <= end[1] <= yhi + 1e-6):
            raise UnreachableError(f"magnet goal {np.round(end, 3).tolist()} m lies outside the wall region "
                                   f"{self._region}")
        self._hold_xy = end
        self._path, self._path_t0 = path, self.world.time

    def emergency_stop(self, reason: str = "emergency stop") -> None:
        """Brake the magnet now (jerk-limited, from its commanded state) and refuse every later path."""
        if self._halted:
            return
        from skills.endoscope import plan_magnet_path

        p, v, a = self._commanded_xy(self.world.time)
        if np.linalg.norm(v) > 1e-9 or np.linalg.norm(a) > 1e-9:
            path = plan_magnet_path((p, v, a), p, self._limits, self._region)
            self._hold_xy = np.asarray(path.at(path.duration)[0], dtype=float)
            self._path, self._path_t0 = path, self.world.time
        self._halted = reason

    def separation(self) -> float:
        return self.camera.hall_separation()

    def fault(self) -> str:
        return self._fault

    def wall_region(self):
        return self._region

    def image_axes(self) -> np.ndarray:
        # the lens looks down with its x along the magnet's x and its y along world -y
        return np.array([[1.0, 0.0], [0.0, -1.0]])

    def field_of_view(self) -> float:
        return self.camera.field_of_view

    def set_field_of_view(self, fov_deg: float) -> float:
        return self.camera.set_field_of_view(fov_deg)

    def view_presets(self) -> Mapping[str, ViewPreset]:
        return dict(self._presets)
