"""Programming by demonstration: a teacher stacks the cubes under the camera, the UR3 repeats it.

A simulated teacher's hand (size, skin tone, rotation and lighting drawn from --seed) stacks
the green, red and blue cubes in --order (bottom first) under the demonstration camera
(200 x 200, straight down, seed 004 §5.2).  The teacher is a new user: before demonstrating
they hold an open hand over the 15 workspace cells under each light (§3.1.2), and the shipped
skin GMM is extended with their skin from those frames (never from the demonstration's own).
From the demonstration's images the recogniser then segments the skin, calibrates the hand's
pose, classifies its shape with the CNN, post-processes the transitive frames, finds the
cubes by colour, and the spatial and temporal rules of §5.3 read the therbligs TE, G, TL, R
with their cubes.  The compiler inserts SH and SHP and builds
the behaviour tree, which the UR3 runs in the cube-stacking world of the same seed (its own
cube layout: the robot finds the cubes itself).  Success: the robot's stack, judged from the
physics, has the demonstrated order.

The recogniser is the shipped one (gestures/hand_images/models/hand_images.npz, made by
`therblig models rebuild --only hand-images`); --models selects another model file.

--task demonstrates several towers (separated by '|', each bottom first, a tower may start on
a pad: "red,blue | pad:A,green"), built one after the other; --cubes N puts N cubes (up to six:
green, red, blue, yellow, purple, cyan) on the desk and the robot's table; --pads marks the pads.

examples:
  therblig demo cube-stacking --order red,blue,green --seed 4
  therblig demo cube-stacking --task "red,blue | yellow,purple" --seed 2
  therblig demo cube-stacking --task "pad:A,green,red" --seed 3 --json
  therblig demo cube-stacking --order blue,green,red --seed 7 --json
  therblig demo cube-stacking --order green,red,blue --out artefacts/demo
      (demonstration.npz, demonstration.gif, contact_sheet.png, program.xml, tree.png, result.json)
  therblig program --from-demo artefacts/demo/demonstration.npz --xml program.xml

exit status: 0 when the robot's stack has the demonstrated order, 1 when the demonstration was
refused or the robot failed, 2 on bad input.
"""

from __future__ import annotations

import argparse
import sys

from common.checks import (check_out_dir, existing_file, nonnegative_int, positive_float,
                           writable_out_dir)
from common.files import to_json
from scenes.runner import RUN_LOG
from scenes.scenarios.cube_stacking import task_text
from scenes.scenarios.demo_cube_stacking import DEFAULT_ORDER, DEFAULT_SEED, DEFAULT_TIMEOUT, demonstrate
from skills.errors import ConfigurationError
from therblig.commands.cube_task import add_task_arguments, task_from_arguments

#: every file --out may receive (a folder in the way of one is refused before anything runs)
OUT_FILES = ("demonstration.npz", "demonstration.gif", "contact_sheet.png", "program.xml", "tree.png",
             "final_scene.png", RUN_LOG, "result.json")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_task_arguments(parser, where="the desk and the table", order_default=DEFAULT_ORDER, builder="the teacher")
    parser.add_argument("--seed", type=nonnegative_int, default=DEFAULT_SEED,
                        help=f"seed of the teacher, the lighting and both cube layouts (default {DEFAULT_SEED})")
    parser.add_argument("--models", metavar="FILE", type=existing_file, help="hand-image model file (default: the shipped models/hand_images.npz)")
    parser.add_argument("--timeout", type=positive_float, default=DEFAULT_TIMEOUT,
                        help=f"seconds of simulation before the robot gives up (default {DEFAULT_TIMEOUT:.0f})")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the report")
    parser.add_argument("--out", metavar="DIR", type=writable_out_dir, help="write the demonstration (NPZ, GIF, contact sheet with the "
                        "recognised label of every frame), program.xml, tree.png and result.json")


def main(args: argparse.Namespace) -> int:
    if args.timeout <= 0:
        raise ConfigurationError(f"--timeout must be positive, got {args.timeout}")
    if args.seed < 0:
        raise ConfigurationError(f"--seed must be 0 or more, got {args.seed}")
    if args.out is not None:
        check_out_dir(args.out, OUT_FILES)
    # the whole task is checked (the robot's reach included) before minutes of rendering
    task = task_from_arguments(args, default_order=DEFAULT_ORDER, reach=True)
    towers, plain = task.towers, task.plain
    if args.models is not None:
        # a bad model file is refused now, not after minutes of rendering
        from gestures.hand_images.recogniser import HandImageRecogniser

        HandImageRecogniser.load(args.models)
    say = None if args.json else (lambda message: print(message, flush=True))
    if plain:
        done = demonstrate(list(towers[0].cubes), args.seed, models=args.models, timeout=args.timeout, out=args.out,
                           progress=say, cubes=task.cubes, pads=task.pads)
    else:
        done = demonstrate(None, args.seed, models=args.models, timeout=args.timeout, out=args.out, progress=say,
                           towers=towers, cubes=task.cubes, pads=task.pads)
    result = done.result
    if args.json:
        print(to_json(result))
    elif done.refused:
        print("REFUSED: the demonstration does not make a program:")
        for problem in result["refused"]:
            print(f"  - {problem}")
    else:
        robot = done.run.result
        verdict = "SUCCESS" if result["success"] else "FAILURE"
        if plain:
            print(f"{verdict}: demonstrated {','.join(towers[0].cubes)}, the {done.robot} built "
                  f"{','.join(robot.observed_order) or 'nothing'}")
        else:
            built = robot.observed_order if len(towers) > 1 else [robot.observed_order]
            print(f"{verdict}: demonstrated {task_text(towers)}, the {done.robot} built "
                  f"{' | '.join(','.join(c) or 'nothing' for c in built)}")
        if robot.failure_reason:
            print(f"why: {robot.failure_reason}")
        if done.artefacts:
            print("wrote " + ", ".join(done.artefacts), file=sys.stderr)
    return 0 if result["success"] else 1
