"""Simulated scenes for tests, each a context manager that closes its PyBullet client on the way
out, whether the test passed, failed or raised.

PyBullet is imported only when a scene is made, so tests that use fakes alone never load it.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Callable, Iterator

import py_trees
from py_trees.common import Status

from .ticking import describe

__all__ = ["cube_world", "teleop_arena", "surgical_scene", "TeleopArena", "SurgicalScene", "tick_in_simulation"]

STEPS_PER_TICK = 4  # physics steps per tree tick: 1/60 s at the cube world's 240 Hz


@contextmanager
def cube_world(seed: int = 0, **options: Any) -> Iterator[Any]:
    """The seeded cube-stacking world (``scenes.worlds.cube_stacking.CubeStackingWorld``; options
    such as ``cube_at={"red": (0.3, 0.1)}`` or ``robot="ur3"`` are passed on)."""
    from scenes.worlds.cube_stacking import CubeStackingWorld

    with CubeStackingWorld(seed, **options) as scene:
        yield scene


@dataclass
class TeleopArena:
    """The walled arena of the teleoperation scenario with a simulated Pioneer 3-DX in it."""

    world: Any
    arena: Any
    base: Any


@contextmanager
def teleop_arena(size: tuple[float, float] = (6.0, 6.0), **base_options: Any) -> Iterator[TeleopArena]:
    """A ``size`` (m) arena closed by walls, and the mobile base at its centre (options such as
    ``pose=BasePose(...)`` go to ``scenes.sim.diff_drive.DiffDriveBase``)."""
    from scenes.sim.diff_drive import DiffDriveBase
    from scenes.sim.world import World
    from scenes.worlds.arena import build_arena

    with World() as world:
        arena = build_arena(world, size)
        yield TeleopArena(world, arena, DiffDriveBase(world, obstacles=arena.walls, **base_options))


@dataclass
class SurgicalScene:
    """The abdomen of the endoscope scenario and the WAM magnet rig that holds the camera to its wall."""

    world: Any
    abdomen: Any
    rig: Any


@contextmanager
def surgical_scene(start_view: str = "overview", seed: int = 0) -> Iterator[SurgicalScene]:
    """The abdomen with the magnetic camera rig at the preset ``start_view`` (as the endoscope
    scenario builds them, without the scripted surgeon)."""
    from scenes.scenarios.endoscope_follow import FRAME_HZ, MAGNET_REGION, PHYSICS_HZ
    from scenes.sim.magnet_rig import WamMagnetRig
    from scenes.sim.world import World
    from scenes.worlds.abdomen import VIEW_PRESETS, WALL_THICKNESS, WALL_Z, build_abdomen
    from skills.endoscope import ViewPreset

    presets = {k: ViewPreset(tuple(v["xy"]), float(v["fov_deg"])) for k, v in VIEW_PRESETS.items()}
    if start_view not in presets:
        from skills.errors import ConfigurationError
        raise ConfigurationError(f"unknown view {start_view!r}; the presets are {', '.join(presets)}")
    start = presets[start_view]
    with World(timestep=1.0 / PHYSICS_HZ) as world:
        abdomen = build_abdomen(world)
        rig = WamMagnetRig(world, WALL_Z, WALL_THICKNESS, start.xy, MAGNET_REGION, presets,
                           fov_deg=start.fov_deg, rate_hz=FRAME_HZ, seed=int(seed))
        yield SurgicalScene(world, abdomen, rig)


def tick_in_simulation(tree: py_trees.trees.BehaviourTree, world: Any, status: Status = Status.SUCCESS, *,
                       seconds: float = 30.0, steps_per_tick: int = STEPS_PER_TICK,
                       on_tick: Callable[[py_trees.trees.BehaviourTree], object] | None = None) -> float:
    """Tick ``tree`` every ``steps_per_tick`` physics steps of ``world`` until its root reaches
    ``status``; return the simulated seconds it took.  AssertionError (with the tree drawn) when
    it ends otherwise or ``seconds`` of simulation pass first."""
    start = world.time
    while world.time - start < seconds:
        tree.tick()
        if on_tick is not None:
            on_tick(tree)
        got = tree.root.status
        if got == status:
            return world.time - start
        if got in (Status.SUCCESS, Status.FAILURE):
            raise AssertionError(f"{tree.root.name!r} ended {got.name} after {world.time - start:.2f} s of "
                                 f"simulation, expected {status.name}:\n{describe(tree)}")
        world.step(steps_per_tick)
    raise AssertionError(f"{tree.root.name!r} is still {tree.root.status.name} after {seconds} s of simulation, "
                         f"expected {status.name}:\n{describe(tree)}")
