"""Programming by demonstration: a teacher stacks the cubes under the camera, the UR3 repeats it.

A simulated teacher's hand (size, skin tone, rotation and lighting drawn from the seed) stacks
the green, red and blue cubes in an order (bottom first) under the demonstration camera
(200 x 200, straight down, seed 004 §5.2).  The teacher is a new user: before demonstrating
they hold an open hand over the 15 workspace cells under each light (§3.1.2), and the shipped
skin GMM is extended with their skin from those frames (never from the demonstration's own).
From the demonstration's images the recogniser then segments the skin, calibrates the hand's
pose, classifies its shape with the CNN, post-processes the transitive frames, finds the
cubes by colour, and the spatial and temporal rules of §5.3 read the therbligs TE, G, TL, R
with their cubes.  The compiler inserts SH and SHP and builds the behaviour tree, which the
UR3 runs in the cube-stacking world of the same seed (its own cube layout: the robot finds the
cubes itself) through :mod:`scenes.runner`.  Success: the robot's stack, judged from the
physics, has the demonstrated order.

This module is the scenario as a library (:func:`demonstrate`); the command
``therblig demo cube-stacking`` is :mod:`therblig.commands.demo_cube_stacking`.  The recogniser is
the shipped one (gestures/hand_images/models/hand_images.npz, made by
``therblig models rebuild --only hand-images``), or another model file.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from common.files import atomic_output, write_json

DEFAULT_ORDER = "red,blue,green"
DEFAULT_SEED = 4
DEFAULT_TIMEOUT = 240.0  # s of simulation before the robot gives up


def recognise(demo, models: str | None = None):
    """Demonstration -> (program, reading, observations); raises DemonstrationError on refusal."""
    from gestures.hand_images.recogniser import MODEL_FILE, HandImageRecogniser
    from planners.demonstration import program_from_demonstration

    recogniser = HandImageRecogniser.load(models or MODEL_FILE)
    return program_from_demonstration(demo, recogniser)


def frame_labels(obs, reading=None) -> list[str]:
    shapes = obs.shape_names()
    states = reading.states if reading is not None else [None] * len(shapes)
    return [f"{s}" + (f" {st}" if st else "") for s, st in zip(shapes, states)]


def write_frames(demo, labels: list[str], out: Path) -> list[str]:
    """An animated GIF and a contact sheet of the demonstration, each frame with its label (atomically)."""
    from PIL import Image, ImageDraw

    tiles = []
    for rgb, text, t in zip(demo.frames, labels, demo.timestamps):
        img = Image.fromarray(rgb)
        draw = ImageDraw.Draw(img)
        draw.rectangle([0, 0, img.width, 13], fill=(0, 0, 0))
        draw.text((2, 1), f"{t:5.2f}s {text}", fill=(255, 255, 0))
        tiles.append(img)
    gif = out / "demonstration.gif"
    with atomic_output(gif, suffix=".gif") as tmp:
        tiles[0].save(tmp, format="GIF", save_all=True, append_images=tiles[1::2][1:],
                      duration=int(2000 / 15), loop=0)
    step = max(1, len(tiles) // 40)
    chosen = tiles[::step]
    cols = 8
    rows = (len(chosen) + cols - 1) // cols
    w, h = chosen[0].size
    sheet = Image.new("RGB", (cols * w, rows * h), (40, 40, 40))
    for i, tile in enumerate(chosen):
        sheet.paste(tile, ((i % cols) * w, (i // cols) * h))
    with atomic_output(out / "contact_sheet.png", suffix=".png") as tmp:
        sheet.quantize(128).save(tmp, format="PNG", optimize=True)
    return [str(gif), str(out / "contact_sheet.png")]


@dataclass
class Demonstration:
    """What :func:`demonstrate` did: the result (a JSON-ready dict) and the robot's run, if any."""

    result: dict
    run: object | None = None          # scenes.runner.Run of the robot's attempt (None when refused)
    artefacts: list[str] = field(default_factory=list)
    robot: str | None = None           # the robot that repeated it, by its label (None when refused)

    @property
    def refused(self) -> bool:
        return self.run is None


