"""Joint angles (degrees) of the seven hand shapes, and blends between them.

Each finger has (abduction, knuckle, middle, end) angles; positive flexion curls the finger
towards the palm, positive abduction swings it towards the little-finger side (the thumb's
swing moves it away from the palm).  The key shapes are the centres of the classes; the
dataset adds Gaussian joint noise (``difficulty.JOINT_NOISE_DEG``) round them and the
demonstrator blends between consecutive shapes, so transitions pass through hands that
belong to no class cleanly (the transitive frames of §3.2.2).
"""

from __future__ import annotations

import numpy as np

from gestures.hand_images.classes import HAND_SHAPES
from scenes.hand.hand_model import FINGERS

KEY_SHAPES_DEG: dict[str, dict[str, tuple[float, float, float, float]]] = {
    "open": dict(thumb=(18, 0, 5, 5), index=(-10, 3, 4, 3), middle=(-3, 3, 4, 3),
                 ring=(5, 3, 4, 3), little=(13, 3, 4, 3)),
    "reach": dict(thumb=(-25, 20, 15, 10), index=(-1, 10, 10, 6), middle=(0, 10, 10, 6),
                  ring=(1, 10, 10, 6), little=(3, 12, 10, 6)),
    "pregrasp": dict(thumb=(35, 5, 10, 10), index=(-20, 20, 62, 50), middle=(-7, 20, 62, 50),
                     ring=(7, 22, 64, 50), little=(22, 25, 64, 50)),
    "pinch": dict(thumb=(-22, 30, 20, 15), index=(-4, 25, 35, 20), middle=(1, 28, 36, 20),
                  ring=(3, 80, 90, 55), little=(5, 82, 90, 55)),
    "hold": dict(thumb=(-32, 40, 30, 25), index=(-2, 62, 72, 42), middle=(0, 62, 72, 42),
                 ring=(2, 66, 76, 45), little=(4, 68, 76, 45)),
    "release": dict(thumb=(2, 22, 10, 8), index=(0, 38, 32, 15), middle=(0, 38, 32, 15),
                    ring=(1, 40, 34, 15), little=(3, 42, 34, 15)),
    "point": dict(thumb=(-25, 50, 40, 30), index=(0, 2, 3, 3), middle=(0, 82, 95, 60),
                  ring=(0, 86, 95, 60), little=(0, 86, 95, 60)),
}
assert tuple(KEY_SHAPES_DEG) == HAND_SHAPES


def shape_angles(name: str) -> np.ndarray:
    """The (5, 4) joint angles in radians of a key shape (rows in ``FINGERS`` order)."""
    spec = KEY_SHAPES_DEG[name]
    return np.radians(np.array([spec[f] for f in FINGERS], dtype=float))


def blend(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    """Joint angles a fraction ``t`` of the way from ``a`` to ``b`` (smoothstep in time)."""
    t = float(np.clip(t, 0.0, 1.0))
    s = t * t * (3.0 - 2.0 * t)
    return (1.0 - s) * a + s * b


def as_joint_dict(angles: np.ndarray) -> dict[str, tuple[float, ...]]:
    return {f: tuple(angles[i]) for i, f in enumerate(FINGERS)}
