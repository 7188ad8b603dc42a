"""Ready-made simulated scenes (a world, its robots, props and sensors)."""

from scenes.worlds.cube_stacking import CubeStackingWorld

__all__ = ["CubeStackingWorld"]
