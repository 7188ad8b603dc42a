"""Cubes found by colour in the hand images, and never inside the hand's own outline."""

import numpy as np
import pytest

from gestures.hand_images.objects import CubeFinder

DESK = (200, 198, 192)
SKIN = (190, 130, 100)
RED = (0.85, 0.05, 0.05)
BLUE = (0.05, 0.15, 0.90)


def scene():
    img = np.tile(np.array(DESK, np.uint8), (80, 80, 1))
    skin = np.zeros((80, 80), bool)
    skin[20:60, 40:60] = True                       # the hand
    img[skin] = SKIN
    img[10:20, 5:15] = (215, 15, 15)                # a red cube on the desk
    img[30:40, 20:30] = (15, 40, 225)               # a blue cube
    return img, skin


def test_cubes_are_found_by_hue_where_they_lie():
    img, skin = scene()
    seen = CubeFinder({"red": RED, "blue": BLUE}).find(img, skin)
    assert np.allclose(seen["red"].centre, (9.5, 14.5)) and seen["red"].n_pixels == 100
    assert np.allclose(seen["blue"].centre, (24.5, 34.5))


def test_a_reddish_patch_inside_the_hands_outline_is_not_a_cube():
    # a lit patch of the wrist that the skin model missed is a hole in the skin mask; its
    # saturated pixels match red but lie inside the hand
    img, skin = scene()
    img[10:20, 5:15] = DESK                         # no red cube on the desk now
    img[40:46, 47:53] = (170, 70, 45)               # ruddy, saturated, hue near red
    skin[40:46, 47:53] = False
    finder = CubeFinder({"red": RED, "blue": BLUE})
    assert finder.find(img, skin)["red"] is None
    beside = img.copy()
    beside[40:46, 62:70] = (215, 15, 15)            # a red cube just beside the hand is seen
    assert finder.find(beside, skin)["red"] is not None


def six_cubes(shade: float, lamp=(1.0, 1.0, 1.0), noise: float = 5.2, seed: int = 0):
    """The six cube colours side by side on the desk, the whole scene dimmed to ``shade`` (a
    forearm's shadow, the dark room) under a lamp of colour ``lamp``, with sensor noise."""
    from skills.workcell import CUBE_COLOURS

    tint = np.array(lamp) * shade
    img = np.tile(np.array(DESK, float) * tint, (60, 140, 1))
    where = {}
    for k, (name, c) in enumerate(CUBE_COLOURS.items()):
        img[20:38, 5 + 22 * k:23 + 22 * k] = 255.0 * np.array(c) * tint
        where[name] = (13.5 + 22 * k, 28.5)
    img += np.random.default_rng(seed).normal(0.0, noise, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8), CUBE_COLOURS, where


@pytest.mark.parametrize("lamp", [(1.0, 1.0, 1.0), (1.0, 0.86, 0.66)], ids=["room light", "warm lamp"])
@pytest.mark.parametrize("shade", [1.0, 0.4, 0.2, 0.12])
def test_six_cubes_are_found_and_told_apart_in_shadow_and_under_the_warm_lamp(lamp, shade):
    # by chromaticity after white balance on the desk, not by brightness: before, purple was
    # lost under the lamp (its hue turned 22 degrees towards red) and every cube at 0.12
    img, colours, where = six_cubes(shade, lamp)
    seen = CubeFinder(colours).find(img)
    for name, (u, v) in where.items():
        assert seen[name] is not None, name
        assert np.hypot(seen[name].centre[0] - u, seen[name].centre[1] - v) < 1.5, name
        assert seen[name].n_pixels >= 0.8 * 18 * 18, name


def test_a_dark_neutral_desk_is_not_a_cube():
    img, colours, _ = six_cubes(0.12, (1.0, 0.86, 0.66))
    img[:, :] = img[5, 70]                          # only the dim, warm-lit desk and its noise
    img = np.clip(img + np.random.default_rng(1).normal(0, 5.2, img.shape), 0, 255).astype(np.uint8)
    assert all(s is None for s in CubeFinder(colours).find(img).values())
