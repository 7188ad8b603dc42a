"""Labelled hand images for training and testing the recogniser (§3.1.2, §5.1, §5.2).

A *subject* is one simulated person: a hand size and a skin tone.  Held-out evaluation
holds out whole subjects (and sessions: every image draws its own position, rotation,
joint noise, hand height and sensor noise).  Single images place the hand over one of the
15 workspace cells (3 rows x 5 columns, §3.1.2), turned by up to ±90°, lit by either light;
the pinch and hold shapes carry a cube, as they do in a demonstration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from gestures.hand_images.classes import HAND_SHAPES
from gestures.hand_images.demo_file import SkinSession
from scenes.hand import difficulty as D
from scenes.hand.desk import CUBE_SIZE, LIGHTS, Desk, body_of, link_of
from scenes.hand.hand_model import SLEEVE_LINK, HandAppearance, HandModel
from scenes.hand.shapes import as_joint_dict, shape_angles

CELL_ROWS, CELL_COLS = 3, 5
CARRIES_CUBE = {"pinch", "hold"}


@dataclass(frozen=True)
class Subject:
    name: str
    scale: float
    skin_rgb: tuple[float, float, float]

    def appearance(self) -> HandAppearance:
        return HandAppearance(scale=self.scale, skin_rgb=self.skin_rgb, sleeve_rgb=D.SLEEVE_RGB)


def make_subjects(n: int, seed: int = 0, sizes: tuple[float, ...] | None = None) -> list[Subject]:
    """``n`` subjects with sizes spread evenly over ``HAND_SIZE_RANGE`` and cycling skin tones."""
    rng = np.random.default_rng(seed)
    if sizes is None:
        sizes = tuple(np.linspace(*D.HAND_SIZE_RANGE, n)) if n > 1 else (1.0,)
    tones = rng.permutation(len(D.SKIN_TONES))
    out = []
    for i, s in enumerate(sizes):
        base = np.array(D.SKIN_TONES[tones[i % len(tones)]])
        tone = np.clip(base + rng.uniform(-D.SKIN_TONE_JITTER, D.SKIN_TONE_JITTER, 3), 0, 1)
        out.append(Subject(f"subject{i + 1}", float(s), tuple(float(t) for t in tone)))
    return out


def cell_centres(desk: Desk, margin: float = 0.16) -> np.ndarray:
    """World (x, y) of the 15 workspace cells' centres, 3 rows x 5 columns over the view."""
    cam = desk.camera
    half = cam.metres_per_pixel() * cam.size / 2 - margin
    xs = np.linspace(cam.centre[0] - half, cam.centre[0] + half, CELL_COLS)
    ys = np.linspace(cam.centre[1] - half * 0.8, cam.centre[1] + half * 0.8, CELL_ROWS)
    return np.array([(x, y) for y in ys for x in xs])


def hand_orientation(yaw: float, roll: float = 0.0, pitch: float = 0.0) -> tuple[float, ...]:
    """Palm down, fingers along world +y turned by ``yaw`` (image: fingers up, turned)."""
    return tuple(p.getQuaternionFromEuler([roll, pitch, yaw]))


