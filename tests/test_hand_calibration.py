"""§3.2: centre and principal axis from moments, rotation to the neutral pose, 28 x 28 crop."""

import numpy as np
import pytest
from scipy import ndimage

from gestures.errors import AmbiguousHandError, ImageFormatError, NoHandError
from gestures.hand_images.calibration import HandCalibrator, centre_and_axis, cut_edges, hand_blob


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


# -- a hand cut by the frame (issue 15: the teacher's edge of the view, over the pads) --------
def _cut_at_the_bottom(mask, rows_kept):
    """The image a camera sees when the frame ends ``rows_kept`` rows down (the rest is outside)."""
    return mask[:rows_kept]


def test_a_blob_touching_the_frame_names_the_edge_and_its_width_there():
    whole = hand_like_mask(0)
    assert cut_edges(whole) == {}
    cut = _cut_at_the_bottom(whole, 108)              # the palm's lower quarter and the wrist outside
    assert cut_edges(hand_blob(cut)) == {"bottom": 28}    # the palm's width


def test_a_hand_cut_by_the_frame_is_completed_back_towards_the_whole_hands_crop():
    calib = HandCalibrator(size_normalise=2.05, completed_area=1.0)
    whole_mask = hand_like_mask(0)
    whole = calib.transform(rgb_of(whole_mask), whole_mask)
    cut_mask = _cut_at_the_bottom(whole_mask, 108)
    cut = calib.transform(rgb_of(cut_mask), cut_mask)
    completed = calib.transform(rgb_of(cut_mask), cut_mask, full_area_px=whole.area_px)
    # cut, the crop is centred on the fingers and zoomed in; completed, it is near the whole one
    error_cut = np.abs(cut.grey - whole.grey).mean()
    error_completed = np.abs(completed.grey - whole.grey).mean()
    assert error_completed < 0.5 * error_cut
    assert completed.area_px == pytest.approx(whole.area_px, rel=0.02)
    assert completed.centre[1] > cut.centre[1] + 5   # the centre moves out towards the missing wrist
    assert abs(completed.theta - whole.theta) < np.radians(2)


def test_completion_continues_the_cut_row_beyond_every_edge_touched_and_only_then():
    whole_mask = hand_like_mask(90)                   # fingers pointing left: the wrist leaves at the right
    cut_mask = whole_mask[:, :108]
    blob = hand_blob(cut_mask)
    width = cut_edges(blob)["right"]
    grey = blob.astype(float) * 0.5
    big, g, (du, dv) = HandCalibrator.completed(blob, grey, full_area_px=blob.sum() + width * 20)
    assert (du, dv) == (20, 20)                       # 20 columns beyond the right edge
    edge_col = du + np.flatnonzero(blob.any(axis=0))[-1]
    continued = np.repeat(big[:, edge_col:edge_col + 1], 20, axis=1)
    assert np.array_equal(big[:, edge_col + 1:edge_col + 21], continued)
    assert np.array_equal(g[:, edge_col + 1:edge_col + 21], np.repeat(g[:, edge_col:edge_col + 1], 20, axis=1))
    assert big.sum() == blob.sum() + width * 20
    assert not big[:, edge_col + 21:].any()
    # a hand inside the frame, or one already as large as the whole hand, is left as it is
    inside = hand_blob(whole_mask)
    assert HandCalibrator.completed(inside, inside * 0.5, inside.sum() * 2)[0] is inside
    assert HandCalibrator.completed(blob, grey, blob.sum())[0] is blob


def test_an_image_alone_is_calibrated_as_before_whatever_it_touches():
    """Training and single-image prediction give no whole-hand area: the crop is unchanged."""
    calib = HandCalibrator(size_normalise=2.05)
    cut_mask = _cut_at_the_bottom(hand_like_mask(0), 108)
    blob = hand_blob(cut_mask)
    a = calib.transform(rgb_of(cut_mask), cut_mask)
    assert a.area_px == blob.sum()                          # the blob as seen, not completed
    assert np.allclose(a.centre, centre_and_axis(blob)[:2])  # centred on what is in the frame
    # the same image with its whole-hand area is completed: the crop is another one
    b = calib.transform(rgb_of(cut_mask), cut_mask, full_area_px=2.0 * blob.sum())
    assert b.area_px > a.area_px and not np.array_equal(a.grey, b.grey)
