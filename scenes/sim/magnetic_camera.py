"""The magnetically anchored mini-camera of seed 000 §2.5: a free body inside the abdomen, held
against the wall's inner face by a permanent magnet outside (on the WAM's flange).

Coupling model (all constants in :class:`MagneticCoupling`, :data:`COUPLING`):

* The attraction between the two magnets acts along the line joining them and falls with the
  fourth power of their distance ``d`` (two axial dipoles), capped when they come close:
  ``F(d) = min(F_cap, F_ref · (d_ref / d)^4)``.
* Its component normal to the wall presses the camera on the wall against gravity; Coulomb
  friction (PyBullet's contact, coefficient ``wall_friction``) and viscous drag on the wet wall
  (``wall_drag`` · speed) resist sliding; the lateral component drags the camera along.
  So the camera lags behind a moving magnet, more the faster it moves.
* If the lateral lag grows until the normal component no longer carries the camera's weight,
  it falls: the camera is *lost* (latched) once the magnets are ``lost_separation`` apart.
* A torque keeps the camera's axis and yaw on the magnet's (a diametric magnet pair).

:func:`coupling_limits` derives from these the speed and separation the magnet may use
(:class:`skills.endoscope.MagnetLimits`); the follower never exceeds them.  The camera renders
an RGB-D image (160 × 120 by default) at a fixed rate of simulation time with PyBullet's tiny
renderer; its field of view is adjustable (a zoom lens), which the follower widens to search.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from scenes.sim.world import World
from skills.endoscope import MagnetLimits
from skills.errors import ConfigurationError
from skills.robot import CameraIntrinsics, RGBDImage

__all__ = ["MagneticCoupling", "COUPLING", "attraction", "coupling_limits", "MagneticCamera"]


@dataclass(frozen=True)
class MagneticCoupling:
    """The constants of the camera's magnetic anchoring (SI units).

    camera_size, camera_mass:
        The camera capsule-box (x, y, z) [m] and its mass [kg] (MAGS cameras weigh 20–40 g).
    internal_magnet_depth:
        Depth of the camera's magnet centre below the camera's top face [m].
    clearance:
        Air gap between the external magnet's face and the wall's outer skin [m].
    force_ref, distance_ref:
        Attraction ``F_ref`` [N] at distance ``d_ref`` [m] between magnet face and camera magnet.
    force_cap:
        The attraction never exceeds this [N] (the near field saturates).
    wall_friction:
        Coulomb friction coefficient between camera and wall (wet tissue).
    wall_drag:
        Viscous drag of the wet wall on the sliding camera [N s/m].
    align_stiffness, align_damping:
        Torque [N m/rad] and damping [N m s/rad] that keep the camera's axis and yaw on the magnet's.
    lost_separation:
        The camera counts as lost once the magnets are this far apart [m].
    safety:
        Fraction of the derived loss limits that the follower may use.
    max_acceleration, max_jerk:
        The magnet's Cartesian acceleration [m/s²] and jerk [m/s³] limits (calm camera motion).
        At 5 m/s³ the WAM's joints reached 30.04 rad/s³ (over WAM_MAX_JERK) in the magnet's
        region; 3.5 m/s³ keeps them near 21 rad/s³.  The scenario checks every step.
    """

    camera_size: tuple[float, float, float] = (0.035, 0.022, 0.016)
    camera_mass: float = 0.03
    internal_magnet_depth: float = 0.005
    clearance: float = 0.002
    force_ref: float = 1.5
    distance_ref: float = 0.037
    force_cap: float = 2.5
    wall_friction: float = 0.3
    wall_drag: float = 2.0
    align_stiffness: float = 0.004
    align_damping: float = 0.0004
    lost_separation: float = 0.09
    safety: float = 0.5
    max_acceleration: float = 1.0
    max_jerk: float = 3.5

    def nominal_separation(self, wall_thickness: float) -> float:
        """Magnet face to camera magnet when the camera sits right under the magnet [m]."""
        return self.clearance + wall_thickness + self.internal_magnet_depth


#: The one coupling every scene uses.
COUPLING = MagneticCoupling()


def attraction(distance: np.ndarray | float, coupling: MagneticCoupling = COUPLING):
    """Magnitude [N] of the attraction at ``distance`` [m] (capped inverse fourth power)."""
    if isinstance(distance, float):  # the physics step's one distance: no array needed
        return min(coupling.force_cap, coupling.force_ref * (coupling.distance_ref / max(distance, 1e-4)) ** 4)
    d = np.maximum(np.asarray(distance, dtype=float), 1e-4)
    return np.minimum(coupling.force_cap, coupling.force_ref * (coupling.distance_ref / d) ** 4)


def coupling_limits(wall_thickness: float, coupling: MagneticCoupling = COUPLING, g: float = 9.81) -> MagnetLimits:
    """The magnet's speed and separation limits that keep the camera attached.

    With the magnets ``h`` apart across the wall and the camera lagging ``x`` behind, the
    normal force is ``N = F(d) h/d − m g`` and the net lateral pull ``F(d) x/d − μ N``
    (``d = √(h² + x²)``).  The camera detaches at the lag ``x_detach`` where ``N`` reaches 0; the
    fastest it can be dragged is where drag ``c v`` equals the largest net pull below that lag.
    The follower may use ``safety`` of that speed and keeps the measured separation below the
    one at ``safety`` of ``x_detach``.
    """
    h = coupling.nominal_separation(wall_thickness)
    weight = coupling.camera_mass * g
    x = np.linspace(0.0, 0.2, 4001)
    d = np.hypot(h, x)
    f = attraction(d, coupling)
    normal = f * h / d - weight
    if normal[0] <= 0:
        raise ConfigurationError("the magnet cannot hold the camera's weight across this wall")
    x_detach = float(x[np.argmax(normal <= 0)]) if np.any(normal <= 0) else float(x[-1])
    attached = x < x_detach
    pull = f[attached] * x[attached] / d[attached] - coupling.wall_friction * normal[attached]
    v_loss = float(np.max(pull)) / coupling.wall_drag
    return MagnetLimits(
        max_speed=coupling.safety * v_loss,
        max_acceleration=coupling.max_acceleration,
        max_jerk=coupling.max_jerk,
        nominal_separation=h,
        safe_separation=float(math.hypot(h, coupling.safety * x_detach)),
        lost_separation=coupling.lost_separation,
        detach_lag=x_detach,
        loss_speed=v_loss,
    )


_GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])


def _cross(a, b) -> tuple[float, float, float]:
    """``a × b`` of two 3-vectors in plain floats (np.cross costs ten times more for one pair)."""
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


def pose_matrix(position, quaternion) -> np.ndarray:
    """4 × 4 pose from PyBullet's position and unit quaternion (x, y, z, w), written out in floats
    (what :meth:`skills.robot.Pose.matrix` computes, without its checks: at every physics step)."""
    x, y, z, w = quaternion
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w), position[0]],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w), position[1]],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y), position[2]],
        [0.0, 0.0, 0.0, 1.0]])


def _rgb_of(rgba: np.ndarray) -> np.ndarray:
    """The (H, W, 3) colour of an (H, W, 4) RGBA buffer, channel by channel: ``rgba[..., :3].copy()``
    byte for byte, but numpy copies a whole channel in one strided loop instead of running a
    three-byte inner loop per pixel (~20 us a 160 x 120 frame against ~130)."""
    rgb = np.empty(rgba.shape[:2] + (3,), dtype=np.uint8)
    for k in range(3):
        rgb[..., k] = rgba[..., k]
    return rgb


class MagneticCamera:
    """The mini-camera body, its magnetic coupling to a magnet pose, and its fixed-rate RGB-D view.

    Parameters
    ----------
    world:
        The world (the coupling runs in a step callback).
    magnet_pose:
        ``magnet_pose() -> 4 × 4`` world pose of the external magnet's face (its ``z`` axis
        points out of the magnet, towards the wall).
    magnet_face:
        Optionally the face's position and ``x`` axis as floats, ``magnet_face() -> ((x, y, z),
        (ax, ay, az))``: what the physics step (120 Hz) needs, without building a 4 × 4.
    start_xy, wall_z, wall_thickness:
        Where the camera starts on the wall's inner face (``z = wall_z``) and the wall's thickness.
    width, height, fov_deg, rate_hz:
        Image size [px], vertical field of view [deg] and rendering rate [Hz of simulation time].
    fov_range:
        The zoom lens' range [deg].
    """

    def __init__(self, world: World, magnet_pose, start_xy, wall_z: float, wall_thickness: float,
                 coupling: MagneticCoupling = COUPLING, width: int = 160, height: int = 120,
                 fov_deg: float = 70.0, rate_hz: float = 10.0, fov_range: tuple[float, float] = (40.0, 100.0),
                 near: float = 0.01, far: float = 0.5, hall_noise: float = 0.0005, seed: int = 0,
                 magnet_face=None):
        if not 0.5 <= rate_hz <= 60.0:
            raise ConfigurationError(f"the camera's frame rate must lie in [0.5, 60] Hz, got {rate_hz}")
        self.world, self.coupling = world, coupling
        self.magnet_pose = magnet_pose
        self._magnet_face = magnet_face if magnet_face is not None else self._face_from_pose
        self.wall_z, self.wall_thickness = float(wall_z), float(wall_thickness)
        self.width, self.height, self.rate_hz = int(width), int(height), float(rate_hz)
        self.near, self.far = float(near), float(far)
        self.fov_range = (float(fov_range[0]), float(fov_range[1]))
        self._fov = float(np.clip(fov_deg, *self.fov_range))
        self._hall_noise = float(hall_noise)
        self._rng = np.random.default_rng(seed)
        sx, sy, sz = coupling.camera_size
        c = world.client
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=(sx / 2, sy / 2, sz / 2), physicsClientId=c)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=(sx / 2, sy / 2, sz / 2), rgbaColor=(0.1, 0.1, 0.12, 1),
                                  physicsClientId=c)
        self.body = p.createMultiBody(coupling.camera_mass, col, vis,
                                      basePosition=(start_xy[0], start_xy[1], self.wall_z - sz / 2 - 1e-4),
                                      physicsClientId=c)
        p.changeDynamics(self.body, -1, lateralFriction=coupling.wall_friction, linearDamping=0.0,
                         angularDamping=0.0, physicsClientId=c)
        self.lost = False
        self.lost_at: float | None = None
        self.losses = 0
        self._frame: RGBDImage | None = None
        self._frame_period_steps = max(1, int(round(1.0 / (self.rate_hz * world.timestep))))
        self.frames_rendered = 0
        self.render_seconds = 0.0
        self.on_frame = []  # callbacks f(frame) after each render (scoring, recording)
        # callbacks f(world) just before each render: what only the picture needs (bodies that do
        # not collide, e.g. the scripted surgeon's) need be placed only then
        self.before_render = []
        world.add_step_callback(self._on_step)

    # -- state ---------------------------------------------------------------------------------
    def _face_from_pose(self):
        """The magnet's face as (position, x axis) floats, from ``magnet_pose``'s 4 × 4."""
        m = self.magnet_pose().tolist()
        return (m[0][3], m[1][3], m[2][3]), (m[0][0], m[1][0], m[2][0])

    def pose(self) -> np.ndarray:
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.world.client)
        return pose_matrix(pos, orn)

    def _internal_magnet(self, pose: np.ndarray) -> np.ndarray:
        return pose[:3, 3] + pose[:3, 2] * (self.coupling.camera_size[2] / 2 - self.coupling.internal_magnet_depth)

    def separation(self) -> float:
        """True distance [m] between the magnet's face and the camera's magnet.

        In plain floats (the follower asks at every tick): the same operations as
        ``norm(magnet_pose()[:3, 3] - _internal_magnet(pose()))``, element by element, the
        norm's sum of squares in order (a test holds the two together)."""
        (mx, my, mz), _ = self._magnet_face()
        pos, (qx, qy, qz, qw) = p.getBasePositionAndOrientation(self.body, physicsClientId=self.world.client)
        lift = self.coupling.camera_size[2] / 2 - self.coupling.internal_magnet_depth
        ux, uy, uz = 2 * (qx * qz + qy * qw), 2 * (qy * qz - qx * qw), 1 - 2 * (qx * qx + qy * qy)  # body z
        dx, dy, dz = mx - (pos[0] + ux * lift), my - (pos[1] + uy * lift), mz - (pos[2] + uz * lift)
        return math.sqrt(dx * dx + dy * dy + dz * dz)

    def hall_separation(self) -> float:
        """The separation as the magnet's Hall sensor reads it (field strength → distance, noisy)."""
        return self.separation() + float(self._rng.normal(0.0, self._hall_noise))

    def lens_pose(self) -> np.ndarray:
        """World pose of the lens (CV convention: ``z`` out of the bottom face, into the cavity)."""
        pose = self.pose()
        lens = np.eye(4)
        lens[:3, :3] = np.diag([1.0, -1.0, -1.0])
        lens[2, 3] = -self.coupling.camera_size[2] / 2
        return pose @ lens

    # -- the lens ------------------------------------------------------------------------------
    @property
    def field_of_view(self) -> float:
        return self._fov

    def set_field_of_view(self, fov_deg: float) -> float:
        """Zoom to ``fov_deg`` (clamped to the lens' range); returns the field of view set."""
        if not math.isfinite(fov_deg):
            raise ConfigurationError(f"field of view must be finite, got {fov_deg}")
        self._fov = float(np.clip(fov_deg, *self.fov_range))
        return self._fov

    def intrinsics(self) -> CameraIntrinsics:
        f = (self.height / 2.0) / math.tan(math.radians(self._fov) / 2.0)
        # principal point as in scenes.sim.camera (the tiny renderer's pixel convention)
        return CameraIntrinsics(self.width, self.height, f, f, self.width / 2.0, self.height / 2.0 - 1.0)

    def render(self) -> RGBDImage:
        import time

        t0 = time.perf_counter()
        pose = self.lens_pose()
        view = np.linalg.inv(pose @ _GL_FROM_CV)
        proj = p.computeProjectionMatrixFOV(self._fov, self.width / self.height, self.near, self.far,
                                            physicsClientId=self.world.client)
        _, _, rgba, zbuf, _ = p.getCameraImage(
            self.width, self.height, viewMatrix=view.T.reshape(-1).tolist(), projectionMatrix=proj,
            renderer=p.ER_TINY_RENDERER, shadow=0, flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=self.world.client)
        rgb = _rgb_of(np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4))
        # depth = far near / (far - (far - near) z), in place (the same operations, no temporaries)
        depth = np.array(zbuf, dtype=np.float64).reshape(self.height, self.width)
        depth *= -(self.far - self.near)
        depth += self.far
        np.divide(self.far * self.near, depth, out=depth)
        self.render_seconds += time.perf_counter() - t0
        self.frames_rendered += 1
        return RGBDImage(rgb=rgb, depth=depth.astype(np.float32), intrinsics=self.intrinsics(),
                         world_from_camera=pose, timestamp=self.world.time)

    def latest_frame(self) -> RGBDImage | None:
        """The most recent frame rendered at the camera's fixed rate (``None`` before the first)."""
        return self._frame

    def project(self, point) -> tuple[float, float, float]:
        """Pixel ``(u, v)`` and depth of a world point in the current view (scoring only)."""
        lens = self.lens_pose()
        cam = np.linalg.inv(lens) @ np.append(np.asarray(point, float), 1.0)
        k = self.intrinsics()
        z = float(cam[2])
        if z <= 1e-6:
            return math.nan, math.nan, z
        return k.cx + k.fx * cam[0] / z, k.cy + k.fy * cam[1] / z, z

    # -- physics -------------------------------------------------------------------------------
    def _on_step(self, world: World) -> None:
        # in plain floats: this runs at every physics step (numpy's per-call overhead on 3-vectors
        # was most of its cost); the same model as the docstring's
        c = world.client
        k = self.coupling
        (mpx, mpy, mpz), (mxx, myx, mzx) = self._magnet_face()  # the magnet's face: position, x axis
        pos, (qx, qy, qz, qw) = p.getBasePositionAndOrientation(self.body, physicsClientId=c)
        up = (2 * (qx * qz + qy * qw), 2 * (qy * qz - qx * qw), 1 - 2 * (qx * qx + qy * qy))   # body z
        x_axis = (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qz * qw), 2 * (qx * qz - qy * qw))  # body x
        lift = k.camera_size[2] / 2 - k.internal_magnet_depth
        inner = (pos[0] + up[0] * lift, pos[1] + up[1] * lift, pos[2] + up[2] * lift)
        rx, ry, rz = mpx - inner[0], mpy - inner[1], mpz - inner[2]
        d = math.sqrt(rx * rx + ry * ry + rz * rz)
        pull = attraction(d, k)
        unit = 1.0 / max(d, 1e-6)
        want_up = (rx * unit, ry * unit, rz * unit)
        fx, fy, fz = pull * want_up[0], pull * want_up[1], pull * want_up[2]
        vel, ang = p.getBaseVelocity(self.body, physicsClientId=c)
        if pos[2] > self.wall_z - k.camera_size[2] / 2 - 0.003:  # touching: wet-wall drag, in the wall's plane
            fx -= k.wall_drag * vel[0]
            fy -= k.wall_drag * vel[1]
        p.applyExternalForce(self.body, -1, (fx, fy, fz), inner, p.WORLD_FRAME, physicsClientId=c)
        # align the camera's up axis with the direction to the magnet and its x with the magnet's
        # (the torque weakens with the field, as the force does)
        strength = pull / k.force_ref
        along = mxx * want_up[0] + myx * want_up[1] + mzx * want_up[2]
        want_x = (mxx - along * want_up[0], myx - along * want_up[1], mzx - along * want_up[2])
        a1, a2 = _cross(up, want_up), _cross(x_axis, want_x)
        gain = k.align_stiffness * strength
        damping = k.align_damping
        torque = (gain * (a1[0] + a2[0]) - damping * ang[0], gain * (a1[1] + a2[1]) - damping * ang[1],
                  gain * (a1[2] + a2[2]) - damping * ang[2])
        p.applyExternalTorque(self.body, -1, torque, p.WORLD_FRAME, physicsClientId=c)
        if not self.lost and d > k.lost_separation:
            self.lost, self.lost_at = True, world.time
            self.losses += 1
        if world.steps % self._frame_period_steps == 0:
            for callback in self.before_render:
                callback(world)
            self._frame = self.render()
            for callback in self.on_frame:
                callback(self._frame)
