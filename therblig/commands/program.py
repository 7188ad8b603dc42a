"""Turn a saved demonstration into a program, without running it.

Reads a demonstration file (format: gestures/hand_images/demo_file.py), recognises the hand
and the cubes in its frames, reads the therbligs with the spatial and temporal rules and
prints the program; with --xml it also writes the compiled behaviour tree (BehaviorTree.CPP
v4 XML, runnable with `therblig run cube-stacking --program FILE`).  A demonstration that does
not add up is refused with the frames and the reason.

examples:
  therblig program --from-demo artefacts/demo/demonstration.npz
  therblig program --from-demo demo.npz --xml program.xml --json
"""

from __future__ import annotations

import argparse

from common.checks import OutputError, check_out_dir, existing_file, nonempty
from common.files import to_json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--from-demo", required=True, metavar="FILE", type=existing_file, help="the demonstration file (.npz)")
    parser.add_argument("--xml", metavar="OUT", type=nonempty, help="write the compiled program as BehaviorTree.CPP v4 XML")
    parser.add_argument("--models", metavar="FILE", type=existing_file, help="hand-image model file (default: the shipped models)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def main(args: argparse.Namespace) -> int:
    # No import of scenes here: reading a program needs the recogniser and the planner, not PyBullet.
    from gestures.hand_images.demo_file import load_demonstration
    from gestures.hand_images.recogniser import MODEL_FILE, HandImageRecogniser
    from planners.compile import compile as compile_program
    from planners.demonstration import DemonstrationError, program_from_demonstration
    from planners.therbligs import stack_order_from_therbligs, towers_from_therbligs

    if args.xml:
        from pathlib import Path

        xml = Path(args.xml)
        if xml.is_dir():
            raise OutputError(f"--xml {xml} is a folder")
        check_out_dir(xml.parent)
    demo = load_demonstration(args.from_demo)
    try:
        program, reading, _ = program_from_demonstration(demo, HandImageRecogniser.load(args.models or MODEL_FILE))
    except DemonstrationError as exc:
        if args.json:
            print(to_json(dict(success=False, refused=exc.problems)))
        else:
            print("REFUSED: the demonstration does not make a program:")
            for problem in exc.problems:
                print(f"  - {problem}")
        return 1
    towers = towers_from_therbligs(program)
    if len(towers) == 1 and towers[0].place is None:
        order = stack_order_from_therbligs(program)
    else:
        order = [list(t.cubes) for t in towers] if len(towers) > 1 else list(towers[0].cubes)
    result = dict(success=True, recognised_therbligs=[str(t) for t in program], demonstrated_order=order,
                  towers=[str(t) for t in towers])
    if args.xml:
        from planners.xml_io import save_xml

        result["xml"] = str(save_xml(compile_program(program), args.xml))
    if args.json:
        print(to_json(result))
    else:
        print("program: " + ", ".join(result["recognised_therbligs"]))
        print(("stack (bottom first): " if len(towers) == 1 else "towers (bottom first): ")
              + " | ".join(result["towers"]))
        if args.xml:
            print(f"wrote {result['xml']}")
    return 0
