"""A demonstration file with wrongly typed or absurd values is refused at load, in one line (defects 7, 12)."""

from __future__ import annotations

import numpy as np
import pytest

from gestures.hand_images.demo_file import DEMO_VERSION
from gestures.hand_images.files import atomic_save_npz, encode_json
from therblig.cli import main


def meta(**camera_and_colours):
    m = dict(format="therblig-demonstration", version=DEMO_VERSION,
             camera=dict(intrinsics=dict(width=24, height=20, fx=30, fy=30, cx=11.5, cy=9.5),
                         world_from_camera=np.eye(4).tolist(), metres_per_pixel=0.003),
             colours={"red": [0.8, 0.1, 0.1], "blue": [0.1, 0.2, 0.8]})
    m["camera"].update(camera_and_colours.pop("camera", {}))
    m.update(camera_and_colours)
    return m


def write(path, timestamps=None, metadata=None, metadata_bytes=None):
    frames = np.zeros((5, 20, 24, 3), np.uint8)
    times = np.arange(5) / 15.0 if timestamps is None else timestamps
    blob = np.frombuffer(metadata_bytes, np.uint8) if metadata_bytes is not None else encode_json(metadata or meta())
    atomic_save_npz(path, {"frames": frames, "timestamps": times, "metadata_json": blob})
    return str(path)


def refused(capsys, path) -> str:
    code = main(["program", "--from-demo", path])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("therblig: error:"), err
    return lines[0]


@pytest.mark.parametrize("case, expected", [
    ("string_timestamps", "timestamps must be real numbers"),
    ("string_colours", "colour of 'red' must be three numbers in [0, 1]"),
    ("bool_colours", "colour of 'red' must be three numbers in [0, 1]"),
    ("colour_out_of_range", "colour of 'red' must be three numbers in [0, 1]"),
    ("string_scale", "metres_per_pixel must be a number"),
    ("huge_scale", "metres_per_pixel must lie in"),
    ("deep_metadata", "nested too deeply"),
])
def test_bad_values_are_one_clear_line_without_warnings(capsys, tmp_path, case, expected):
    path = tmp_path / f"{case}.npz"
    if case == "string_timestamps":
        write(path, timestamps=np.array(["0", "0.1", "0.2", "0.3", "0.4"]))
    elif case == "string_colours":
        write(path, metadata=meta(colours={"red": ["a", "b", "c"], "blue": [0.1, 0.2, 0.8]}))
    elif case == "bool_colours":
        write(path, metadata=meta(colours={"red": [True, False, False], "blue": [0.1, 0.2, 0.8]}))
    elif case == "colour_out_of_range":
        write(path, metadata=meta(colours={"red": [255, 0, 0], "blue": [0.1, 0.2, 0.8]}))
    elif case == "string_scale":
        write(path, metadata=meta(camera=dict(metres_per_pixel="0.003")))
    elif case == "huge_scale":
        write(path, metadata=meta(camera=dict(metres_per_pixel=1e308)))
    else:
        write(path, metadata_bytes=b'{"truth": ' + b"[" * 100_000 + b"]" * 100_000 + b"}")
    assert expected in refused(capsys, str(path))
