"""The task options of the cube-stacking commands, and their pre-flight check, in one place.

``therblig run cube-stacking`` and ``therblig demo cube-stacking`` both take ``--order``,
``--task``, ``--cubes`` and ``--pads``; :func:`add_task_arguments` declares them and
:func:`task_from_arguments` turns them into the towers, the number of cubes on the table and
whether the pads are marked, refusing (one-line :class:`~skills.errors.ConfigurationError` or
:class:`~planners.therbligs.ProgramError`, before anything is rendered or moves) an unknown colour
or pad, a cube used twice, a task that needs more cubes than ``--cubes`` puts on the table, and a
tower taller than the arm can build where it would stand.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from common.checks import nonempty, positive_int
from planners.therbligs import Tower
from skills.errors import ConfigurationError

__all__ = ["CubeTask", "add_task_arguments", "task_from_arguments", "check_cubes_suffice", "check_reach"]


@dataclass(frozen=True)
class CubeTask:
    """What a cube-stacking command was asked for: the towers, how many cubes lie out, and the pads."""

    towers: list[Tower]
    cubes: int
    pads: bool

    @property
    def plain(self) -> bool:
        """One tower standing on its bottom cube (the original task, judged as before)."""
        return len(self.towers) == 1 and self.towers[0].place is None


def add_task_arguments(parser: argparse.ArgumentParser, *, where: str = "the table",
                       order_default: str = "green,red,blue", builder: str = "the robot") -> None:
    """``--order``, ``--task``, ``--cubes`` and ``--pads``, worded for ``where`` the cubes lie and who builds."""
    parser.add_argument("--order", type=nonempty,
                        help=f"the one tower {builder} builds, bottom first, comma separated, e.g. blue,red "
                        f"(default {order_default})")
    parser.add_argument("--task", type=nonempty, metavar="TOWERS",
                        help=f"several towers {builder} builds, separated by '|', each bottom first; a tower may "
                        "start on a pad: \"red,blue,green | pad:A,yellow,purple\" (instead of --order)")
    parser.add_argument("--cubes", type=positive_int, metavar="N",
                        help=f"cubes on {where}, 2 to 6 (default: three, or as many as the task needs); "
                        "without --order or --task: one tower of all N in an order drawn from --seed")
    parser.add_argument("--pads", action="store_true",
                        help="mark the pads A, B and C (on by itself when the task names a pad)")


def check_cubes_suffice(towers: list[Tower], cubes: int | None) -> int:
    """The cubes the world holds: ``cubes``, or as many as the towers need; too few is refused."""
    from scenes.scenarios.cube_stacking import cubes_needed
    from scenes.worlds.cube_stacking import ALL_COLOURS

    known = list(ALL_COLOURS)
    needed = cubes_needed(towers, known)
    if cubes is None:
        return needed
    if cubes < needed:
        missing = next(c for t in towers for c in t.cubes if known.index(c) >= cubes)
        raise ConfigurationError(f"the task needs the {missing} cube, but --cubes {cubes} puts only "
                                 f"{', '.join(known[:cubes])} on the table")
    return int(cubes)


def check_reach(task: CubeTask, seed: int, robot: str | None = None) -> None:
    """Refuse a tower taller than the arm can build where it stands (the world is built, nothing moves)."""
    from scenes.scenarios.cube_stacking import check_task_fits
    from scenes.worlds.cube_stacking import CubeStackingWorld

    options = {} if robot is None else {"robot": robot}
    with CubeStackingWorld(seed, cubes=task.cubes, pads=task.pads, **options) as world:
        check_task_fits(task.towers, world)


def task_from_arguments(args: argparse.Namespace, *, default_order: str | None = None,
                        reach: bool = False) -> CubeTask:
    """The task ``args`` ask for (``--order``/``--task``/``--cubes``/``--pads`` and ``--seed``), checked.

    ``default_order``: the tower when none of ``--order``, ``--task`` and ``--cubes`` is given.
    ``reach``: also build the world of ``--seed`` and refuse a tower the arm cannot build (for a
    command that would otherwise find out only after minutes of work).
    """
    from scenes.scenarios.cube_stacking import choose_task

    order = args.order
    if order is None and args.task is None and args.cubes is None and default_order is not None:
        order = default_order
    towers = choose_task(order=order, task=args.task, cubes=args.cubes, seed=args.seed)
    cubes = check_cubes_suffice(towers, args.cubes)
    task = CubeTask(towers=towers, cubes=cubes, pads=bool(args.pads or any(t.place for t in towers)))
    if reach:
        check_reach(task, args.seed)
    return task
