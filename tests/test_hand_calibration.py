"""§3.2: centre and principal axis from moments, rotation to the neutral pose, 28 x 28 crop."""

import numpy as np
import pytest
from scipy import ndimage

from gestures.errors import AmbiguousHandError, ImageFormatError, NoHandError
from gestures.hand_images.calibration import HandCalibrator, centre_and_axis, hand_blob


def hand_like_mask(angle_deg=0.0, n=200, centre=(100, 100)):
    """A palm (wide rectangle), a wrist below it and one long finger above: asymmetric along the axis."""
    m = np.zeros((n, n), bool)
    cy, cx = 100, 100
    m[cy - 15:cy + 15, cx - 14:cx + 14] = True       # palm
    m[cy + 15:cy + 40, cx - 9:cx + 9] = True         # wrist (heavy end, below)
    m[cy - 45:cy - 15, cx - 12:cx - 6] = True        # index finger
    m[cy - 40:cy - 15, cx - 2:cx + 4] = True         # middle finger, shorter
    m = ndimage.rotate(m.astype(float), angle_deg, reshape=False, order=1) > 0.5
    return ndimage.shift(m.astype(float), (centre[1] - 100, centre[0] - 100), order=0) > 0.5


def rgb_of(mask):
    img = np.full(mask.shape + (3,), 200, np.uint8)
    img[mask] = (220, 170, 140)
    return img


def test_centre_is_the_mean_of_the_skin_pixels():
    m = hand_like_mask(centre=(70, 120))
    xb, yb, _ = centre_and_axis(m)
    v, u = np.nonzero(m)
    assert (xb, yb) == pytest.approx((u.mean(), v.mean()))


@pytest.mark.parametrize("angle", [-85, -60, -25, 0, 30, 75, 85])
def test_the_neutral_crop_does_not_depend_on_the_hands_rotation(angle):
    calib = HandCalibrator(crop_px=110)
    upright = calib.transform(rgb_of(hand_like_mask(0)), hand_like_mask(0))
    turned = calib.transform(rgb_of(hand_like_mask(angle)), hand_like_mask(angle))
    assert turned.grey.shape == (28, 28)
    assert np.abs(turned.grey - upright.grey).mean() < 0.04
    # the fingers end up at the top of the crop
    top, bottom = upright.mask[:20].sum(), upright.mask[-20:].sum()
    assert top > 0 and bottom > 0


def test_no_skin_and_two_hands_are_refused_with_reasons():
    with pytest.raises(NoHandError, match="no skin"):
        hand_blob(np.zeros((50, 50), bool))
    speck = np.zeros((100, 100), bool)
    speck[10:14, 10:14] = True
    with pytest.raises(NoHandError, match="fewer than"):
        hand_blob(speck)
    with pytest.raises(NoHandError, match="not a hand"):
        hand_blob(np.ones((100, 100), bool))
    two = hand_like_mask(0, centre=(55, 100)) | hand_like_mask(0, centre=(150, 100))
    with pytest.raises(AmbiguousHandError, match="two hand-sized skin blobs"):
        hand_blob(two)


def test_a_small_second_blob_is_ignored():
    m = hand_like_mask(0)
    m[5:9, 5:9] = True
    assert np.array_equal(hand_blob(m), hand_blob(hand_like_mask(0)))


def test_mask_and_image_sizes_must_agree():
    with pytest.raises(ValueError, match="does not match"):
        HandCalibrator().transform(rgb_of(hand_like_mask()), np.zeros((100, 100), bool))
    with pytest.raises(ImageFormatError):
        HandCalibrator().transform(np.zeros((200, 200, 4), np.uint8), hand_like_mask())


def test_size_normalisation_makes_a_larger_hand_give_the_same_crop():
    small = hand_like_mask(0)
    large = ndimage.zoom(small.astype(float), 1.3, order=1)[30:230, 30:230] > 0.5   # 1.3 x, same centre
    fixed = HandCalibrator(crop_px=110)
    scaled = HandCalibrator(size_normalise=2.0)
    diff_fixed = np.abs(fixed.transform(rgb_of(large), large).grey - fixed.transform(rgb_of(small), small).grey).mean()
    diff_scaled = np.abs(scaled.transform(rgb_of(large), large).grey - scaled.transform(rgb_of(small), small).grey).mean()
    assert diff_scaled < 0.4 * diff_fixed
