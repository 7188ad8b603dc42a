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
import math
import sys

import numpy as np

from common.checks import check_out_dir, existing_file, nonempty, nonnegative_int, positive_float, writable_out_dir
from common.files import to_json
from planners.compile import compile as compile_program
from planners.therbligs import ProgramError, order_to_therbligs, stack_order_from_therbligs
from scenes.runner import run_scenario
from scenes.runner import RUN_LOG
from scenes.scenarios.cube_stacking import ARTEFACTS, DEFAULT_TIMEOUT, CubeStacking, load_program, parse_cube_at, parse_order
from skills.errors import ConfigurationError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--order", type=nonempty, help="bottom-to-top colours, comma separated, e.g. green,red,blue "
                        "(default: the program's own order with --program, else green,red,blue)")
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
    from scenes.worlds.cube_stacking import COLOURS

    known = list(COLOURS)
    # Everything that can be wrong with the input is checked before the world is built.
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        raise ConfigurationError(f"--timeout must be a positive number of seconds, got {args.timeout}")
    cube_at = parse_cube_at(args.cube_at, known)
    if args.out is not None:
        check_out_dir(args.out, (RUN_LOG, *ARTEFACTS))
    if args.program:
        root, program = load_program(args.program, known)
        order = stack_order_from_therbligs(program)
        if args.order and parse_order(args.order, known) != order:
            raise ProgramError(f"{args.program} stacks {','.join(order)}, not the --order {args.order}")
    else:
        order = parse_order(args.order or "green,red,blue", known)
        program = order_to_therbligs(order)
        root = compile_program(program, known_objects=known)

    def announce(scene) -> None:
        if not args.json and not args.quiet:
            from planners.draw import ascii_tree

            print("program: " + ", ".join(str(t) for t in program))
            print(ascii_tree(root))

    scenario = CubeStacking(order, root, seed=args.seed, timeout=args.timeout, gui=args.gui, cube_at=cube_at)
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
        print(f"{verdict}: asked {','.join(result.order)}, built {','.join(result.observed_order) or 'nothing'}"
              + (f" (worst centre offset {result.max_alignment_error_m * 1000:.1f} mm)"
                 if np.isfinite(result.max_alignment_error_m) else ""))
        if result.failure_reason:
            print(f"why: {result.failure_reason}")
        print(f"sim time {result.sim_time_s:.1f} s, wall time {result.wall_time_s:.1f} s, "
              f"real-time factor {result.real_time_factor:.1f}, {result.ticks} ticks")
    return 0 if result.success else 1
