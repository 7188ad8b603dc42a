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

The recogniser is the shipped one (gestures/hand_images/models/, trained by
`therblig bench hand-images --save-models ...`); --models selects another manifest.

examples:
  therblig demo cube-stacking --order red,blue,green --seed 4
  therblig demo cube-stacking --order blue,green,red --seed 7 --json
  therblig demo cube-stacking --order green,red,blue --out artefacts/demo
      (demonstration.npz, demonstration.gif, contact_sheet.png, program.xml, tree.png, result.json)
  therblig program --from-demo artefacts/demo/demonstration.npz --xml program.xml

exit status: 0 when the robot's stack has the demonstrated order, 1 when the demonstration was
refused or the robot failed, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

DEFAULT_ORDER = "red,blue,green"
DEFAULT_SEED = 4


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--order", default=DEFAULT_ORDER,
                        help=f"the stack the teacher builds, bottom first, comma separated (default {DEFAULT_ORDER})")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED,
                        help=f"seed of the teacher, the lighting and both cube layouts (default {DEFAULT_SEED})")
    parser.add_argument("--models", metavar="MANIFEST", help="recogniser manifest (default: the shipped models)")
    parser.add_argument("--timeout", type=float, default=240.0,
                        help="seconds of simulation before the robot gives up (default 240)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the report")
    parser.add_argument("--out", metavar="DIR", help="write the demonstration (NPZ, GIF, contact sheet with the "
                        "recognised label of every frame), program.xml, tree.png and result.json")


def recognise(demo, models: str | None = None):
    """Demonstration -> (program, reading, observations); raises DemonstrationError on refusal."""
    from gestures.hand_images.recogniser import MANIFEST, HandImageRecogniser
    from planners.demonstration import program_from_demonstration

    recogniser = HandImageRecogniser.load(models or MANIFEST)
    return program_from_demonstration(demo, recogniser)


def frame_labels(obs, reading=None) -> list[str]:
    shapes = obs.shape_names()
    states = reading.states if reading is not None else [None] * len(shapes)
    return [f"{s}" + (f" {st}" if st else "") for s, st in zip(shapes, states)]


def write_frames(demo, labels: list[str], out: Path) -> list[str]:
    """An animated GIF and a contact sheet of the demonstration, each frame with its label."""
    from PIL import Image, ImageDraw

    tiles = []
    for rgb, text, t in zip(demo.frames, labels, demo.timestamps):
        img = Image.fromarray(rgb)
        draw = ImageDraw.Draw(img)
        draw.rectangle([0, 0, img.width, 13], fill=(0, 0, 0))
        draw.text((2, 1), f"{t:5.2f}s {text}", fill=(255, 255, 0))
        tiles.append(img)
    gif = out / "demonstration.gif"
    tiles[0].save(gif, save_all=True, append_images=tiles[1::2][1:], duration=int(2000 / 15), loop=0)
    step = max(1, len(tiles) // 40)
    chosen = tiles[::step]
    cols = 8
    rows = (len(chosen) + cols - 1) // cols
    w, h = chosen[0].size
    sheet = Image.new("RGB", (cols * w, rows * h), (40, 40, 40))
    for i, tile in enumerate(chosen):
        sheet.paste(tile, ((i % cols) * w, (i // cols) * h))
    sheet.quantize(128).save(out / "contact_sheet.png", optimize=True)
    return [str(gif), str(out / "contact_sheet.png")]


def main(args: argparse.Namespace) -> int:
    from gestures.hand_images.demo_file import save_demonstration
    from planners.compile import compile as compile_program
    from planners.demonstration import DemonstrationError
    from scenes.hand.demonstrator import render_demonstration
    from scenes.scenarios.cube_stacking import parse_order, run_program
    from scenes.worlds.cube_stacking import COLOURS, CubeStackingWorld
    from skills.errors import ConfigurationError

    known = list(COLOURS)
    order = parse_order(args.order, known)
    if args.timeout <= 0:
        raise ConfigurationError(f"--timeout must be positive, got {args.timeout}")
    if args.seed < 0:
        raise ConfigurationError(f"--seed must be 0 or more, got {args.seed}")
    out = Path(args.out) if args.out else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    say = (lambda m: None) if args.json else (lambda m: print(m, flush=True))

    t0 = time.perf_counter()
    demo = render_demonstration(order, seed=args.seed, colours=dict(COLOURS))
    say(f"demonstration: {len(demo)} frames ({demo.timestamps[-1]:.1f} s) of a teacher stacking "
        f"{','.join(order)} (hand x{demo.metadata['generator']['subject']['scale']:.2f}, lights "
        f"{'->'.join(x[1] for x in demo.metadata['generator']['light_schedule'])})")
    result: dict = dict(demonstrated_order=order, seed=args.seed, frames=len(demo))
    artefacts: list[str] = []
    if out is not None:
        save_demonstration(out / "demonstration.npz", demo)
        artefacts.append(str(out / "demonstration.npz"))
    reading = obs = None
    try:
        program, reading, obs = recognise(demo, args.models)
    except DemonstrationError as exc:
        result.update(success=False, refused=exc.problems, recognised_therbligs=[], observed_order=[])
        if obs is None:
            program = None
    t_rec = time.perf_counter() - t0
    if reading is not None:
        truth = demo.metadata["truth"]["shapes"]
        names = obs.shape_names()
        result.update(recognised_therbligs=[str(t) for t in program],
                      recognised_order=reading.observed_order,
                      frame_shape_accuracy=round(float(np.mean([a == b for a, b in zip(names, truth)])), 3),
                      undetermined_frames=int(sum(n == "undetermined" for n in names)))
        say("recognised: " + ", ".join(result["recognised_therbligs"]))
    if out is not None:
        from gestures.hand_images.recogniser import MANIFEST, HandImageRecogniser

        if obs is None:   # refused: still label the frames for the report
            obs = HandImageRecogniser.load(args.models or MANIFEST).observe(demo)
        artefacts += write_frames(demo, frame_labels(obs, reading), out)

    if reading is None:
        if args.json:
            print(json.dumps(result))
        else:
            print("REFUSED: the demonstration does not make a program:")
            for problem in result["refused"]:
                print(f"  - {problem}")
        return 1

    root = compile_program(program, known_objects=known)
    with CubeStackingWorld(args.seed) as scene:
        run = run_program(scene, root, result["recognised_order"], timeout=args.timeout)
        robot = scene.robot.label
        if out is not None:
            scene.snapshot_png(str(out / "final_scene.png"))
            artefacts.append(str(out / "final_scene.png"))
    result.update(observed_order=list(run.observed_order), success=list(run.observed_order) == order,
                  robot=run.to_json(), recognition_s=round(t_rec, 2), wall_time_s=round(time.perf_counter() - t0, 2))
    if out is not None:
        from planners.draw import draw_tree
        from planners.xml_io import save_xml

        save_xml(root, out / "program.xml")
        backend = draw_tree(root, out / "tree.png")
        artefacts += [str(out / "program.xml"), f"{out / 'tree.png'} ({backend})", str(out / "result.json")]
        result["artefacts"] = artefacts
        (out / "result.json").write_text(json.dumps(result, indent=2) + "\n")
    if args.json:
        print(json.dumps(result))
    else:
        verdict = "SUCCESS" if result["success"] else "FAILURE"
        print(f"{verdict}: demonstrated {','.join(order)}, the {robot} built {','.join(run.observed_order) or 'nothing'}")
        if run.failure_reason:
            print(f"why: {run.failure_reason}")
        if artefacts:
            print("wrote " + ", ".join(artefacts), file=sys.stderr)
    return 0 if result["success"] else 1
