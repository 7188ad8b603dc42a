"""The cube-stacking desk as the demonstration camera sees it, under two lighting conditions.

A desk top, three 5 cm cubes and a 200 x 200 top camera looking straight down (§5.2),
rendered with PyBullet's tiny renderer in its own DIRECT client, so rendering a
demonstration never disturbs the robot's world.  ``light="on"`` is the lit room, ``"off"``
the room with its light off and one warm lamp in the upper-right corner (§5.1, Fig. 7, 12).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from scenes.hand import difficulty as D
from skills.workcell import CUBE_COLOURS, PAD_RGB, PAD_SIZE

CUBE_SIZE = 0.05
DESK_TOP_Z = 0.0
# The cube-stacking world's table and cube colours (scenes/worlds/cube_stacking.py), so the
# teacher demonstrates with the cubes the robot will stack.
DESK_RGB = (0.82, 0.80, 0.76)
DEFAULT_COLOURS = dict(list(CUBE_COLOURS.items())[:3])   # green, red, blue
#: The desk's marked pads (letter -> desk x, y [m] about the desk centre), drawn as the robot's
#: bench draws its pads (skills/workcell.py: colour and size), near the teacher's edge of the view.
DESK_PADS = {"A": (-0.14, -0.20), "B": (0.0, -0.20), "C": (0.14, -0.20)}
LIGHTS = tuple(D.LIGHTING)


@dataclass(frozen=True)
class TopCamera:
    """A pinhole camera at ``centre`` + (0, 0, height) looking down, image ``+v`` = world ``-y``."""

    centre: tuple[float, float] = (0.0, 0.0)
    height: float = D.CAMERA_HEIGHT
    fov_deg: float = D.CAMERA_FOV_DEG
    size: int = D.IMAGE_SIZE

    @property
    def focal_px(self) -> float:
        return 0.5 * self.size / np.tan(np.radians(self.fov_deg) / 2.0)

    def metres_per_pixel(self, z: float = DESK_TOP_Z) -> float:
        return (self.height + DESK_TOP_Z - z) / self.focal_px

    def pixel_of(self, point) -> np.ndarray:
        """(u, v) of a world point: u grows with world x, v with world -y."""
        x, y, z = point
        depth = self.height + DESK_TOP_Z - z
        u = self.size / 2 - 0.5 + self.focal_px * (x - self.centre[0]) / depth
        v = self.size / 2 - 0.5 - self.focal_px * (y - self.centre[1]) / depth
        return np.array([u, v])

    def world_from_camera(self) -> np.ndarray:
        """Camera frame x right, y down, z forward (into the desk), as skills.robot uses."""
        m = np.eye(4)
        m[:3, :3] = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
        m[:3, 3] = [self.centre[0], self.centre[1], DESK_TOP_Z + self.height]
        return m

    def intrinsics(self) -> dict[str, float]:
        c = self.size / 2 - 0.5
        return dict(width=self.size, height=self.size, fx=self.focal_px, fy=self.focal_px, cx=c, cy=c)

    def matrices(self) -> tuple[list[float], list[float]]:
        eye = [self.centre[0], self.centre[1], DESK_TOP_Z + self.height]
        target = [self.centre[0], self.centre[1], DESK_TOP_Z]
        view = p.computeViewMatrix(eye, target, [0, 1, 0])
        proj = p.computeProjectionMatrixFOV(self.fov_deg, 1.0, 0.05, self.height + 0.5)
        return view, proj


class Desk:
    """A desk with coloured cubes in its own physics client; ``close()`` releases it."""

    def __init__(self, cube_positions: dict[str, tuple[float, float, float]] | None = None,
                 colours: dict[str, tuple[float, float, float]] | None = None,
                 camera: TopCamera | None = None, pads: dict[str, tuple[float, float]] | None = None):
        self.client = p.connect(p.DIRECT)
        self.pads = dict(pads or {})
        self.colours = dict(colours or DEFAULT_COLOURS)
        half = CUBE_SIZE / 2
        if cube_positions is None:
            cube_positions = {"green": (-0.12, 0.08, half), "red": (0.0, -0.10, half),
                              "blue": (0.13, 0.06, half)}
        unknown = set(cube_positions) - set(self.colours)
        if unknown:
            raise ValueError(f"cubes without a colour: {sorted(unknown)}")
        if camera is None:
            xy = np.mean([c[:2] for c in cube_positions.values()], axis=0) if cube_positions else (0, 0)
            camera = TopCamera(centre=(float(xy[0]), float(xy[1])))
        self.camera = camera
        top = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.6, 0.6, 0.01], rgbaColor=list(DESK_RGB) + [1],
                                  physicsClientId=self.client)
        self.desk = p.createMultiBody(0, -1, top, [camera.centre[0], camera.centre[1], DESK_TOP_Z - 0.01],
                                      physicsClientId=self.client)
        for letter, (x, y) in self.pads.items():
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[PAD_SIZE / 2, PAD_SIZE / 2, 0.0005],
                                      rgbaColor=list(PAD_RGB) + [1], physicsClientId=self.client)
            p.createMultiBody(0, -1, vis, [x, y, DESK_TOP_Z + 0.0005], physicsClientId=self.client)
        self.cubes: dict[str, int] = {}
        for name, position in cube_positions.items():
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[half] * 3,
                                      rgbaColor=list(self.colours[name]) + [1], physicsClientId=self.client)
            self.cubes[name] = p.createMultiBody(0, -1, vis, list(position), physicsClientId=self.client)
        self._check_in_view()

    def _check_in_view(self) -> None:
        margin = 12
        for name in self.cubes:
            u, v = self.camera.pixel_of(self.cube_position(name))
            if not (margin <= u < self.camera.size - margin and margin <= v < self.camera.size - margin):
                raise ValueError(f"the {name} cube lies outside the demonstration camera's view")

    def place_position(self, target: str) -> np.ndarray:
        """Where a cube put on ``target`` (a cube or ``pad:X``) comes to rest, less one cube: the
        centre of the cube ``target``, or of a virtual cube sunk into the desk under pad X."""
        if target.startswith("pad:"):
            x, y = self.pads[target[4:]]
            return np.array([x, y, DESK_TOP_Z - CUBE_SIZE / 2])
        return self.cube_position(target)

    def pads_px(self) -> dict[str, list[float]]:
        """The pads' centres in the image, ``pad:X`` -> (u, v) pixels (the metadata's ``pads``)."""
        return {f"pad:{k}": [float(v) for v in self.camera.pixel_of((x, y, DESK_TOP_Z))]
                for k, (x, y) in self.pads.items()}

    def cube_position(self, name: str) -> np.ndarray:
        return np.asarray(p.getBasePositionAndOrientation(self.cubes[name], physicsClientId=self.client)[0])

    def set_cube(self, name: str, position, orientation=(0, 0, 0, 1)) -> None:
        p.resetBasePositionAndOrientation(self.cubes[name], list(position), list(orientation),
                                          physicsClientId=self.client)

    def render(self, light: str, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """One frame: RGB uint8 (H, W, 3) and the segmentation.

        The segmentation holds ``body + ((link + 1) << 24)`` per pixel, -1 for nothing (PyBullet's
        object-and-link encoding); :func:`body_of` and :func:`link_of` decode it.
        """
        if light not in D.LIGHTING:
            raise ValueError(f"light must be one of {LIGHTS}, got {light!r}")
        L = D.LIGHTING[light]
        view, proj = self.camera.matrices()
        n = self.camera.size
        _, _, rgba, _, seg = p.getCameraImage(
            n, n, view, proj, lightDirection=list(L["direction"]), lightColor=list(L["colour"]),
            lightAmbientCoeff=L["ambient"], lightDiffuseCoeff=L["diffuse"],
            lightSpecularCoeff=L["specular"], shadow=1, renderer=p.ER_TINY_RENDERER,
            flags=p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX, physicsClientId=self.client)
        rgb = np.asarray(rgba, dtype=np.float32).reshape(n, n, 4)[:, :, :3]
        rgb = rgb * _lamp_gain(n, L["lamp_gain"])[:, :, None]
        rgb = (rgb + rng.normal(0.0, D.PIXEL_NOISE_STD[light], size=rgb.shape)) * L["exposure"]
        return np.clip(np.round(rgb), 0, 255).astype(np.uint8), np.asarray(seg).reshape(n, n)

    def close(self) -> None:
        if p.isConnected(self.client):
            p.disconnect(self.client)

    def __enter__(self) -> "Desk":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def body_of(seg: np.ndarray) -> np.ndarray:
    seg = np.asarray(seg)
    return np.where(seg < 0, -1, seg & ((1 << 24) - 1))


def link_of(seg: np.ndarray) -> np.ndarray:
    """Link index per pixel (-1 for a body's base)."""
    seg = np.asarray(seg)
    return np.where(seg < 0, -2, (seg >> 24) - 1)


def _lamp_gain(n: int, strength: float) -> np.ndarray:
    """Brightness across the image from a lamp at the upper-right corner (1 at the corner)."""
    if strength <= 0.0:
        return np.ones((n, n), dtype=np.float32)
    v, u = np.mgrid[0:n, 0:n].astype(np.float32)
    d = np.hypot(u - (n - 1), v)
    return (1.0 - strength * d / d.max()).astype(np.float32)
