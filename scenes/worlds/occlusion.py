"""Could any camera on the wall see the instrument's tip past the surgeon's hand (and the organs)?

The endoscope looks down from the abdominal wall; when the surgeon's hand is above the tool's
tip, the tip may be hidden from *every* place the magnet can take the camera.  Such frames are
out of view for any follower, however good, so their share bounds the ``in_view_share`` that
can be reached for the tool.  :class:`HandOcclusion` tests the straight lines from the tip to a
grid of lens positions over the magnet's region against the hand's boxes and the forearm
(their geometry from :mod:`scenes.worlds.abdomen`), in a physics client of its own.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from scenes.worlds.abdomen import FOREARM_DRAWN, FOREARM_RADIUS, HAND_PARTS, _z_to, forearm_pose

__all__ = ["HandOcclusion"]


class HandOcclusion:
    """Line-of-sight tests from a point to the lens positions a camera on the wall can take.

    Parameters
    ----------
    region:
        Where the magnet (so the camera) may go: ((x_min, x_max), (y_min, y_max)) [m].
    lens_z:
        Height of the lens when the camera rests on the wall [m].
    grid:
        Lens positions per axis (x, y) over the region.
    organs:
        Also test against the kidney, the hilum's vessels and the bowel loops (a tip that dips
        behind or into tissue is hidden too).
    """

    def __init__(self, region, lens_z: float, grid: tuple[int, int] = (41, 31), organs: bool = False):
        (xlo, xhi), (ylo, yhi) = region
        gx, gy = np.meshgrid(np.linspace(xlo, xhi, grid[0]), np.linspace(ylo, yhi, grid[1]))
        self.lenses = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, float(lens_z))])
        self.client = p.connect(p.DIRECT)
        c = self.client
        shape = p.createCollisionShapeArray([p.GEOM_BOX] * len(HAND_PARTS), halfExtents=[h for _, h, _ in HAND_PARTS],
                                            collisionFramePositions=[o for _, _, o in HAND_PARTS], physicsClientId=c)
        self.hand = p.createMultiBody(0.0, shape, physicsClientId=c)
        arm = p.createCollisionShape(p.GEOM_CYLINDER, radius=FOREARM_RADIUS, height=FOREARM_DRAWN,
                                     collisionFramePosition=(0, 0, FOREARM_DRAWN / 2), physicsClientId=c)
        self.forearm = p.createMultiBody(0.0, arm, physicsClientId=c)
        if organs:  # the kidney, its hilum and the bowel loops, which a tip may reach behind or into
            from scenes.worlds.abdomen import BOWEL, HILUM, KIDNEY

            kx, ky, kz = KIDNEY["centre"]
            tubes = [((kx, ky - KIDNEY["half_length"], kz), (kx, ky + KIDNEY["half_length"], kz), KIDNEY["radius"])]
            tubes += [(t.start, t.end, t.radius) for t in HILUM.values()]
            for a, b, r in tubes:
                a, b = np.asarray(a, float), np.asarray(b, float)
                shape = p.createCollisionShape(p.GEOM_CAPSULE, radius=r, height=float(np.linalg.norm(b - a)),
                                               physicsClientId=c)
                p.createMultiBody(0.0, shape, basePosition=((a + b) / 2).tolist(), baseOrientation=_z_to(b - a),
                                  physicsClientId=c)
            for centre, r in BOWEL:
                p.createMultiBody(0.0, p.createCollisionShape(p.GEOM_SPHERE, radius=r, physicsClientId=c),
                                  basePosition=centre, physicsClientId=c)

    def place_hand(self, palm) -> None:
        c = self.client
        p.resetBasePositionAndOrientation(self.hand, np.asarray(palm, float).tolist(), [0, 0, 0, 1], physicsClientId=c)
        wrist, orientation = forearm_pose(palm)
        p.resetBasePositionAndOrientation(self.forearm, wrist.tolist(), orientation, physicsClientId=c)

    def visible_share(self, palm, point) -> float:
        """Share of the lens positions from which ``point`` is not hidden by the hand at ``palm``."""
        self.place_hand(palm)
        point = np.asarray(point, float).tolist()
        # from each lens to the point: a ray that starts inside a shape does not hit it, and the
        # point (not the lens) may lie inside the tissue
        hits = p.rayTestBatch(self.lenses.tolist(), [point] * len(self.lenses), physicsClientId=self.client)
        return float(np.mean([h[0] < 0 for h in hits]))

    def close(self) -> None:
        if self.client is not None:
            p.disconnect(self.client)
            self.client = None

    def __enter__(self) -> "HandOcclusion":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
