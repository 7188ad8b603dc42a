"""A calibrated glove library follows the day's shift of the hand at rest (issue 18, stop 12)."""

import copy

import numpy as np
import pytest

from gestures.errors import GestureError, LibraryFormatError
from gestures.hals import EnergySegmenter, GestureLibrary, StreamingRecogniser, load_library, save_library
from gestures.hals.calibration import calibrate_library
from gestures.hals.day_shift import MIN_REST_FRAMES, DayShift
from gestures.persistence import load_model, save_model
from tests.hals_synthetic import RELEVANCE, dataset

DAY_SHIFT = np.array([0.35, -0.3, 0.25])      # today's glove sits this far from the calibration day's


@pytest.fixture(scope="module")
def calibrated():
    """A library of other hands, calibrated to one surgeon with that day's rest recording."""
    X, y = dataset(0, 10)
    library = GestureLibrary(relevance=RELEVANCE, random_state=0).fit(X, y)
    cal, cal_y = dataset(3, 3)
    rest = np.random.default_rng(5).normal(0.0, 0.02, size=(200, 3))
    return library, calibrate_library(library, cal, cal_y, rest=rest), rest


def test_the_calibration_keeps_the_days_rest_posture_and_no_shift_yet(calibrated):
    library, adapted, rest = calibrated
    np.testing.assert_allclose(adapted.rest_reference_, np.median(rest, axis=0))
    assert np.all(adapted.day_shift_ == 0.0)
    assert library.rest_reference_ is None and library.day_shift_ is None     # the library is unchanged


def test_a_shifted_day_is_encoded_as_the_calibration_day_once_its_rest_is_seen(calibrated):
    _, adapted, rest = calibrated

    lib = copy.deepcopy(adapted)
    tracker = DayShift(lib, window=200, update_every=10)
    X, _ = dataset(9, 2)
    before = [adapted.encode(x) for x in X]
    tracker.update()                                     # no rest seen yet: nothing moves
    assert np.all(lib.day_shift_ == 0.0)
    for frame in rest + DAY_SHIFT:                       # updated while the hand rests
        tracker.observe(frame)
    shift = lib.day_shift_
    np.testing.assert_allclose(shift, -DAY_SHIFT[lib.selected_features_], atol=1e-12)
    for x, tags in zip(X, before):
        np.testing.assert_array_equal(lib.encode(x + DAY_SHIFT), tags)
    for frame in rest:                                   # the hand goes back: the shift follows it
        tracker.observe(frame)
    np.testing.assert_allclose(lib.day_shift_, 0.0, atol=1e-12)


def test_streaming_follows_the_day_from_the_pauses_between_gestures(calibrated):
    _, adapted, rest = calibrated
    rng = np.random.default_rng(11)
    X, y = dataset(21, 4)
    seg = EnergySegmenter(rate_hz=50.0).fit(rest)
    pause = lambda: rng.normal(0.0, 0.02, size=(60, 3))          # noqa: E731
    stream = np.concatenate([pause()] + [part for x in X for part in (x, pause())]) + DAY_SHIFT
    accuracy = {}
    for follow in (False, True):
        rec = StreamingRecogniser(copy.deepcopy(adapted), seg, follow_rest=follow)
        events = [e for k, f in enumerate(stream) for e in rec.push(k / 50.0, f)] + rec.flush()
        assert len(events) == len(y)
        accuracy[follow] = np.mean([e.label == g for e, g in zip(events, y)])
    assert accuracy[False] < 0.7                 # the day's shift breaks the calibrated library
    assert accuracy[True] == 1.0                 # following the rest between gestures repairs it
    np.testing.assert_allclose(rec.library.day_shift_, -DAY_SHIFT[adapted.selected_features_], atol=0.02)


def _followed_one_day(adapted, rest):
    """A copy of the calibrated library that has followed one day's shift of the resting hand."""
    lib = copy.deepcopy(adapted)
    tracker = DayShift(lib)
    for frame in rest + DAY_SHIFT:
        tracker.observe(frame)
    tracker.update()
    return lib


def test_an_adapted_library_saves_and_loads_with_its_rest_posture_and_shift(tmp_path, calibrated):
    _, adapted, rest = calibrated

    lib = _followed_one_day(adapted, rest)
    save_library(tmp_path / "adapted.npz", lib)
    back, _, _ = load_library(tmp_path / "adapted.npz")
    np.testing.assert_array_equal(back.rest_reference_, lib.rest_reference_)
    np.testing.assert_array_equal(back.day_shift_, lib.day_shift_)
    X, _ = dataset(9, 2)
    assert np.array_equal(back.score_samples(X), lib.score_samples(X))
    f = load_model(tmp_path / "adapted.npz", "gesture-library", (1,))
    f.arrays.pop("day_shift")
    save_model(tmp_path / "half.npz", f)
    with pytest.raises(LibraryFormatError, match="together"):
        load_library(tmp_path / "half.npz")


def test_recalibrating_a_library_that_followed_a_day_starts_from_its_own_thresholds(calibrated):
    _, adapted, rest = calibrated

    lib = _followed_one_day(adapted, rest)
    cal, cal_y = dataset(3, 3)
    again = calibrate_library(lib, cal, cal_y, rest=rest)
    fresh = calibrate_library(adapted, cal, cal_y, rest=rest)
    for a, b in zip(again.discretisers_, fresh.discretisers_):
        np.testing.assert_allclose(a.centres_, b.centres_, atol=1e-12)


def test_following_the_day_needs_a_calibration_with_a_rest_recording(calibrated):
    library, adapted, _ = calibrated
    with pytest.raises(GestureError, match="rest recording"):
        DayShift(library)
    with pytest.raises(GestureError, match="rest window"):
        DayShift(adapted, window=MIN_REST_FRAMES - 1)
    with pytest.raises(GestureError, match="update_every"):
        DayShift(adapted, update_every=0)
