"""Could any camera on the wall see the instrument's tip past the surgeon's hand (and the organs)?

The endoscope looks down from the abdominal wall; when the surgeon's hand is above the tool's
tip, the tip may be hidden from *every* place the magnet can take the camera.  Such frames are
out of view for any follower, however good, so their share bounds the ``in_view_share`` that
can be reached for the tool.  :class:`HandOcclusion` tests the straight lines from the tip to a
grid of lens positions over the magnet's region against the hand's boxes and the forearm
(their geometry from :mod:`scenes.worlds.abdomen`), in a physics client of its own.

For the hand's marker as the target (``target="hand"``) the hand's own boxes are left out (the
marker lies on them) and the instrument's drawn shaft and tip are tested instead, besides the
forearm.  :meth:`HandOcclusion.target_visible` answers per frame whether *some* lens position
sees the target: the endoscope-follow scenario's ``in_view_share_where_visible`` counts only
those frames (``bench endoscope-occlusion`` the others).
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from skills.errors import ConfigurationError

from scenes.worlds.abdomen import (FOREARM_DRAWN, FOREARM_RADIUS, HAND_PARTS, TOOL_PORT, TOOL_SHAFT_DRAWN,
                                   TOOL_SHAFT_RADIUS, TOOL_TIP_RADIUS, WALL_THICKNESS, WALL_Z, AbdomenWorld, _z_to,
                                   forearm_pose)

__all__ = ["HandOcclusion"]

#: Where a body that is out of the question waits (far below the cavity).
_AWAY = [0.0, 0.0, -50.0]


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
    target:
        Whose visibility is tested: ``"tool"`` (the tip; hidden by the hand and the forearm) or
        ``"hand"`` (the marker on the back of the hand; hidden by the forearm and the
        instrument's drawn shaft and tip, the hand's own boxes left out).
    robot_instrument:
        Also test against a second instrument, the robot's (the UR3's, in the kidney resection):
        its drawn shaft (:data:`~scenes.worlds.abdomen.TOOL_SHAFT_DRAWN` of the same 5 mm
        instrument) from its tip towards its trocar, placed per question (``robot_tip``,
        ``robot_port``; no tip: out of the cavity, nothing hides).
    """

    def __init__(self, region, lens_z: float, grid: tuple[int, int] = (41, 31), organs: bool = False,
                 target: str = "tool", robot_instrument: bool = False):
        if target not in ("tool", "hand"):
            raise ConfigurationError(f"unknown occlusion target {target!r}: choose 'tool' or 'hand'")
        self.target = target
        (xlo, xhi), (ylo, yhi) = region
        gx, gy = np.meshgrid(np.linspace(xlo, xhi, grid[0]), np.linspace(ylo, yhi, grid[1]))
        self.lenses = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, float(lens_z))])
        self.client = p.connect(p.DIRECT)
        c = self.client
        self.hand = self.shaft = self.tip = None
        if target == "tool":
            shape = p.createCollisionShapeArray([p.GEOM_BOX] * len(HAND_PARTS),
                                                halfExtents=[h for _, h, _ in HAND_PARTS],
                                                collisionFramePositions=[o for _, _, o in HAND_PARTS], physicsClientId=c)
            self.hand = p.createMultiBody(0.0, shape, physicsClientId=c)
        else:  # the instrument as the camera sees it (scenes.worlds.abdomen draws this much of it)
            shaft = p.createCollisionShape(p.GEOM_BOX, halfExtents=(TOOL_SHAFT_RADIUS, TOOL_SHAFT_RADIUS,
                                                                    TOOL_SHAFT_DRAWN / 2),
                                           collisionFramePosition=(0, 0, TOOL_SHAFT_DRAWN / 2), physicsClientId=c)
            self.shaft = p.createMultiBody(0.0, shaft, physicsClientId=c)
            tip = p.createCollisionShape(p.GEOM_SPHERE, radius=TOOL_TIP_RADIUS, physicsClientId=c)
            self.tip = p.createMultiBody(0.0, tip, physicsClientId=c)
        arm = p.createCollisionShape(p.GEOM_CYLINDER, radius=FOREARM_RADIUS, height=FOREARM_DRAWN,
                                     collisionFramePosition=(0, 0, FOREARM_DRAWN / 2), physicsClientId=c)
        self.forearm = p.createMultiBody(0.0, arm, physicsClientId=c)
        self.robot_shaft = None
        if robot_instrument:
            shaft = p.createCollisionShape(p.GEOM_BOX, halfExtents=(TOOL_SHAFT_RADIUS, TOOL_SHAFT_RADIUS,
                                                                    TOOL_SHAFT_DRAWN / 2),
                                           collisionFramePosition=(0, 0, TOOL_SHAFT_DRAWN / 2), physicsClientId=c)
            self.robot_shaft = p.createMultiBody(0.0, shaft, basePosition=_AWAY, physicsClientId=c)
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
        if self.hand is not None:
            p.resetBasePositionAndOrientation(self.hand, np.asarray(palm, float).tolist(), [0, 0, 0, 1],
                                              physicsClientId=c)
        wrist, orientation = forearm_pose(palm)
        p.resetBasePositionAndOrientation(self.forearm, wrist.tolist(), orientation, physicsClientId=c)

    def place_tool(self, tool_tip) -> None:
        """The instrument's tip at ``tool_tip``, its shaft towards its trocar (as the abdomen places it)."""
        if self.shaft is None:
            return
        c = self.client
        tip = np.asarray(tool_tip, float)
        port = np.array([TOOL_PORT[0], TOOL_PORT[1], WALL_Z + WALL_THICKNESS / 2])
        p.resetBasePositionAndOrientation(self.shaft, tip.tolist(), _z_to(port - tip), physicsClientId=c)
        p.resetBasePositionAndOrientation(self.tip, tip.tolist(), [0, 0, 0, 1], physicsClientId=c)

    def place_robot_tool(self, tip, port) -> None:
        """The robot's instrument with its tip at ``tip``, its shaft towards ``port`` (its trocar);
        ``tip=None``: out of the cavity (a tool change)."""
        if self.robot_shaft is None:
            return
        c = self.client
        if tip is None:
            p.resetBasePositionAndOrientation(self.robot_shaft, _AWAY, [0, 0, 0, 1], physicsClientId=c)
            return
        tip = np.asarray(tip, float)
        p.resetBasePositionAndOrientation(self.robot_shaft, tip.tolist(), _z_to(np.asarray(port, float) - tip),
                                          physicsClientId=c)

    def _unblocked(self, point, lenses) -> list[bool]:
        # from each lens to the point: a ray that starts inside a shape does not hit it, and the
        # point (not the lens) may lie inside the tissue
        hits = p.rayTestBatch(lenses, [point] * len(lenses), physicsClientId=self.client)
        return [h[0] < 0 for h in hits]

    def visible_share(self, palm, point, tool_tip=None) -> float:
        """Share of the lens positions from which ``point`` is not hidden by the hand at ``palm``
        (and, for the hand as the target, by the instrument with its tip at ``tool_tip``)."""
        self.place_hand(palm)
        if tool_tip is not None:
            self.place_tool(tool_tip)
        return float(np.mean(self._unblocked(np.asarray(point, float).tolist(), self.lenses.tolist())))

    def target_visible(self, palm, tool_tip, robot_tip=None, robot_port=None, tolerance: float = 0.0) -> bool:
        """Whether at least one lens position sees the target (the tool's tip, or the centre of the
        hand's marker) with the surgeon's hand at ``palm`` and the tool's tip at ``tool_tip`` (and,
        with ``robot_instrument``, the robot's instrument at ``robot_tip``, towards ``robot_port``):
        ``visible_share(...) > 0``, asked first of the grid position nearest above the target.

        ``tolerance`` [m]: each line ends this far short of the target, towards its lens (what lies
        within it of the target does not hide it: an in-view scorer's depth tolerance)."""
        self.place_hand(palm)
        self.place_tool(tool_tip)
        self.place_robot_tool(robot_tip, robot_port)
        point = AbdomenWorld.target_point(self.target, palm, tool_tip)
        nearest = int(np.argmin(np.sum((self.lenses[:, :2] - point[:2]) ** 2, axis=1)))
        if tolerance > 0.0:
            towards = self.lenses - point
            ends = point + tolerance * towards / np.linalg.norm(towards, axis=1, keepdims=True)
            if self._unblocked_pairs([ends[nearest].tolist()], [self.lenses[nearest].tolist()])[0]:
                return True
            return any(self._unblocked_pairs(ends.tolist(), self.lenses.tolist()))
        point = point.tolist()
        if self._unblocked(point, [self.lenses[nearest].tolist()])[0]:
            return True
        return any(self._unblocked(point, self.lenses.tolist()))

    def _unblocked_pairs(self, ends, lenses) -> list[bool]:
        hits = p.rayTestBatch(lenses, ends, physicsClientId=self.client)
        return [h[0] < 0 for h in hits]

    def close(self) -> None:
        if self.client is not None:
            p.disconnect(self.client)
            self.client = None

    def __enter__(self) -> "HandOcclusion":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
