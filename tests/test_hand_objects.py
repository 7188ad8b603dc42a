"""Cubes found by colour in the hand images, and never inside the hand's own outline."""

import numpy as np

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
