"""The abdominal simulator of seed 000 §2.5: a 37 × 47 × 20 cm cavity under an abdominal wall.

World frame: the cavity's floor centre is the origin, ``z`` up, the 47 cm side along ``x``.
Inside lie a kidney and its hilum — ureter, renal artery and renal vein as separate, named
bodies (:data:`HILUM`, the one place of their geometry) — on a tissue floor.  The abdominal wall
(:data:`WALL_THICKNESS`, within the HandPort's 4 cm) closes the top; a hand port admits the
surgeon's hand and trocar ports admit the tools.  The surgeon's gloved hand and laparoscopic
tool are kinematic bodies driven by :class:`scenes.worlds.surgeon.ScriptedSurgeon`; they pass
through the wall at their ports (the ports are drawn, not cut: the bodies do not collide).

Simplifications (documented): organs are capsules and spheres, the ports are rings on the wall,
the hand is a palm, a finger block and a thumb with a marker patch on its back, and a forearm (with
``fingers=False`` the blocks are left out and :mod:`scenes.worlds.glove_hand` draws the glove's jointed fingers),
and the front side wall is collision-only so that the outside view looks into the cavity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np
import pybullet as p

from scenes.sim.world import World

__all__ = ["CAVITY_SIZE", "WALL_THICKNESS", "WALL_Z", "HAND_PORT", "TOOL_PORT", "ROBOT_TOOL_PORT", "HILUM",
           "KIDNEY", "MARKER_RGB", "HAND_PARTS", "BOWEL", "forearm_pose", "Tube", "AbdomenWorld", "build_abdomen",
           "VIEW_PRESETS", "FRONT_WALL", "outside_view"]

# --- the simulator (seed 000 §2.5; shared/facts/robots.md) -----------------------------------
#: Inner cavity (x, y, z) [m]: 47 × 37 × 20 cm.
CAVITY_SIZE: tuple[float, float, float] = (0.47, 0.37, 0.20)
#: Abdominal wall thickness [m] (the HandPort admits walls up to 4 cm).
WALL_THICKNESS: float = 0.03
#: Height of the wall's inner face, where the camera rests [m].
WALL_Z: float = CAVITY_SIZE[2]
#: Hand port on the wall: centre (x, y) and ring radius [m].
HAND_PORT: tuple[float, float, float] = (0.17, -0.11, 0.045)
#: Trocar port of the surgeon's own tool and of the robot's tool: (x, y, radius).  The robot's
#: lies above the hilum's medial side, where its shaft meets the ureter and both renal vessels
#: roughly across (the clip applier's jaws must cross them; see docs/tool-arm.md).
TOOL_PORT: tuple[float, float, float] = (-0.19, -0.13, 0.008)
ROBOT_TOOL_PORT: tuple[float, float, float] = (0.0, -0.04, 0.008)

# --- the kidney and its hilum: the one place of their geometry --------------------------------
#: Kidney: centre [m], half-length of its long axis (along y) [m], radius [m], colour.
KIDNEY: dict = {"centre": (-0.03, 0.03, 0.032), "half_length": 0.03, "radius": 0.03,
                "rgba": (0.50, 0.16, 0.12, 1.0)}


@dataclass(frozen=True)
class Tube:
    """A tubular structure of the hilum: a capsule from ``start`` to ``end`` [m], ``radius`` [m]."""

    start: tuple[float, float, float]
    end: tuple[float, float, float]
    radius: float
    rgba: tuple[float, float, float, float]


#: The hilum on the kidney's medial (+x) side: vessels run medially to the great vessels, the
#: ureter runs down towards the bladder (-y).  Radii: vein 5 mm, artery 3 mm, ureter 3 mm.
HILUM: Mapping[str, Tube] = {
    "renal_vein": Tube((0.0, 0.035, 0.034), (0.075, 0.05, 0.03), 0.005, (0.20, 0.24, 0.55, 1.0)),
    "renal_artery": Tube((0.0, 0.025, 0.042), (0.075, 0.035, 0.045), 0.003, (0.80, 0.10, 0.10, 1.0)),
    "ureter": Tube((-0.002, 0.012, 0.026), (0.04, -0.10, 0.012), 0.003, (0.90, 0.86, 0.66, 1.0)),
}
#: Bowel loops for a busier picture: (centre, radius) [m] of spheres resting 20 % sunk in the floor.
BOWEL: tuple[tuple[tuple[float, float, float], float], ...] = tuple(
    ((x, y, 0.8 * r), r) for x, y, r in ((-0.16, 0.11, 0.035), (0.14, 0.12, 0.04), (-0.15, -0.05, 0.03)))
#: The hilum's centre: where the "hilum" view looks.
HILUM_CENTRE: tuple[float, float, float] = (0.02, 0.03, 0.036)

# --- colours the endoscope's detector looks for (saturated, unlike any tissue) ----------------
MARKER_RGB: dict[str, tuple[float, float, float]] = {
    "tool": (0.95, 0.10, 0.85),   # magenta band on the instrument's tip
    "hand": (0.10, 0.75, 0.80),   # teal patch on the back of the surgeon's glove
}
#: The glove itself: pale latex, unsaturated (no marker colour).
GLOVE_RGBA = (0.80, 0.84, 0.66, 1.0)
#: The marker patch on the back of the hand: half extents [m], centred over the palm.
HAND_MARKER_HALF_EXTENTS = (0.016, 0.016, 0.002)
TISSUE_RGBA = (0.80, 0.52, 0.47, 1.0)
WALL_RGBA = (0.86, 0.70, 0.64, 1.0)
SHAFT_RGBA = (0.55, 0.56, 0.58, 1.0)
SLEEVE_RGBA = (0.86, 0.87, 0.90, 1.0)
#: The tool: shaft radius and length [m], tip marker radius [m].
TOOL_SHAFT_RADIUS = 0.0025
TOOL_SHAFT_LENGTH = 0.32
TOOL_TIP_RADIUS = 0.006
#: Only this much of the shaft and of the forearm is drawn, from the tip and the wrist [m]: the
#: tiny renderer does not clip triangles at the lens plane, and geometry reaching up past the
#: camera costs a full-screen scan per triangle.  Nothing the camera looks at is missing.
TOOL_SHAFT_DRAWN = 0.11
FOREARM_DRAWN = 0.07
#: The hand: palm half extents [m]; the forearm's radius [m].
PALM_HALF_EXTENTS = (0.045, 0.04, 0.012)
FOREARM_RADIUS = 0.035
#: The hand's boxes: (name, half extents, offset from the palm centre) [m]; the marker patch last.
HAND_PARTS: tuple[tuple[str, tuple[float, float, float], tuple[float, float, float]], ...] = (
    ("palm", PALM_HALF_EXTENTS, (0.0, 0.0, 0.0)),
    ("fingers", (0.036, 0.035, 0.009), (0.0, PALM_HALF_EXTENTS[1] + 0.032, -0.004)),
    ("thumb", (0.02, 0.01, 0.008), (PALM_HALF_EXTENTS[0] + 0.012, -0.005, -0.002)),
    ("marker", HAND_MARKER_HALF_EXTENTS, (0.0, 0.0, PALM_HALF_EXTENTS[2] + HAND_MARKER_HALF_EXTENTS[2])),
)

#: Views the protocol may ask for: the magnet's (x, y) on the wall [m] and the field of view [deg].
VIEW_PRESETS: dict[str, dict] = {
    "hilum": {"xy": (0.02, 0.03), "fov_deg": 60.0},
    "hand-port": {"xy": (0.12, -0.07), "fov_deg": 70.0},
    "overview": {"xy": (0.0, 0.0), "fov_deg": 95.0},
}


def _box(world: World, half, centre, rgba, visual: bool = True, collide: bool = True, mass: float = 0.0) -> int:
    c = world.client
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c) if collide else -1
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=c) if visual else -1
    return p.createMultiBody(mass, col, vis, basePosition=centre, physicsClientId=c)


def _capsule_between(world: World, a, b, radius, rgba, collide: bool = False) -> int:
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = float(np.linalg.norm(b - a))
    c = world.client
    vis = p.createVisualShape(p.GEOM_CAPSULE, radius=radius, length=length, rgbaColor=rgba, physicsClientId=c)
    col = p.createCollisionShape(p.GEOM_CAPSULE, radius=radius, height=length, physicsClientId=c) if collide else -1
    return p.createMultiBody(0.0, col, vis, basePosition=((a + b) / 2).tolist(),
                             baseOrientation=_z_to(b - a), physicsClientId=c)


def _z_to(direction) -> list[float]:
    """Quaternion (x, y, z, w) turning +z onto ``direction`` (in plain floats: placed before every frame)."""
    dx, dy, dz = (float(c) for c in direction)
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    dx, dy, dz = dx / n, dy / n, dz / n
    ax, ay = -dy, dx  # (0, 0, 1) × d
    s = math.sqrt(ax * ax + ay * ay)
    if s < 1e-9:
        return [0.0, 0.0, 0.0, 1.0] if dz > 0 else [1.0, 0.0, 0.0, 0.0]
    angle = math.atan2(s, dz)
    k = math.sin(angle / 2) / s
    return [ax * k, ay * k, 0.0, math.cos(angle / 2)]


class AbdomenWorld:
    """The built simulator: body ids by name, and the surgeon's bodies to move each step."""

    def __init__(self, world: World, fingers: bool = True):
        self.world = world
        self.fingers = bool(fingers)   # False: the finger blocks are left out (scenes.worlds.glove_hand draws them)
        self.bodies: dict[str, int] = {}
        c = world.client
        sx, sy, sz = CAVITY_SIZE
        t = 0.01  # side walls 1 cm
        self.bodies["wall"] = _box(world, (sx / 2 + t, sy / 2 + t, WALL_THICKNESS / 2),
                                   (0, 0, WALL_Z + WALL_THICKNESS / 2), WALL_RGBA)
        for name, half, centre, visual in (
                ("side_xm", (t / 2, sy / 2, sz / 2), (-sx / 2 - t / 2, 0, sz / 2), True),
                ("side_xp", (t / 2, sy / 2, sz / 2), (sx / 2 + t / 2, 0, sz / 2), True),
                ("side_yp", (sx / 2, t / 2, sz / 2), (0, sy / 2 + t / 2, sz / 2), True),
                ("side_ym", (sx / 2, t / 2, sz / 2), (0, -sy / 2 - t / 2, sz / 2), False)):
            self.bodies[name] = _box(world, half, centre, WALL_RGBA, visual=visual)
        p.changeDynamics(self.bodies["wall"], -1, lateralFriction=1.0, physicsClientId=c)
        # ports: rings drawn on the wall's outer and inner faces
        for name, (x, y, r) in (("hand_port", HAND_PORT), ("tool_port", TOOL_PORT), ("robot_tool_port", ROBOT_TOOL_PORT)):
            vis = p.createVisualShape(p.GEOM_CYLINDER, radius=r + 0.008, length=WALL_THICKNESS + 0.004,
                                      rgbaColor=(0.25, 0.25, 0.28, 1.0), physicsClientId=c)
            self.bodies[name] = p.createMultiBody(0.0, -1, vis, basePosition=(x, y, WALL_Z + WALL_THICKNESS / 2),
                                                  physicsClientId=c)
        k = KIDNEY
        cx, cy, cz = k["centre"]
        self.bodies["kidney"] = _capsule_between(world, (cx, cy - k["half_length"], cz), (cx, cy + k["half_length"], cz),
                                                 k["radius"], k["rgba"], collide=True)
        for name, tube in HILUM.items():
            self.bodies[name] = _capsule_between(world, tube.start, tube.end, tube.radius, tube.rgba)
        # bowel loops for a busier picture (colours of tissue, none like a marker)
        for i, (centre, r) in enumerate(BOWEL):
            vis = p.createVisualShape(p.GEOM_SPHERE, radius=r, rgbaColor=(0.86, 0.62, 0.55, 1.0), physicsClientId=c)
            self.bodies[f"bowel_{i}"] = p.createMultiBody(0.0, -1, vis, basePosition=centre, physicsClientId=c)
        self._build_surgeon()
        # the floor last: the tiny renderer draws bodies in the order they were made and shades a
        # pixel only if it passes the depth test, so the floor behind the organs, hand and tool is
        # never shaded.  A collision box drawn as one quad (the renderer's cost grows with the
        # screen area of every triangle, and a box has six faces that cover the whole view)
        floor_col = p.createCollisionShape(p.GEOM_BOX, halfExtents=(sx / 2, sy / 2, 0.005), physicsClientId=c)
        quad = [[-sx / 2, -sy / 2, 0.005], [sx / 2, -sy / 2, 0.005], [sx / 2, sy / 2, 0.005], [-sx / 2, sy / 2, 0.005]]
        floor_vis = p.createVisualShape(p.GEOM_MESH, vertices=quad, indices=[0, 1, 2, 0, 2, 3],
                                        rgbaColor=TISSUE_RGBA, physicsClientId=c)
        self.bodies["floor"] = p.createMultiBody(0.0, floor_col, floor_vis, basePosition=(0, 0, -0.005),
                                                 physicsClientId=c)
        p.changeDynamics(self.bodies["floor"], -1, lateralFriction=1.0, physicsClientId=c)

    # -- the surgeon's hand and tool ---------------------------------------------------------
    def _build_surgeon(self) -> None:
        c = self.world.client
        # a square rod, not a cylinder: the tiny renderer scans the screen box of every triangle, and
        # a cylinder's many long, thin side triangles made this 5 mm shaft cost as much as the floor
        shaft = p.createVisualShape(p.GEOM_BOX, halfExtents=(TOOL_SHAFT_RADIUS, TOOL_SHAFT_RADIUS, TOOL_SHAFT_DRAWN / 2),
                                    rgbaColor=SHAFT_RGBA, visualFramePosition=(0, 0, TOOL_SHAFT_DRAWN / 2),
                                    physicsClientId=c)
        self.bodies["tool_shaft"] = p.createMultiBody(0.0, -1, shaft, physicsClientId=c)
        tip = p.createVisualShape(p.GEOM_SPHERE, radius=TOOL_TIP_RADIUS, rgbaColor=(*MARKER_RGB["tool"], 1.0),
                                  physicsClientId=c)
        self.bodies["tool_tip"] = p.createMultiBody(0.0, -1, tip, physicsClientId=c)
        glove = GLOVE_RGBA
        parts = [part for part in HAND_PARTS if self.fingers or part[0] in ("palm", "marker")]
        vis = p.createVisualShapeArray(
            shapeTypes=[p.GEOM_BOX] * len(parts), halfExtents=[half for _, half, _ in parts],
            visualFramePositions=[at for _, _, at in parts],
            rgbaColors=[glove] * (len(parts) - 1) + [(*MARKER_RGB["hand"], 1.0)], physicsClientId=c)
        self.bodies["hand"] = p.createMultiBody(0.0, -1, vis, physicsClientId=c)
        arm = p.createVisualShape(p.GEOM_CYLINDER, radius=FOREARM_RADIUS, length=FOREARM_DRAWN, rgbaColor=SLEEVE_RGBA,
                                  visualFramePosition=(0, 0, FOREARM_DRAWN / 2), physicsClientId=c)
        self.bodies["forearm"] = p.createMultiBody(0.0, -1, arm, physicsClientId=c)

    def place_surgeon(self, hand, tool_tip) -> None:
        """Put the hand's palm centre at ``hand`` and the tool's tip at ``tool_tip`` [m].

        The tool's shaft runs from the tip through its trocar port (the fulcrum); the forearm from
        the wrist through the hand port.
        """
        c = self.world.client
        tip = np.asarray(tool_tip, float)
        port = np.array([TOOL_PORT[0], TOOL_PORT[1], WALL_Z + WALL_THICKNESS / 2])
        p.resetBasePositionAndOrientation(self.bodies["tool_shaft"], tip.tolist(), _z_to(port - tip), physicsClientId=c)
        p.resetBasePositionAndOrientation(self.bodies["tool_tip"], tip.tolist(), [0, 0, 0, 1], physicsClientId=c)
        palm = np.asarray(hand, float)
        wrist, forearm = forearm_pose(palm)
        p.resetBasePositionAndOrientation(self.bodies["hand"], palm.tolist(), [0, 0, 0, 1], physicsClientId=c)
        p.resetBasePositionAndOrientation(self.bodies["forearm"], wrist.tolist(), forearm, physicsClientId=c)

    @staticmethod
    def target_point(target: str, hand, tool_tip) -> np.ndarray:
        """The ground-truth point of a target [m]: the tool's tip, or the centre of the hand's marker
        patch (on the back of the palm, which faces the wall)."""
        if target == "tool":
            return np.asarray(tool_tip, float)
        return np.asarray(hand, float) + np.array([0.0, 0.0, PALM_HALF_EXTENTS[2] + HAND_MARKER_HALF_EXTENTS[2]])

    @staticmethod
    def target_radius(target: str) -> float:
        """How far the target's visible surface lies from its ground-truth point [m] (occlusion test)."""
        return TOOL_TIP_RADIUS if target == "tool" else HAND_MARKER_HALF_EXTENTS[2]

    @staticmethod
    def target_seen(target: str, distance: float, rendered_depth: float) -> bool:
        """The in-view scorers' one depth test: a target ``distance`` [m] in front of the lens is
        seen when the depth rendered at its pixel is no nearer than its surface less
        :data:`IN_VIEW_DEPTH_TOLERANCE`."""
        return rendered_depth >= distance - AbdomenWorld.target_radius(target) - IN_VIEW_DEPTH_TOLERANCE

    @staticmethod
    def line_tolerance(target: str) -> float:
        """How far short of the target a line of sight ends [m] so that the occlusion test agrees
        with :meth:`target_seen` (its surface plus the depth tolerance)."""
        return AbdomenWorld.target_radius(target) + IN_VIEW_DEPTH_TOLERANCE