def demonstrate(order: Sequence[str], seed: int = DEFAULT_SEED, *, models: str | None = None,
                timeout: float = DEFAULT_TIMEOUT, out: str | Path | None = None,
                progress: Callable[[str], None] | None = None, towers=None, moves=None,
                cubes: int | None = None, pads: bool = False) -> Demonstration:
    """Render a teacher stacking ``order``, recognise the program, let the UR3 run it and judge its stack.

    ``order`` must be valid colours (see :func:`scenes.scenarios.cube_stacking.parse_order`).
    Instead of ``order``: ``towers`` (:class:`planners.therbligs.Tower`, built one after the other)
    or ``moves`` (``(cube, target)`` placements in the teacher's order, e.g. two towers built
    alternately; a target may be ``pad:X``).  ``cubes``: how many cubes lie on the desk and the
    robot's table (default: three, or as many as the task needs); ``pads``: mark the pads (on by
    itself when the task names one).  With several towers or pads, ``demonstrated_order`` and
    ``observed_order`` hold one list per tower.
    ``progress(message)`` hears what happens while it happens.  A demonstration the planner
    refuses gives ``success=False`` with the reasons under ``refused`` and no robot run.  With
    ``out`` the demonstration (NPZ, GIF, labelled contact sheet), the final scene, the program,
    its picture and ``result.json`` are written there, atomically.
    """
    from gestures.hand_images.demo_file import save_demonstration
    from planners.compile import compile as compile_program
    from planners.demonstration import DemonstrationError
    from planners.therbligs import (Tower, placements_to_therbligs, stack_order_from_therbligs,
                                    towers_from_therbligs)
    from scenes.hand.demonstrator import render_demonstration
    from scenes.runner import run_scenario
    from scenes.scenarios.cube_stacking import CubeStacking, cubes_needed, task_text
    from scenes.worlds.cube_stacking import ALL_COLOURS

    say = progress or (lambda message: None)
    if moves is not None:
        moves = [(str(c), str(t)) for c, t in moves]
        towers = towers_from_therbligs(placements_to_therbligs(moves))
    elif towers is not None:
        towers = list(towers)
        moves = [m for t in towers for m in t.moves()]
    else:
        towers = [Tower(tuple(order))]
    plain = len(towers) == 1 and towers[0].place is None and moves is None
    order = list(towers[0].cubes) if len(towers) == 1 else [list(t.cubes) for t in towers]
    n_cubes = cubes if cubes is not None else cubes_needed(towers, list(ALL_COLOURS))
    pads = bool(pads or any(t.place for t in towers))
    colours = dict(list(ALL_COLOURS.items())[:n_cubes])
    out = Path(out) if out is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    demo = render_demonstration(None if moves is not None else order, seed=seed, colours=colours,
                                moves=moves, pads=pads)
    shown = ",".join(order) if plain else task_text(towers)
    say(f"demonstration: {len(demo)} frames ({demo.timestamps[-1]:.1f} s) of a teacher stacking "
        f"{shown} (hand x{demo.metadata['generator']['subject']['scale']:.2f}, lights "
        f"{'->'.join(x[1] for x in demo.metadata['generator']['light_schedule'])})")
    result: dict = dict(demonstrated_order=order, seed=seed, frames=len(demo), task=task_text(towers))
    artefacts: list[str] = []
    if out is not None:
        save_demonstration(out / "demonstration.npz", demo)
        artefacts.append(str(out / "demonstration.npz"))
    reading = obs = None
    try:
        program, reading, obs = recognise(demo, models)
    except DemonstrationError as exc:
        result.update(success=False, refused=exc.problems, recognised_therbligs=[], observed_order=[])
        if obs is None:
            program = None
    t_rec = time.perf_counter() - t0
    if reading is not None:
        truth = demo.metadata["truth"]["shapes"]
        names = obs.shape_names()
        recognised = towers_from_therbligs(program)
        one = len(recognised) == 1 and recognised[0].place is None
        result.update(recognised_therbligs=[str(t) for t in program],
                      recognised_order=(stack_order_from_therbligs(program) if one and plain else
                                        [list(t.cubes) for t in recognised] if len(recognised) != 1
                                        else list(recognised[0].cubes)),
                      recognised_task=task_text(recognised),
                      frame_shape_accuracy=round(float(np.mean([a == b for a, b in zip(names, truth)])), 3),
                      undetermined_frames=int(sum(n == "undetermined" for n in names)))
        say("recognised: " + ", ".join(result["recognised_therbligs"]))
    if out is not None:
        from gestures.hand_images.recogniser import MODEL_FILE, HandImageRecogniser

        if obs is None:   # refused: still label the frames for the report
            obs = HandImageRecogniser.load(models or MODEL_FILE).observe(demo)
        artefacts += write_frames(demo, frame_labels(obs, reading), out)
    if reading is None:
        return Demonstration(result=result, artefacts=artefacts)

    root = compile_program(program, known_objects=list(ALL_COLOURS))
    scenario = CubeStacking(result["recognised_order"] if one and plain else recognised, root, seed=seed,
                            timeout=timeout, artefacts=("final_scene.png", "program.xml", "tree.png"),
                            cubes=n_cubes, pads=pads)
    robots: list[str] = []
    run = run_scenario(scenario, out=out, when_built=lambda scene: robots.append(scene.robot.label))
    robot = run.result
    same = list(robot.observed_order) == order
    result.update(observed_order=list(robot.observed_order), success=same if plain else (same and robot.success),
                  robot=robot.to_json(), recognition_s=round(t_rec, 2), wall_time_s=round(time.perf_counter() - t0, 2))
    if out is not None:
        artefacts += run.artefacts + [str(out / "result.json")]
        result["artefacts"] = artefacts
        write_json(out / "result.json", result)
    return Demonstration(result=result, run=run, artefacts=artefacts, robot=robots[0])
