"""A demonstration's hand cut by the frame (issue 15): the recogniser completes it to the
teacher's whole hand, measured in the same demonstration's frames where the hand is inside."""

import numpy as np
import pytest

from gestures.hand_images.calibration import HandCalibrator, centre_and_axis, cut_edges, hand_blob
from gestures.hand_images.demo_file import Demonstration
from gestures.hand_images.recogniser import HandImageRecogniser

from tests.test_hand_calibration import hand_like_mask, rgb_of

SKIN = (220, 170, 140)


class ColourSkin:
    """A skin model that knows one colour: the test's frames have exact skin pixels."""

    log_ratio_table_ = True
    smoothing = 1.0

    def predict_mask(self, rgb):
        return np.all(rgb == SKIN, axis=-1)


class CropRecorder:
    """A CNN stand-in that keeps the crops it is shown and is sure of 'open' for each."""

    def predict_proba(self, crops):
        self.crops = np.array(crops)
        out = np.zeros((len(crops), 7))
        out[:, 0] = 1.0
        return out


def _demonstration(masks):
    frames = np.stack([rgb_of(m) for m in masks])
    meta = dict(camera=dict(metres_per_pixel=0.00275, intrinsics={}), colours={"red": [0.8, 0.1, 0.1]})
    return Demonstration(frames, np.arange(len(masks)) / 15.0, meta)


def _hand_leaving_at_the_bottom(rows_out):
    """The 200 x 200 frame over a hand moved ``rows_out`` rows down: past 60, its wrist leaves the view."""
    return hand_like_mask(0, centre=(100, 100 + rows_out))


@pytest.fixture()
def recogniser():
    return HandImageRecogniser.from_stages(ColourSkin(), CropRecorder(), size_normalise=2.05)


def test_a_frame_whose_hand_leaves_the_view_is_completed_to_the_demonstrations_whole_hand(recogniser):
    masks = [_hand_leaving_at_the_bottom(k) for k in (0, 10, 20, 92)]   # three whole, the last cut
    assert [bool(cut_edges(hand_blob(m))) for m in masks] == [False, False, False, True]
    obs = recogniser.observe(_demonstration(masks))
    whole_area = float(np.median([hand_blob(m).sum() for m in masks[:3]]))
    calib = HandCalibrator(crop_px=0.30 / 0.00275, size_normalise=2.05)
    expected = calib.transform(rgb_of(masks[3]), masks[3], full_area_px=whole_area)
    crops = recogniser.cnn_.crops
    assert np.allclose(crops[3], expected.grey)
    assert not np.allclose(crops[3], calib.transform(rgb_of(masks[3]), masks[3]).grey)
    # the hand's place for the spatial rules stays where its visible part is
    assert obs.hand_centre[3] == pytest.approx(centre_and_axis(hand_blob(masks[3]))[:2])
    # the whole frames are calibrated as before
    assert np.allclose(crops[0], calib.transform(rgb_of(masks[0]), masks[0]).grey)


def test_with_completion_off_or_no_whole_frame_a_cut_hand_is_calibrated_as_it_is(recogniser):
    calib = HandCalibrator(crop_px=0.30 / 0.00275, size_normalise=2.05)
    cut = _hand_leaving_at_the_bottom(92)
    plain = calib.transform(rgb_of(cut), cut).grey
    recogniser.observe(_demonstration([cut, cut]))              # no frame shows the whole hand
    assert np.allclose(recogniser.cnn_.crops, plain)
    off = HandImageRecogniser.from_stages(ColourSkin(), CropRecorder(), size_normalise=2.05,
                                          complete_cut_hands=False)
    off.observe(_demonstration([_hand_leaving_at_the_bottom(0), cut]))
    assert np.allclose(off.cnn_.crops[1], plain)