#: A target counts as in view when the rendered depth at its pixel is no nearer than its surface
#: less this [m] (what lies this close in front of it does not hide it); both scenarios' scorers
#: and their occlusion attributions use it.
IN_VIEW_DEPTH_TOLERANCE = 0.01


#: The abdomen's body that is the simulator's front side wall (-y): collision-only, the side an
#: outside view looks in through.
FRONT_WALL = "side_ym"


def outside_view(world: World, front_wall: int | None, eye, target, fov_deg: float = 45.0,
                 width: int = 640, height: int = 480) -> np.ndarray:
    """The set-up seen from outside, from ``eye`` towards ``target`` [m]: RGB (height, width, 3).

    The simulator's front side wall (``front_wall``, the body ``bodies[FRONT_WALL]``) has no
    visual shape, but PyBullet's renderer draws a body without one by its collision shape, which
    would hide the cavity behind a grey wall: it is moved out of the picture for the render and put
    back (nothing steps the physics in between).  ``front_wall=None``: nothing is moved."""
    c = world.client
    saved = p.getBasePositionAndOrientation(front_wall, physicsClientId=c) if front_wall is not None else None
    try:
        if saved is not None:
            p.resetBasePositionAndOrientation(front_wall, [0.0, 0.0, -50.0], saved[1], physicsClientId=c)
        view = p.computeViewMatrix(list(eye), list(target), [0, 0, 1], physicsClientId=c)
        proj = p.computeProjectionMatrixFOV(fov_deg, width / height, 0.05, 5.0, physicsClientId=c)
        _, _, rgba, _, _ = p.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER,
                                            flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=c)
    finally:
        if saved is not None:
            p.resetBasePositionAndOrientation(front_wall, saved[0], saved[1], physicsClientId=c)
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()


def forearm_pose(palm) -> tuple[np.ndarray, list[float]]:
    """The forearm's base (the wrist) and orientation for a palm centre: it runs to the hand port."""
    palm = np.asarray(palm, float)
    hand_port = np.array([HAND_PORT[0], HAND_PORT[1], WALL_Z + WALL_THICKNESS])
    wrist = palm + np.array([0.0, -PALM_HALF_EXTENTS[1], 0.0])
    return wrist, _z_to(hand_port - wrist)


def build_abdomen(world: World, fingers: bool = True) -> AbdomenWorld:
    """The simulator in ``world``; ``fingers=False`` leaves the hand's finger and thumb blocks out
    (a scene that poses the glove's own fingers, :class:`scenes.worlds.glove_hand.GloveHand`)."""
    return AbdomenWorld(world, fingers)
