"""A UR3 stacks the green, red and blue cubes in the order you ask, bottom to top.

The order becomes a therblig program (TE, G, TL, R for each cube placed), the planner compiles
it into a behaviour tree with the unobservable searches SH and SHP inserted (seed 004 §5.4) and
bounded recovery, and the tree runs on a simulated UR3 with jerk-limited motion and a friction
grasp.  Success is judged from the physics state, not from the robot's beliefs: the cubes must
stand in the requested order, each resting on the one below with centres within 1 cm.

examples:
  therblig run cube-stacking --order green,red,blue --seed 3
  therblig run cube-stacking --order blue,red --seed 1 --json
  therblig run cube-stacking --order red,green,blue --out artefacts/run     (XML, tree picture, PNG)
  therblig run cube-stacking --program artefacts/run/program.xml --seed 3  (run a saved program)
  therblig run cube-stacking --order green,red,blue --cube-at red=0.30,0.10

exit status: 0 when the stack is built, 1 when the robot failed, 2 on bad input (nothing moves).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import py_trees
from py_trees.common import Status

from planners.compile import bind, compile as compile_program, failure_reason, placements
from planners.therbligs import (ProgramError, Therblig, order_to_therbligs, placements_to_therbligs,
                                stack_order_from_therbligs, validate)
from skills.errors import ConfigurationError
from common.files import atomic_write

TICK_PERIOD = 1.0 / 60.0  # s of simulation between two ticks of the tree
DEFAULT_TIMEOUT = 240.0  # s of simulation before a run is abandoned
SETTLE_TIME = 0.5  # s of physics after the tree ends, before the stack is judged
ALIGNMENT_TOLERANCE = 0.01  # m, horizontal offset allowed between a cube and the one below
HEIGHT_TOLERANCE = 0.008  # m, vertical slack of "resting on"


@dataclass
class StackingResult:
    """What a run did, measured from the physics state at the end."""

    success: bool
    order: list[str]
    observed_order: list[str]
    seed: int
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float | None
    ticks: int
    tree_status: str
    failure_reason: str = ""
    max_alignment_error_m: float = float("nan")
    cube_positions: dict[str, list[float]] = field(default_factory=dict)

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


def parse_cube_at(items: Sequence[str], known: Sequence[str]) -> dict[str, tuple[float, float]]:
    """``["red=0.3,0.1"]`` → ``{'red': (0.3, 0.1)}``."""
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


def run_tree(scene, root: py_trees.behaviour.Behaviour, *, timeout: float = DEFAULT_TIMEOUT,
             tick_period: float = TICK_PERIOD) -> tuple[Status, int]:
    """Tick ``root`` bound to the scene's arm until it ends or ``timeout`` s of simulation pass."""
    tree = bind(root, scene.arm)
    steps_per_tick = max(1, int(round(tick_period / scene.world.timestep)))
    deadline = scene.world.time + timeout
    ticks = 0
    try:
        while scene.world.time < deadline:
            tree.tick()
            ticks += 1
            if tree.root.status in (Status.SUCCESS, Status.FAILURE):
                break
            scene.world.step(steps_per_tick)
        else:
            tree.root.stop(Status.INVALID)  # time is up: preempt whatever runs (it stops its motion)
    finally:
        scene.arm.stop()
    return tree.root.status, ticks


