"""A UR3 builds the towers of coloured cubes you ask for: one tower, several, on marked pads.

The order becomes a therblig program (TE, G, TL, R for each cube placed), the planner compiles
it into a behaviour tree with the unobservable searches SH and SHP inserted (seed 004 §5.4) and
bounded recovery, and the tree runs on a simulated UR3 with jerk-limited motion and a friction
grasp.  Success is judged from the physics state, not from the robot's beliefs: the cubes must
stand in the requested order, each resting on the one below with centres within 1 cm.

The world holds up to six cubes (green, red, blue, yellow, purple, cyan; three unless the task
needs more or --cubes says) and, with --pads or a task that names one, the pads A, B and C.

examples:
  therblig run cube-stacking --order green,red,blue --seed 3
  therblig run cube-stacking --task "red,blue,green | yellow,purple" --seed 2    (two towers)
  therblig run cube-stacking --task "pad:A,red,blue | pad:C,green" --seed 1      (towers on pads)
  therblig run cube-stacking --cubes 5 --seed 4          (one tower of five cubes, order from the seed)
  therblig run cube-stacking --order blue,red --seed 1 --json
  therblig run cube-stacking --order red,green,blue --out artefacts/run     (XML, tree picture, PNG)
  therblig run cube-stacking --program artefacts/run/program.xml --seed 3  (run a saved program)
  therblig run cube-stacking --order green,red,blue --cube-at red=0.30,0.10

task syntax: towers separated by '|', each bottom first, comma separated; a tower may start
with a pad (pad:A,red,blue: red on pad A, blue on red).  Refused before anything moves: an
unknown colour or pad, a cube used twice, a tower taller than the arm can build, a cube the
world does not hold (--cubes).

exit status: 0 when the stack is built, 1 when the robot failed, 2 on bad input (nothing moves).
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from common.checks import (check_out_dir, existing_file, nonempty, nonnegative_int, positive_float,
                           writable_out_dir)
from common.files import to_json
from planners.compile import compile as compile_program
from planners.therbligs import ProgramError, order_to_therbligs, task_to_therbligs
from scenes.runner import run_scenario
from scenes.runner import RUN_LOG
from scenes.scenarios.cube_stacking import (ARTEFACTS, DEFAULT_TIMEOUT, CubeStacking, load_program, parse_cube_at,
                                            program_towers, task_text)
from skills.errors import ConfigurationError
from therblig.commands.cube_task import add_task_arguments, check_cubes_suffice, task_from_arguments


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_task_arguments(parser, where="the table", order_default="the program's own with --program, else "
                       "green,red,blue")
    parser.add_argument("--seed", type=nonnegative_int, default=3, help="seed of the cube placement (default 3)")
    parser.add_argument("--program", metavar="XML", type=existing_file, help="run a saved BehaviorTree.CPP v4 program instead of "
                        "compiling one from --order")
    parser.add_argument("--cube-at", action="append", type=nonempty, metavar="COLOUR=X,Y", default=[],
                        help="put a cube at X,Y metres in the robot's base frame (repeatable); "
                        "refused if the UR3 cannot reach it; one per colour)")
    parser.add_argument("--timeout", type=positive_float, default=DEFAULT_TIMEOUT,
                        help=f"seconds of simulation before giving up (default {DEFAULT_TIMEOUT:.0f})")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the report")
    parser.add_argument("--out", metavar="DIR", type=writable_out_dir, help="write run-log.jsonl (every tick, for `therblig replay`), program.xml, tree.png, final_scene.png and result.json")
    parser.add_argument("--gui", action="store_true", help="show PyBullet's window (needs a display)")
    parser.add_argument("--quiet", action="store_true", help="do not print the tree")


def main(args: argparse.Namespace) -> int:
    from scenes.worlds.cube_stacking import ALL_COLOURS

    known = list(ALL_COLOURS)
    # Everything that can be wrong with the input is checked before the world is built.
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        raise ConfigurationError(f"--timeout must be a positive number of seconds, got {args.timeout}")
    cube_at = parse_cube_at(args.cube_at, known)
    if args.out is not None:
        check_out_dir(args.out, (RUN_LOG, *ARTEFACTS))
    if args.program:
        root, program = load_program(args.program, known)
        towers = program_towers(program)
        asked = task_from_arguments(args).towers if (args.order or args.task) else None
        if asked is not None and asked != towers:
            raise ProgramError(f"{args.program} builds {task_text(towers)}, not {task_text(asked)}")
        n_cubes = check_cubes_suffice(towers, args.cubes)
        pads = args.pads or any(t.place for t in towers)
    else:
        task = task_from_arguments(args, default_order="green,red,blue")
        towers, n_cubes, pads = task.towers, task.cubes, task.pads
        program = order_to_therbligs(list(towers[0].cubes)) if task.plain else task_to_therbligs(towers)
        root = compile_program(program, known_objects=known)
    unknown_cube_at = [c for c in cube_at if c not in known[:n_cubes]]
    if unknown_cube_at:
        raise ConfigurationError(f"--cube-at places the {unknown_cube_at[0]} cube, which is not on the table "
                                 f"(the cubes are {', '.join(known[:n_cubes])})")

    def announce(scene) -> None:
        if not args.json and not args.quiet:
            from planners.draw import ascii_tree

            print("program: " + ", ".join(str(t) for t in program))
            print(ascii_tree(root))

    scenario = CubeStacking(towers, root, seed=args.seed, timeout=args.timeout, gui=args.gui, cube_at=cube_at,
                            cubes=n_cubes, pads=pads)
    run = run_scenario(scenario, out=args.out, when_built=announce)
    result = run.result
    if run.artefacts:
        if scenario.drawing_backend not in (None, "graphviz"):
            from planners.draw import GRAPHVIZ_HINT

            print(f"note: {GRAPHVIZ_HINT}", file=sys.stderr)
        if not args.json:
            print("wrote " + ", ".join(run.artefacts), file=sys.stderr)

    if args.json:
        print(to_json(result.to_json()))
    else:
        verdict = "SUCCESS" if result.success else "FAILURE"
        several = len(towers) > 1
        asked_text = result.task if several or towers[0].place else ",".join(result.order)
        built = (" | ".join(",".join(c) or "nothing" for c in result.observed_order) if several
                 else ",".join(result.observed_order) or "nothing")
        print(f"{verdict}: asked {asked_text}, built {built}"
              + (f" (worst centre offset {result.max_alignment_error_m * 1000:.1f} mm)"
                 if np.isfinite(result.max_alignment_error_m) else ""))
        if result.failure_reason:
            print(f"why: {result.failure_reason}")
        print(f"sim time {result.sim_time_s:.1f} s, wall time {result.wall_time_s:.1f} s, "
              f"real-time factor {result.real_time_factor:.1f}, {result.ticks} ticks")
    return 0 if result.success else 1
