"""Cube stacking: a UR3 builds towers of coloured cubes (one or several, on their bottom cube or on pads).

The order becomes a therblig program (TE, G, TL, R for each cube placed), the planner compiles
it into a behaviour tree with the unobservable searches SH and SHP inserted (seed 004 §5.4) and
bounded recovery, and the tree runs on a simulated UR3 with jerk-limited motion and a friction
grasp.  Success is judged from the physics state, not from the robot's beliefs: the cubes must
stand in the requested order, each resting on the one below with centres within 1 cm (and a
tower on a pad with its bottom cube on the pad, centre within :data:`PAD_TOLERANCE`).

A task is one tower (``order``, bottom first: the original three-cube task) or several
(:class:`planners.therbligs.Tower`, e.g. from :func:`planners.therbligs.parse_task` of
``"red,blue,green | pad:A,yellow,purple"``); the world holds the cubes the task needs (three at
least) and the pads when the task names one.

This module is the scenario as a library (:class:`CubeStacking` for :mod:`scenes.runner`, the
judge :func:`observed_stack`, the input checks and the program loader); the command
``therblig run cube-stacking`` is :mod:`therblig.commands.run_cube_stacking`, and the benchmarks
call the same scenario through the runner.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import py_trees
from py_trees.common import Status

from common.files import write_json
from planners.compile import bind, compile as compile_program, failure_reason, placements
from planners.therbligs import (ProgramError, Therblig, Tower, order_to_therbligs, placements_to_therbligs,
                                task_to_therbligs, towers_from_therbligs, validate)
from scenes.runner import Episode, Scenario, run_episode
from skills.errors import ConfigurationError

TICK_PERIOD = 1.0 / 60.0  # s of simulation between two ticks of the tree
DEFAULT_TIMEOUT = 240.0  # s of simulation before a run is abandoned
SETTLE_TIME = 0.5  # s of physics after the tree ends, before the stack is judged
ALIGNMENT_TOLERANCE = 0.01  # m, horizontal offset allowed between a cube and the one below
HEIGHT_TOLERANCE = 0.008  # m, vertical slack of "resting on"
PAD_TOLERANCE = 0.02  # m, horizontal offset allowed between a tower's bottom cube and its pad's centre
#: what a run with an output folder can leave, in the order written by default
ARTEFACTS = ("program.xml", "tree.png", "final_scene.png", "result.json")


@dataclass
class StackingResult:
    """What a run did, measured from the physics state at the end."""

    success: bool
    order: list  # the cubes bottom first; one list per tower when there are several
    observed_order: list
    seed: int
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float | None
    ticks: int
    tree_status: str
    failure_reason: str = ""
    max_alignment_error_m: float = float("nan")
    cube_positions: dict[str, list[float]] = field(default_factory=dict)
    task: str = ""  # the towers as --task writes them ("red,blue | pad:A,green")

    def to_json(self) -> dict:
        out = asdict(self)
        out["max_alignment_error_m"] = (None if not np.isfinite(self.max_alignment_error_m)
                                        else self.max_alignment_error_m)
        return out


def parse_order(text: str, known: Sequence[str]) -> list[str]:
    """``"green,red,blue"`` → ``['green', 'red', 'blue']``, refusing unknown or repeated colours."""
    order = [c.strip().lower() for c in str(text).split(",")]
    if "" in order:
        raise ConfigurationError(f"--order has an empty entry: {text!r} (write colours like green,red,blue)")
    unknown = [c for c in order if c not in known]
    if unknown:
        raise ConfigurationError(f"unknown colour {unknown[0]!r} in --order; the cubes are {', '.join(known)}")
    if len(order) < 2:
        raise ConfigurationError(f"--order needs at least two colours, bottom to top (got {text!r})")
    if len(set(order)) != len(order):
        raise ConfigurationError(f"--order names a cube twice: {text!r}")
    return order


def choose_task(*, order: str | None = None, task: str | None = None, cubes: int | None = None,
                seed: int = 0) -> list[Tower]:
    """The towers a run builds, from the command line's ``--order``, ``--task`` or ``--cubes``.

    ``--order`` (one tower, bottom first) and ``--task`` (towers separated by ``|``, each may start
    on a pad) exclude each other; with neither, ``--cubes N`` asks for one tower of all N cubes
    in an order drawn from ``seed``, and nothing at all for green,red,blue.  With ``--cubes`` every
    cube named must be one of the N the world then holds.  Refusals are one-line errors.
    """
    from planners.therbligs import parse_task
    from scenes.worlds.cube_stacking import ALL_COLOURS, MAX_CUBES

    known = list(ALL_COLOURS)
    if cubes is not None and not 2 <= int(cubes) <= MAX_CUBES:
        raise ConfigurationError(f"--cubes must be 2 to {MAX_CUBES} (the colours are {', '.join(known)}), got {cubes}")
    if order is not None and task is not None:
        raise ConfigurationError("give --order (one tower) or --task (several towers), not both")
    if task is not None:
        try:
            towers = parse_task(task, known)
        except ProgramError as exc:
            raise ConfigurationError(str(exc)) from None
    elif order is not None:
        towers = [Tower(tuple(parse_order(order, known)))]
    elif cubes is not None:
        rng = np.random.default_rng(seed)
        towers = [Tower(tuple(str(c) for c in rng.permutation(known[: int(cubes)])))]
    else:
        towers = [Tower(("green", "red", "blue"))]
    if cubes is not None:
        held = known[: int(cubes)]
        extra = [c for t in towers for c in t.cubes if c not in held]
        if extra:
            raise ConfigurationError(f"the task needs the {extra[0]} cube, but --cubes {cubes} puts only "
                                     f"{', '.join(held)} on the table")
    return towers


def task_text(towers: Sequence[Tower]) -> str:
    """``"red,blue | pad:A,green"``: how a task is written on the command line."""
    return " | ".join(str(t) for t in towers)


def parse_cube_at(items: Sequence[str], known: Sequence[str]) -> dict[str, tuple[float, float]]:
    """``["red=0.3,0.1"]`` → ``{'red': (0.3, 0.1)}``, refusing a colour placed twice and non-finite X,Y."""
    out: dict[str, tuple[float, float]] = {}
    for item in items or []:
        colour, sep, xy = item.partition("=")
        colour = colour.strip().lower()
        if not sep or colour not in known:
            raise ConfigurationError(f"--cube-at wants COLOUR=X,Y with COLOUR one of {', '.join(known)}, got {item!r}")
        try:
            x, y = (float(v) for v in xy.split(","))
        except ValueError:
            raise ConfigurationError(f"--cube-at {item!r}: X,Y must be two numbers in metres") from None
        if not (np.isfinite(x) and np.isfinite(y)):
            raise ConfigurationError(f"--cube-at {item!r}: X,Y must be finite numbers in metres")
        if colour in out:
            raise ConfigurationError(f"--cube-at places the {colour} cube twice; give each colour once")
        out[colour] = (x, y)
    return out


def observed_stack(positions: dict[str, np.ndarray], cube_size: float, table_z: float = 0.0) -> tuple[list[str], float]:
    """The tallest tower of cubes resting on each other, bottom to top, and its worst xy offset.

    A cube rests on the table when its centre is half a cube above it, and on another cube when
    it is one cube higher and within :data:`ALIGNMENT_TOLERANCE` horizontally.
    """
    best: list[str] = []
    best_err = float("nan")
    for bottom, pos in positions.items():
        if abs(pos[2] - (table_z + cube_size / 2.0)) > HEIGHT_TOLERANCE:
            continue
        tower, worst = [bottom], 0.0
        while True:
            below = positions[tower[-1]]
            above = [(c, float(np.linalg.norm(p[:2] - below[:2]))) for c, p in positions.items()
                     if c not in tower and abs(p[2] - below[2] - cube_size) <= HEIGHT_TOLERANCE]
            above = [(c, e) for c, e in above if e <= ALIGNMENT_TOLERANCE]
            if not above:
                break
            cube, err = min(above, key=lambda ce: ce[1])
            tower.append(cube)
            worst = max(worst, err)
        if len(tower) > len(best):
            best, best_err = tower, (worst if len(tower) > 1 else float("nan"))
    return best, best_err


def chain_from(bottom: str, positions: dict[str, np.ndarray], cube_size: float,
               table_z: float = 0.0) -> tuple[list[str], float]:
    """The cubes resting one on another from ``bottom`` up (``[]`` if ``bottom`` is not on the table)."""
    pos = positions.get(bottom)
    if pos is None or abs(pos[2] - (table_z + cube_size / 2.0)) > HEIGHT_TOLERANCE:
        return [], float("nan")
    tower, worst = [bottom], 0.0
    while True:
        below = positions[tower[-1]]
        above = [(c, float(np.linalg.norm(p[:2] - below[:2]))) for c, p in positions.items()
                 if c not in tower and abs(p[2] - below[2] - cube_size) <= HEIGHT_TOLERANCE]
        above = [(c, e) for c, e in above if e <= ALIGNMENT_TOLERANCE]
        if not above:
            return tower, (worst if len(tower) > 1 else float("nan"))
        cube, err = min(above, key=lambda ce: ce[1])
        tower.append(cube)
        worst = max(worst, err)


def judge_towers(towers: Sequence[Tower], positions: dict[str, np.ndarray], cube_size: float,
                 pads: dict[str, tuple[float, float]], table_z: float = 0.0) -> tuple[bool, list[list[str]], float]:
    """Are all ``towers`` standing (each exactly its cubes, bottom on its pad if it has one)?

    Returns (success, the chain standing on each tower's bottom cube, worst xy offset).
    """
    from skills.workcell import pad_name

    ok, seen, worst = True, [], 0.0
    for tower in towers:
        chain, err = chain_from(tower.cubes[0], positions, cube_size, table_z)
        seen.append(chain)
        if np.isfinite(err):
            worst = max(worst, err)
        if chain != list(tower.cubes):
            ok = False
        if tower.place is not None and chain:
            pad = np.asarray(pads.get(pad_name(tower.place), (np.inf, np.inf)))
            if not np.linalg.norm(positions[tower.cubes[0]][:2] - pad) <= PAD_TOLERANCE:
                ok = False
    return ok, seen, (worst if any(len(c) > 1 for c in seen) else float("nan"))


def cubes_needed(towers: Sequence[Tower], known: Sequence[str]) -> int:
    """How many cubes the world must hold for ``towers``: up to the last colour used (three at least)."""
    from scenes.worlds.cube_stacking import DEFAULT_CUBES

    used = [c for t in towers for c in t.cubes]
    return max([DEFAULT_CUBES] + [list(known).index(c) + 1 for c in used])


class CubeStacking(Scenario):
    """The scenario as the runner sees it: a program, a stack order and the world of a seed.

    ``root`` is the compiled (or loaded) tree; without it the program compiled from ``order`` is
    used.  ``world_options`` go to :class:`scenes.worlds.cube_stacking.CubeStackingWorld` as
    given (``gui``, ``cube_at``, ...).  ``artefacts`` picks which of :data:`ARTEFACTS` a run with an
    output folder writes, in that order.
    """

    def __init__(self, order: Sequence[str] | Sequence[Tower], root: py_trees.behaviour.Behaviour | None = None, *,
                 seed: int = 3, timeout: float = DEFAULT_TIMEOUT, tick_period: float = TICK_PERIOD,
                 artefacts: Sequence[str] = ARTEFACTS, **world_options) -> None:
        unknown = [a for a in artefacts if a not in ARTEFACTS]
        if unknown:
            raise ConfigurationError(f"unknown artefact {unknown[0]!r}; a cube-stacking run writes {', '.join(ARTEFACTS)}")
        items = list(order)
        if items and all(isinstance(t, Tower) for t in items):
            self.towers = items
        else:
            self.towers = [Tower(tuple(items))]
        #: one plain tower keeps the original judge (the tallest tower must be it)
        self.plain = len(self.towers) == 1 and self.towers[0].place is None
        self.order = list(self.towers[0].cubes) if len(self.towers) == 1 else [list(t.cubes) for t in self.towers]
        self.root = root
        self.seed = seed
        self.timeout = float(timeout)
        self.tick_period = float(tick_period)
        self.artefacts = tuple(artefacts)
        self.world_options = world_options
        self.drawing_backend: str | None = None  # how tree.png was drawn, once written

    def build(self):
        from scenes.worlds.cube_stacking import ALL_COLOURS, CubeStackingWorld

        if self.root is None:
            program = order_to_therbligs(self.order) if self.plain else task_to_therbligs(self.towers)
            self.root = compile_program(program, known_objects=list(ALL_COLOURS))
        options = dict(self.world_options)
        options.setdefault("cubes", cubes_needed(self.towers, list(ALL_COLOURS)))
        options.setdefault("pads", any(t.place for t in self.towers))
        world = CubeStackingWorld(self.seed, **options)
        try:
            check_task_fits(self.towers, world)
        except BaseException:
            world.close()
            raise
        return world

    def bind(self, scene) -> py_trees.trees.BehaviourTree:
        return bind(self.root, scene.arm)

    def deadline(self, scene) -> float:
        return scene.world.time + self.timeout

    def halt(self, scene) -> None:
        scene.arm.stop()

    def settle(self, scene) -> None:
        scene.world.run_for(SETTLE_TIME)

    def judge(self, scene, episode: Episode) -> StackingResult:
        positions = {c: scene.cube_pose(c).position for c in scene.cubes}
        if self.plain:
            observed, err = observed_stack(positions, scene.cube_size, scene.table_top_z)
            success = observed == self.order
        else:
            success, chains, err = judge_towers(self.towers, positions, scene.cube_size, scene.pads,
                                                scene.table_top_z)
            observed = chains[0] if len(self.towers) == 1 else chains
        status = episode.status
        reason = failure_reason(self.root) if status == Status.FAILURE else ""
        if status == Status.RUNNING or status == Status.INVALID:
            reason = f"timed out after {self.timeout:.0f} s of simulation"
        if status == Status.SUCCESS and not success:
            reason = "the tree believed it succeeded, but the physics shows a different stack"
        sim, wall = round(episode.sim_time_s, 4), round(episode.wall_time_s, 4)
        return StackingResult(
            success=success, order=list(self.order), observed_order=observed, seed=int(scene.seed),
            sim_time_s=sim, wall_time_s=wall,
            real_time_factor=round(episode.sim_time_s / episode.wall_time_s, 2) if episode.wall_time_s > 0 else None,
            ticks=episode.ticks, tree_status=status.value if hasattr(status, "value") else str(status),
            failure_reason=reason, max_alignment_error_m=err,
            cube_positions={c: [round(float(v), 5) for v in p] for c, p in positions.items()},
            task=task_text(self.towers))

    def write_artefacts(self, scene, result: StackingResult, out: Path) -> list[str]:
        from planners.draw import draw_tree
        from planners.xml_io import save_xml

        written = []
        for name in self.artefacts:
            path = out / name
            if name == "program.xml":
                save_xml(self.root, path)
            elif name == "tree.png":
                self.drawing_backend = draw_tree(self.root, path)
                written.append(f"{path} ({self.drawing_backend})")
                continue
            elif name == "final_scene.png":
                scene.snapshot_png(str(path))
            elif name == "result.json":
                write_json(path, result.to_json())
            written.append(str(path))
        return written


def check_task_fits(towers: Sequence[Tower], world) -> None:
    """Refuse (ConfigurationError, before anything moves) a task the world cannot hold or the arm reach."""
    from skills.workcell import pad_name

    missing = [c for t in towers for c in t.cubes if c not in world.cubes]
    if missing:
        raise ConfigurationError(f"the task needs the {missing[0]} cube, but the world holds only "
                                 f"{len(world.cubes)} cubes ({', '.join(world.cubes)})")
    for t in towers:
        if t.place is not None and pad_name(t.place) not in world.pads:
            raise ConfigurationError(f"the task puts a tower on {t.place}, but the table has "
                                     f"{'no pads (add --pads)' if not world.pads else 'pads ' + ', '.join(world.pads)}")
    for t in towers:
        bottom = None if t.place else t.cubes[0]
        reach = world.max_tower_height(bottom, pad_name(t.place) if t.place else None)
        if len(t.cubes) > 2 and len(t.cubes) > reach:
            where = (f"on {t.place}" if t.place else f"on the {bottom} cube where it was put"
                     if bottom in getattr(world, "_cube_at", {}) else "wherever the cubes lie")
            raise ConfigurationError(f"the tower {t} has {len(t.cubes)} cubes, taller than the {world.robot.label} "
                                     f"can build {where} (at most {reach})")


def run_program(scene, root: py_trees.behaviour.Behaviour, order: Sequence[str], *,
                timeout: float = DEFAULT_TIMEOUT, tick_period: float = TICK_PERIOD) -> StackingResult:
    """Run a compiled (or loaded) program in a scene already built and judge the stack from the physics.

    For callers that build (and perhaps instrument) the world themselves; otherwise
    ``run_scenario(CubeStacking(order, root, seed=...))`` builds it too.
    """
    scenario = CubeStacking(order, root, seed=int(scene.seed), timeout=timeout, tick_period=tick_period)
    return run_episode(scenario, scene)[0]


def load_program(path: str, known: Sequence[str]) -> tuple[py_trees.behaviour.Behaviour, list[Therblig]]:
    """A saved program (BehaviorTree.CPP v4 XML) and the therbligs its releases stand for.

    Every cube the file names (direct ``colour``/``cube`` ports and ``{cubes/<colour>}`` keys)
    must be one of ``known``, and the program its releases stand for must obey the therblig
    grammar; otherwise :class:`ProgramError` — before anything moves.
    """
    from planners.xml_io import load_xml

    root = load_xml(path)
    for node in root.iterate():
        for port, value in getattr(node, "port_spec", {}).items():
            value = str(value)
            name = value.strip("{}").split("/", 1)[1] if value.startswith("{cubes/") else (
                value if port in ("colour", "cube") else None)
            if name is not None and name not in known:
                raise ProgramError(f"{path}: node {node.name!r} names an unknown cube {name!r} "
                                   f"(port {port}); the cubes are {', '.join(known)}")
    program = placements_to_therbligs(placements(root))
    validate(program, known_objects=known)
    return root, program


def program_towers(program: Sequence[Therblig]) -> list[Tower]:
    """The towers a program leaves (one plain tower reads as before)."""
    towers = towers_from_therbligs(program)
    if not towers:
        raise ProgramError("the program builds no tower (it puts no cube on another cube or a pad)")
    return towers
