"""A flat arena closed by four walls, for the mobile-base scenarios.

Walls are static boxes; their body ids are returned so that a robot can report contacts with
them.  The arena is centred on the world origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import pybullet as p

from scenes.sim.world import World
from skills.errors import ConfigurationError

ARENA_SIZE = (6.0, 6.0)      # m, inner length (x) and width (y)
WALL_THICKNESS = 0.10        # m
WALL_HEIGHT = 0.50           # m


@dataclass(frozen=True)
class Arena:
    size: tuple[float, float]
    floor: int
    walls: tuple[int, ...]

    @property
    def obstacles(self) -> tuple[int, ...]:
        return self.walls

    def inside(self, x: float, y: float, margin: float = 0.0) -> bool:
        return abs(x) <= self.size[0] / 2 - margin and abs(y) <= self.size[1] / 2 - margin


def _box(client: int, half, pos, colour) -> int:
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=colour, physicsClientId=client)
    return p.createMultiBody(0.0, col, vis, basePosition=pos, physicsClientId=client)


def build_arena(world: World, size: tuple[float, float] = ARENA_SIZE) -> Arena:
    """Add the floor and four walls of an arena ``size`` (inner x, y extent) to ``world``."""
    sx, sy = float(size[0]), float(size[1])
    if not (1.0 <= sx <= 100.0 and 1.0 <= sy <= 100.0):
        raise ConfigurationError(f"arena size must lie between 1 and 100 m, got {size}")
    c = world.client
    plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
    floor = p.createMultiBody(0.0, plane, physicsClientId=c)
    t, h = WALL_THICKNESS, WALL_HEIGHT
    grey = [0.6, 0.6, 0.65, 1.0]
    walls = (
        _box(c, [sx / 2 + t, t / 2, h / 2], [0.0, sy / 2 + t / 2, h / 2], grey),
        _box(c, [sx / 2 + t, t / 2, h / 2], [0.0, -sy / 2 - t / 2, h / 2], grey),
        _box(c, [t / 2, sy / 2, h / 2], [sx / 2 + t / 2, 0.0, h / 2], grey),
        _box(c, [t / 2, sy / 2, h / 2], [-sx / 2 - t / 2, 0.0, h / 2], grey),
    )
    return Arena((sx, sy), floor, walls)
