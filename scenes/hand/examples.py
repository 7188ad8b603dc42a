"""Render the example sheet of the seven hand shapes: ``python -m scenes.hand.examples [PNG]``.

Rows: three subjects (small light-skinned, nominal, large dark-skinned hand) under light on,
then the same under light off; columns: the seven shapes in class order, neutral yaw, with the
calibrated 28 x 28 crop the CNN sees underneath each image (when a skin model is given).
"""

from __future__ import annotations

import sys

import numpy as np

from common.files import atomic_output
from gestures.hand_images.classes import HAND_SHAPES
from scenes.hand import difficulty as D
from scenes.hand.dataset import CARRIES_CUBE, HandImageRenderer, Subject
from scenes.hand.desk import CUBE_SIZE, Desk

EXAMPLE_SUBJECTS = (Subject("small", 0.78, D.SKIN_TONES[0]), Subject("nominal", 1.0, D.SKIN_TONES[2]),
                    Subject("large", 1.22, D.SKIN_TONES[4]))


def example_sheet(path: str, seed: int = 0) -> str:
    from PIL import Image

    rng = np.random.default_rng(seed)
    rows = []
    with Desk() as desk:
        for light in ("on", "off"):
            for subject in EXAMPLE_SUBJECTS:
                r = HandImageRenderer(subject, desk)
                tiles = []
                for shape in HAND_SHAPES:
                    from scenes.hand.shapes import shape_angles

                    xy = np.array(desk.camera.centre) + [0.0, -0.04]
                    r.pose_hand(shape_angles(shape), xy, 0.09 + CUBE_SIZE * (shape in CARRIES_CUBE), 0.0)
                    if shape in CARRIES_CUBE:
                        desk.set_cube("red", r.hand.grasp_point())
                    rgb, _ = r.render(light, rng)
                    desk.set_cube("red", r._rest["red"])
                    tiles.append(rgb[45:165, 40:160])
                rows.append(np.concatenate(tiles, axis=1))
                r.close()
    with atomic_output(path, suffix=".png") as tmp:
        Image.fromarray(np.concatenate(rows, axis=0)).quantize(96).save(tmp, format="PNG", optimize=True)
    return path


if __name__ == "__main__":  # pragma: no cover
    print(example_sheet(sys.argv[1] if len(sys.argv) > 1 else "hand_shapes.png"))
