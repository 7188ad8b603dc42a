"""End to end with the shipped recogniser: rendered demonstration -> therblig program (-> UR3)."""

import numpy as np
import pytest

from gestures.errors import ModelFileError
from gestures.hand_images.demo_file import load_demonstration, save_demonstration
from gestures.hand_images.recogniser import MODEL_FILE, HandImageRecogniser
from planners.demonstration import DemonstrationError, DemonstrationPlanner, program_from_demonstration
from planners.therbligs import order_to_therbligs
from therblig.cli import main as cli
from scenes.hand.demonstrator import render_demonstration


@pytest.fixture(scope="module")
def recogniser():
    return HandImageRecogniser.load(MODEL_FILE)


@pytest.fixture(scope="module")
def demo():
    return render_demonstration(["red", "blue", "green"], seed=4)


def test_the_shipped_recogniser_reads_a_demonstration_as_the_stacking_program(recogniser, demo):
    program, reading, obs = program_from_demonstration(demo, recogniser)
    assert program == order_to_therbligs(["red", "blue", "green"])
    assert reading.observed_order == ["red", "blue", "green"]
    truth = demo.metadata["truth"]["shapes"]
    agree = np.mean([a == b for a, b in zip(obs.shape_names(), truth)])
    assert agree > 0.7   # most frames carry the shape the teacher made


def test_frames_hidden_from_the_recogniser_make_the_demonstration_refused(recogniser, demo):
    # blank out the middle of the first pick: the hand and the cube vanish for a stretch
    obs = recogniser.observe(demo)
    truth = [k for k, *_ in demo.metadata["truth"]["therbligs"]]
    first_g = truth.index("G")
    first_r = truth.index("R")
    obs.shapes[first_g - 3:first_r + 2] = -1
    with pytest.raises(DemonstrationError) as err:
        DemonstrationPlanner().read(obs)
    assert any("frames" in p for p in err.value.problems)


# The program command's end-to-end read of a saved demonstration (the JSON and the XML) is
# tests/test_layering.py's probe: one reading, in a fresh interpreter, pins both.


def test_program_command_refuses_a_truncated_file_in_one_line(tmp_path, demo, capsys):
    path = tmp_path / "demo.npz"
    save_demonstration(path, demo)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    assert cli(["program", "--from-demo", str(path)]) == 2
    err = capsys.readouterr().err
    assert "truncated or corrupt" in err and err.count("\n") == 1


def test_a_missing_model_manifest_says_how_to_make_one(tmp_path):
    with pytest.raises(ModelFileError, match="therblig models rebuild"):
        HandImageRecogniser.load(tmp_path / "none.npz")


def test_a_model_file_with_a_bad_or_missing_setting_is_refused_by_name(tmp_path):
    from gestures.persistence import load_model, save_model

    shipped = load_model(MODEL_FILE, "hand-images", (1,))
    for name, change, message in (("weight", dict(teacher_weight=2.0), "teacher_weight"),
                                  ("weight_text", dict(teacher_weight="half"), "teacher_weight"),
                                  ("crop", dict(crop_m="wide"), "wrong type"),
                                  ("missing", dict(floor=None), "missing entry 'floor'")):
        f = load_model(MODEL_FILE, "hand-images", (1,))
        f.meta["settings"] = {k: v for k, v in dict(shipped.meta["settings"], **change).items() if v is not None}
        path = save_model(tmp_path / f"{name}.npz", f)
        with pytest.raises(ModelFileError, match=message):
            HandImageRecogniser.load(path)


def test_frames_without_a_hand_or_with_two_hands_are_undetermined_with_the_reason(recogniser, demo):
    from gestures.hand_images.demo_file import Demonstration

    frame = demo.frames[0]
    empty = np.full_like(frame, 200)
    mask = recogniser.skin.predict_mask(frame)
    v, u = np.nonzero(mask)
    box = frame[v.min():v.max() + 1, u.min():u.max() + 1]
    if 2 * box.shape[1] + 30 > frame.shape[1]:
        box = box[::2, ::2]                                  # two half-size hands still fit
    h, w = box.shape[:2]
    two = np.empty_like(frame)
    two[:] = np.median(frame[~mask], axis=0).astype(np.uint8)  # the desk, no hand
    two[10:10 + h, 10:10 + w] = box
    two[10:10 + h, -10 - w:-10] = box
    frames = np.stack([frame, empty, two])
    obs = recogniser.observe(Demonstration(frames, np.arange(3) / 15.0, demo.metadata))
    assert obs.shapes[0] >= 0
    assert list(obs.shapes[1:]) == [-1, -1]
    assert "no skin" in obs.no_hand_reason[1] or "not a hand" in obs.no_hand_reason[1]
    assert "two hand-sized skin blobs" in obs.no_hand_reason[2]


def test_a_large_hand_whose_palm_hides_a_second_cube_is_read_as_the_cube_it_pinched(recogniser):
    """Development stream 6 no. 13 (``run_demos(..., seed=6)``; hand x1.21): while the fingers
    pinch green, the palm and wrist hide blue 11 cm behind them, and every grasp frame's
    situation names blue.  The reader chose blue among the cubes so named and refused the
    demonstration ("blue released on the desk"); the grasped cube is the one of the cubes the
    hand touched that the carry moved."""
    demo = render_demonstration(["red", "green", "blue"], seed=1045699617)
    assert demo.metadata["generator"]["subject"]["scale"] > 1.2
    program, reading, obs = program_from_demonstration(demo, recogniser)
    assert program == order_to_therbligs(["red", "green", "blue"])