class HandImageRenderer:
    """Renders one subject's hand on a desk; reuse it for many images of that subject."""

    def __init__(self, subject: Subject, desk: Desk | None = None):
        self.subject = subject
        self.desk = desk or Desk()
        self._own_desk = desk is None
        self.hand = HandModel(self.desk.client, subject.appearance())
        self._rest = {k: self.desk.cube_position(k) for k in self.desk.cubes}

    def close(self) -> None:
        self.hand.remove()
        if self._own_desk:
            self.desk.close()

    def pose_hand(self, angles: np.ndarray, palm_xy, height: float, yaw: float, roll=0.0, pitch=0.0):
        self.hand.set_joints(as_joint_dict(angles))
        self.hand.set_pose((palm_xy[0], palm_xy[1], height), hand_orientation(yaw, roll, pitch))

    def render(self, light: str, rng) -> tuple[np.ndarray, np.ndarray]:
        """RGB and the ground-truth skin mask (the hand's pixels) of the current scene."""
        rgb, seg = self.desk.render(light, rng)
        return rgb, (body_of(seg) == self.hand.body) & (link_of(seg) != SLEEVE_LINK)

    def sample(self, shape: str, light: str, rng, cell: int | None = None):
        """One labelled image of ``shape``: (rgb, true skin mask, palm pixel).

        The hand is placed by its grasp point (between thumb and fingertips), at a height
        drawn from ``GRASP_HEIGHT_RANGE``: from touching a cube on the desk to well above it,
        the heights a demonstration passes through.
        """
        cells = cell_centres(self.desk)
        c = cells[rng.integers(len(cells))] if cell is None else cells[cell]
        xy = c + rng.uniform(-0.03, 0.03, 2)
        yaw = np.radians(rng.uniform(-D.ROTATION_RANGE_DEG, D.ROTATION_RANGE_DEG))
        roll, pitch = np.radians(rng.normal(0.0, D.TILT_NOISE_DEG, 2))
        angles = shape_angles(shape) + np.radians(rng.normal(0.0, D.JOINT_NOISE_DEG, (5, 4)))
        orientation = hand_orientation(yaw, roll, pitch)
        self.hand.set_joints(as_joint_dict(angles))
        self.hand.set_pose((0.0, 0.0, 1.0), orientation)
        offset = self.hand.grasp_point() - np.array([0.0, 0.0, 1.0])
        grasp_z = rng.uniform(*D.GRASP_HEIGHT_RANGE)
        palm = np.array([xy[0], xy[1], grasp_z]) - [offset[0], offset[1], offset[2]]
        palm[2] = max(palm[2], 0.03)
        self.hand.set_pose(palm, orientation)
        held = None
        if shape in CARRIES_CUBE:
            held = list(self.desk.cubes)[rng.integers(len(self.desk.cubes))]
            self.desk.set_cube(held, self.hand.grasp_point(), hand_orientation(yaw))
        rgb, mask = self.render(light, rng)
        if held is not None:
            self.desk.set_cube(held, self._rest[held])
        palm_uv = self.desk.camera.pixel_of(palm)
        return rgb, mask, palm_uv


def render_dataset(subjects: list[Subject], n_per_class: int, seed: int,
                   lights: tuple[str, ...] = ("on", "off")) -> dict[str, np.ndarray]:
    """``n_per_class`` images per subject and class, lights alternating.

    Returns arrays rgb (N, 200, 200, 3) uint8, mask (N, 200, 200) bool, label, subject index,
    light index (into ``lights``) and scale.
    """
    rng = np.random.default_rng(seed)
    rgbs, masks, labels, subj, light_idx, scales = [], [], [], [], [], []
    desk = Desk()
    try:
        for si, subject in enumerate(subjects):
            renderer = HandImageRenderer(subject, desk)
            for ci, shape in enumerate(HAND_SHAPES):
                for k in range(n_per_class):
                    li = (k + si + ci) % len(lights)
                    rgb, mask, _ = renderer.sample(shape, lights[li], rng)
                    rgbs.append(rgb)
                    masks.append(mask)
                    labels.append(ci)
                    subj.append(si)
                    light_idx.append(li)
                    scales.append(subject.scale)
            renderer.close()
    finally:
        desk.close()
    return dict(rgb=np.stack(rgbs), mask=np.stack(masks), label=np.array(labels), subject=np.array(subj),
                light=np.array(light_idx), scale=np.array(scales))


def skin_calibration_images(subjects: list[Subject], light: str, seed: int):
    """The §3.1.2 sampling session: an open hand held over each of the 15 cells.

    Yields (rgb, palm pixel, radius_px of the sampling disk, true mask) per subject and cell.
    """
    rng = np.random.default_rng(seed)
    desk = Desk()
    try:
        for subject in subjects:
            renderer = HandImageRenderer(subject, desk)
            radius = 0.025 * subject.scale / desk.camera.metres_per_pixel()
            for cell in range(CELL_ROWS * CELL_COLS):
                rgb, mask, palm = renderer.sample("open", light, rng, cell=cell)
                yield rgb, palm, radius, mask
            renderer.close()
    finally:
        desk.close()


def skin_session(subject: Subject, seed: int, lights: tuple[str, ...] = LIGHTS) -> SkinSession:
    """One user's §3.1.2 sampling session (15 cells under each light) as a :class:`SkinSession`."""
    frames, palms, radii = [], [], []
    for li, light in enumerate(lights):
        for rgb, palm, radius, _ in skin_calibration_images([subject], light, seed + li):
            frames.append(rgb)
            palms.append(palm)
            radii.append(radius)
    return SkinSession(np.stack(frames), np.array(palms), np.array(radii))
