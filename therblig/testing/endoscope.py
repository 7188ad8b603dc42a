"""A fake magnetic endoscope rig for the endoscope skills: synthetic frames with a coloured blob, no physics.

:class:`FakeRig` implements :class:`skills.endoscope.CameraRig`.  Scripted outcomes: the marker
at a given pixel (``FakeRig(blob=(u, v))``) or not in view (``blob=None``; set ``rig.blob`` at
any time), a fault (``rig.fault_text = "..."``), a magnet that slips off the wall
(``rig.sep = LIMITS.lost_separation``), something nearer than the target in front of the picture
(``rig.occluder = (u0, u1, v0, v1)``, a box of pixels at ``rig.occluder_depth`` drawn over the
marker).  Time moves by ``rig.advance(dt)``.
"""

from __future__ import annotations

import numpy as np

from skills.endoscope import MagnetLimits, ViewPreset
from skills.robot import CameraIntrinsics, RGBDImage

__all__ = ["FakeRig", "MAGENTA", "LIMITS", "PRESETS"]

MAGENTA = (0.95, 0.10, 0.85)
LIMITS = MagnetLimits(max_speed=0.08, max_acceleration=1.0, max_jerk=5.0, nominal_separation=0.037,
                      safe_separation=0.041, lost_separation=0.09)
PRESETS = {"hilum": ViewPreset((0.02, 0.03), 60.0), "overview": ViewPreset((0.0, 0.0), 95.0)}


class FakeRig:
    """The magnet follows its path exactly; frames show a magenta disc at ``blob`` (pixels) or nothing."""

    def __init__(self, blob=(80.0, 59.0), depth=0.10, frame_age=0.0):
        self.t = 0.0
        self.path = None
        self.t0 = 0.0
        self.hold = np.zeros(2)
        self.sep = LIMITS.nominal_separation
        self.fault_text = ""
        self.fov = 70.0
        self.blob = blob
        self.depth = depth
        self.frame_age = frame_age  # how old the latest frame is when the skill reads it [s]
        self.occluder = None  # (u0, u1, v0, v1) pixels of something nearer, drawn over the marker
        self.occluder_depth = 0.04
        self.follows = []

    def advance(self, dt=0.1):
        self.t += dt

    def time(self):
        return self.t

    def frame(self):
        w, h = 160, 120
        f = (h / 2) / np.tan(np.radians(self.fov) / 2)
        k = CameraIntrinsics(w, h, f, f, w / 2, h / 2 - 1)
        rgb = np.full((h, w, 3), (200, 130, 120), dtype=np.uint8)
        if self.blob is not None:
            vv, uu = np.mgrid[0:h, 0:w]
            disc = (uu - self.blob[0]) ** 2 + (vv - self.blob[1]) ** 2 <= 16
            rgb[disc] = (np.array(MAGENTA) * 255).astype(np.uint8)
        depth = np.full((h, w), self.depth, np.float32)
        if self.occluder is not None:
            u0, u1, v0, v1 = self.occluder
            rgb[v0:v1, u0:u1] = (204, 214, 168)  # the pale glove
            depth[v0:v1, u0:u1] = self.occluder_depth
        return RGBDImage(rgb, depth, k, np.eye(4), self.t - self.frame_age)

    def limits(self):
        return LIMITS

    def magnet_state(self):
        if self.path is None:
            return self.hold.copy(), np.zeros(2), np.zeros(2)
        return tuple(np.asarray(x, float) for x in self.path.at(self.t - self.t0))

    def follow(self, path):
        self.path, self.t0 = path, self.t
        self.hold = np.asarray(path.at(path.duration)[0], float)
        self.follows.append(path)

    def separation(self):
        return self.sep

    def fault(self):
        return self.fault_text

    def wall_region(self):
        return ((-0.2, 0.2), (-0.15, 0.15))

    def image_axes(self):
        return np.array([[1.0, 0.0], [0.0, -1.0]])

    def field_of_view(self):
        return self.fov

    def set_field_of_view(self, fov):
        self.fov = float(np.clip(fov, 40.0, 100.0))
        return self.fov

    def view_presets(self):
        return dict(PRESETS)
