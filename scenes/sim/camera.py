"""Simulated RGB-D cameras rendered with PyBullet's tiny (CPU) renderer.

A camera is either fixed in the world or carried by a link of a body (eye-in-hand); its pose is
read at capture time.  Extrinsics are given in the computer-vision convention of
:mod:`skills.robot` (``x`` right, ``y`` down, ``z`` forward); PyBullet's OpenGL camera looks
down its ``-z`` with ``y`` up, so the two differ by a half turn about ``x``.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from scenes.sim.world import World
from skills.errors import ConfigurationError
from skills.robot import CameraIntrinsics, Pose, RGBDImage

__all__ = ["PyBulletCamera", "look_at"]

_GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``world_from_camera`` (CV convention) of a camera at ``eye`` looking at ``target``.

    ``up`` is the world direction that should point up in the image (it must not be parallel
    to the viewing direction).
    """
    eye = np.asarray(eye, dtype=float)
    z = np.asarray(target, dtype=float) - eye
    if np.linalg.norm(z) < 1e-9:
        raise ConfigurationError("a camera cannot look at its own position")
    z /= np.linalg.norm(z)
    up = np.asarray(up, dtype=float)
    y = -(up - (up @ z) * z)
    if np.linalg.norm(y) < 1e-9:
        raise ConfigurationError("the camera's up direction is parallel to its viewing direction")
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    out = np.eye(4)
    out[:3, 0], out[:3, 1], out[:3, 2], out[:3, 3] = x, y, z, eye
    return out


class PyBulletCamera:
    """A pinhole RGB-D camera; metric depth along the optical axis from the z-buffer.

    Parameters
    ----------
    world:
        The world to render.
    name:
        The camera's name (``"top"``, ``"wrist"``, …).
    width, height:
        Image size in pixels.
    fov_deg:
        Vertical field of view in degrees (square pixels).
    near, far:
        Clipping planes in metres; pixels that see nothing read depth ``far``.
    world_from_camera:
        Pose of a fixed camera (CV convention, 4 × 4).
    body, link, link_from_camera:
        Carry the camera on ``link`` of ``body`` instead (``link_from_camera``: 4 × 4 mount pose).
    """

    def __init__(self, world: World, name: str, width: int, height: int, fov_deg: float,
                 near: float = 0.05, far: float = 3.0, world_from_camera: np.ndarray | None = None,
                 body: int | None = None, link: int | None = None, link_from_camera: np.ndarray | None = None):
        if width < 1 or height < 1:
            raise ConfigurationError(f"camera {name!r}: image size must be positive, got {width}x{height}")
        if not 1.0 <= fov_deg <= 170.0:
            raise ConfigurationError(f"camera {name!r}: field of view must lie in [1, 170] degrees, got {fov_deg}")
        if not 0.0 < near < far:
            raise ConfigurationError(f"camera {name!r}: need 0 < near < far, got near={near}, far={far}")
        if (world_from_camera is None) == (body is None):
            raise ConfigurationError(f"camera {name!r}: give either a fixed pose or a body and link to ride on")
        self.world = world
        self.name = name
        self.width, self.height = int(width), int(height)
        self.near, self.far = float(near), float(far)
        self.fov_deg = float(fov_deg)
        f = (self.height / 2.0) / math.tan(math.radians(self.fov_deg) / 2.0)
        # Principal point in the convention of skills.robot (pixel centres at integers).  The tiny
        # renderer samples each pixel at its lower-left corner in OpenGL window coordinates and
        # returns the rows flipped, so the optical axis meets column W/2 and row H/2 - 1 (not
        # (W - 1)/2, (H - 1)/2); measured with colour-blob centroids of the cubes, ±0.05 px.
        self.intrinsics = CameraIntrinsics(self.width, self.height, f, f, self.width / 2.0,
                                           self.height / 2.0 - 1.0)
        self._fixed = None if world_from_camera is None else np.array(world_from_camera, dtype=float)
        self._body, self._link = body, link
        self._link_from_camera = np.eye(4) if link_from_camera is None else np.array(link_from_camera, dtype=float)
        self._projection = p.computeProjectionMatrixFOV(self.fov_deg, self.width / self.height, self.near,
                                                        self.far, physicsClientId=world.client)

    def world_from_camera(self) -> np.ndarray:
        """The camera's current pose (CV convention)."""
        if self._fixed is not None:
            return self._fixed.copy()
        s = p.getLinkState(self._body, self._link, computeForwardKinematics=True, physicsClientId=self.world.client)
        return Pose(np.array(s[4]), np.array(s[5])).matrix() @ self._link_from_camera

    def capture(self) -> RGBDImage:
        pose = self.world_from_camera()
        view = np.linalg.inv(pose @ _GL_FROM_CV)
        _, _, rgba, zbuf, _ = p.getCameraImage(
            self.width, self.height, viewMatrix=view.T.reshape(-1).tolist(), projectionMatrix=self._projection,
            renderer=p.ER_TINY_RENDERER, shadow=0, flags=p.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self.world.client)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[:, :, :3].copy()
        zbuf = np.asarray(zbuf, dtype=np.float64).reshape(self.height, self.width)
        depth = self.far * self.near / (self.far - (self.far - self.near) * zbuf)
        return RGBDImage(rgb=rgb, depth=depth.astype(np.float32), intrinsics=self.intrinsics,
                         world_from_camera=pose, timestamp=self.world.time)

    def project(self, points) -> np.ndarray:
        """Pixel coordinates ``(u, v)`` (N, 2) of world points at the camera's current pose."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        cam = (np.linalg.inv(self.world_from_camera()) @ np.c_[pts, np.ones(len(pts))].T)[:3]
        k = self.intrinsics
        return np.stack([k.fx * cam[0] / cam[2] + k.cx, k.fy * cam[1] / cam[2] + k.cy], axis=1)