def run_program(scene, root: py_trees.behaviour.Behaviour, order: Sequence[str], *,
                timeout: float = DEFAULT_TIMEOUT, tick_period: float = TICK_PERIOD) -> StackingResult:
    """Run a compiled (or loaded) program in ``scene`` and judge the stack from the physics."""
    wall0, sim0 = time.perf_counter(), scene.world.time
    status, ticks = run_tree(scene, root, timeout=timeout, tick_period=tick_period)
    scene.world.run_for(SETTLE_TIME)
    wall = time.perf_counter() - wall0
    sim = scene.world.time - sim0
    positions = {c: scene.cube_pose(c).position for c in scene.cubes}
    observed, err = observed_stack(positions, scene.cube_size, scene.table_top_z)
    success = observed == list(order)
    reason = failure_reason(root) if status == Status.FAILURE else ""
    if status == Status.RUNNING or status == Status.INVALID:
        reason = f"timed out after {timeout:.0f} s of simulation"
    if status == Status.SUCCESS and not success:
        reason = "the tree believed it succeeded, but the physics shows a different stack"
    return StackingResult(
        success=success, order=list(order), observed_order=observed, seed=int(scene.seed),
        sim_time_s=round(sim, 4), wall_time_s=round(wall, 4),
        real_time_factor=round(sim / wall, 2) if wall > 0 else None, ticks=ticks,
        tree_status=status.value if hasattr(status, "value") else str(status), failure_reason=reason,
        max_alignment_error_m=err, cube_positions={c: [round(float(v), 5) for v in p] for c, p in positions.items()})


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


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--order", help="bottom-to-top colours, comma separated, e.g. green,red,blue "
                        "(default: the program's own order with --program, else green,red,blue)")
    parser.add_argument("--seed", type=int, default=3, help="seed of the cube placement (default 3)")
    parser.add_argument("--program", metavar="XML", help="run a saved BehaviorTree.CPP v4 program instead of "
                        "compiling one from --order")
    parser.add_argument("--cube-at", action="append", metavar="COLOUR=X,Y", default=[],
                        help="put a cube at X,Y metres in the robot's base frame (repeatable); "
                        "refused if the UR3 cannot reach it")
    parser.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT,
                        help=f"seconds of simulation before giving up (default {DEFAULT_TIMEOUT:.0f})")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the report")
    parser.add_argument("--out", metavar="DIR", help="write program.xml, tree.png, final_scene.png and result.json")
    parser.add_argument("--gui", action="store_true", help="show PyBullet's window (needs a display)")
    parser.add_argument("--quiet", action="store_true", help="do not print the tree")


def main(args: argparse.Namespace) -> int:
    from scenes.worlds.cube_stacking import COLOURS, CubeStackingWorld

    known = list(COLOURS)
    # Everything that can be wrong with the input is checked before the world is built.
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        raise ConfigurationError(f"--timeout must be a positive number of seconds, got {args.timeout}")
    cube_at = parse_cube_at(args.cube_at, known)
    if args.program:
        root, program = load_program(args.program, known)
        order = stack_order_from_therbligs(program)
        if args.order and parse_order(args.order, known) != order:
            raise ProgramError(f"{args.program} stacks {','.join(order)}, not the --order {args.order}")
    else:
        order = parse_order(args.order or "green,red,blue", known)
        program = order_to_therbligs(order)
        root = compile_program(program, known_objects=known)
    out = Path(args.out) if args.out else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)

    with CubeStackingWorld(args.seed, gui=args.gui, cube_at=cube_at) as scene:
        if not args.json and not args.quiet:
            from planners.draw import ascii_tree

            print("program: " + ", ".join(str(t) for t in program))
            print(ascii_tree(root))
        result = run_program(scene, root, order, timeout=args.timeout)
        if out is not None:
            from planners.draw import GRAPHVIZ_HINT, draw_tree
            from planners.xml_io import save_xml

            save_xml(root, out / "program.xml")
            backend = draw_tree(root, out / "tree.png")
            if backend != "graphviz":
                print(f"note: {GRAPHVIZ_HINT}", file=sys.stderr)
            scene.snapshot_png(str(out / "final_scene.png"))
            atomic_write(out / "result.json", json.dumps(result.to_json(), indent=2, allow_nan=False) + "\n")
            if not args.json:
                print(f"wrote {out / 'program.xml'}, {out / 'tree.png'} ({backend}), "
                      f"{out / 'final_scene.png'}, {out / 'result.json'}", file=sys.stderr)

    if args.json:
        print(json.dumps(result.to_json(), allow_nan=False))
    else:
        verdict = "SUCCESS" if result.success else "FAILURE"
        print(f"{verdict}: asked {','.join(result.order)}, built {','.join(result.observed_order) or 'nothing'}"
              + (f" (worst centre offset {result.max_alignment_error_m * 1000:.1f} mm)"
                 if np.isfinite(result.max_alignment_error_m) else ""))
        if result.failure_reason:
            print(f"why: {result.failure_reason}")
        print(f"sim time {result.sim_time_s:.1f} s, wall time {result.wall_time_s:.1f} s, "
              f"real-time factor {result.real_time_factor:.1f}, {result.ticks} ticks")
    return 0 if result.success else 1
