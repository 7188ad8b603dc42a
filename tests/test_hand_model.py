"""The simulated hand, the desk camera and the scripted demonstrator (scenes/hand)."""

import numpy as np
import pybullet as p
import pytest

from gestures.hand_images.classes import HAND_SHAPES
from gestures.hand_images.demo_file import load_demonstration, save_demonstration
from scenes.hand import difficulty as D
from scenes.hand.dataset import HandImageRenderer, make_subjects
from scenes.hand.demonstrator import Demonstrator
from scenes.hand.desk import CUBE_SIZE, Desk
from scenes.hand.hand_model import FINGERS, HandAppearance, HandModel
from scenes.hand.shapes import as_joint_dict, shape_angles


@pytest.fixture
def desk():
    with Desk() as d:
        yield d


def palm_to_tip(hand, finger="middle"):
    hand.set_pose((0, 0, 0.5), (0, 0, 0, 1))
    return np.linalg.norm(hand.fingertip(finger) - np.array([0, 0, 0.5]))


def test_the_hand_has_a_palm_wrist_cuff_and_five_fingers_of_four_joints(desk):
    hand = HandModel(desk.client)
    assert hand.n_joints == 2 + len(FINGERS) * 4
    assert p.getNumJoints(hand.body, physicsClientId=desk.client) == hand.n_joints


def test_hand_size_scales_the_fingers(desk):
    small = HandModel(desk.client, HandAppearance(scale=0.75))
    large = HandModel(desk.client, HandAppearance(scale=1.25))
    assert palm_to_tip(large) / palm_to_tip(small) == pytest.approx(1.25 / 0.75, rel=1e-6)
    with pytest.raises(ValueError, match="scale"):
        HandModel(desk.client, HandAppearance(scale=3.0))


def test_closing_the_hand_brings_the_fingertips_towards_the_palm(desk):
    hand = HandModel(desk.client)
    hand.set_joints(as_joint_dict(shape_angles("open")))
    open_middle, open_index = palm_to_tip(hand), palm_to_tip(hand, "index")
    hand.set_joints(as_joint_dict(shape_angles("hold")))
    assert palm_to_tip(hand) < 0.8 * open_middle
    hand.set_joints(as_joint_dict(shape_angles("point")))
    assert palm_to_tip(hand, "index") > 0.95 * open_index
    assert palm_to_tip(hand, "middle") < 0.8 * open_middle


def test_every_shape_renders_a_hand_of_the_true_mask_under_both_lights(desk):
    rng = np.random.default_rng(0)
    renderer = HandImageRenderer(make_subjects(1, seed=0, sizes=(1.0,))[0], desk)
    for shape in HAND_SHAPES:
        for light in ("on", "off"):
            rgb, mask, palm = renderer.sample(shape, light, rng)
            assert rgb.shape == (D.IMAGE_SIZE, D.IMAGE_SIZE, 3) and rgb.dtype == np.uint8
            assert mask.sum() > 300, (shape, light)


def test_light_off_is_a_lamp_in_the_upper_right_corner(desk):
    rng = np.random.default_rng(0)
    on, _ = desk.render("on", rng)
    off, _ = desk.render("off", rng)
    corner, far = (slice(0, 30), slice(170, 200)), (slice(170, 200), slice(0, 30))
    assert off[corner].mean() > 1.3 * off[far].mean()      # brighter near the lamp
    assert abs(on[corner].mean() - on[far].mean()) < 10     # even light when it is on
    with pytest.raises(ValueError, match="light must be"):
        desk.render("dim", rng)


def test_a_demonstration_stacks_the_cubes_and_records_the_truth(tmp_path):
    with Desk({"blue": (-0.08, 0.05, CUBE_SIZE / 2), "red": (0.08, -0.04, CUBE_SIZE / 2)}) as desk:
        subject = make_subjects(1, seed=3, sizes=(0.9,))[0]
        demo = Demonstrator(desk, subject, seed=5).perform(["blue", "red"], light_schedule=[(0.0, "on"), (2.0, "off")])
        red, blue = desk.cube_position("red"), desk.cube_position("blue")
    assert np.allclose(red, blue + [0, 0, CUBE_SIZE], atol=1e-6)   # red now stands on blue
    assert np.all(np.diff(demo.timestamps) > 0)
    kinds = [k for k, *_ in demo.metadata["truth"]["therbligs"]]
    runs = [k for i, k in enumerate(kinds) if i == 0 or kinds[i - 1] != k]
    assert runs == ["TE", "G", "TL", "R", "TE"]
    assert set(demo.metadata["truth"]["shapes"]) >= {"reach", "pregrasp", "pinch", "hold", "release", "open"}
    assert set(demo.metadata["truth"]["lights"]) == {"on", "off"}
    path = tmp_path / "demo.npz"
    save_demonstration(path, demo)
    again = load_demonstration(path)
    assert np.array_equal(again.frames, demo.frames)
    assert again.metadata["truth"]["order"] == ["blue", "red"]


def test_a_demonstration_needs_two_known_distinct_cubes(desk):
    demo = Demonstrator(desk, make_subjects(1, seed=0)[0])
    for bad in (["red"], ["red", "red"], ["red", "purple"]):
        with pytest.raises(ValueError, match="order must name"):
            demo.perform(bad)
