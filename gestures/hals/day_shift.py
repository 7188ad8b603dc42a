"""Following the day's shift of a calibrated glove library from the hand at rest (issue 18).

A new surgeon calibrates the library on one day (:func:`gestures.hals.calibration.calibrate_library`)
and works on others.  Between days the simulated and the real glove move: the glove is
recalibrated (about 2 deg per joint) and the resting posture changes (about 3 deg per joint,
``gestures.glove.simulator.DIFFICULTY``), which moves a fingertip angle by as much as the
calibration's own hand alignment (docs/hals.md, stop 11: one development surgeon's beta1 offset
was -0.06 rad on the calibration day and -0.28 rad on the test day).  No calibration day can know
that shift, but every day shows it between gestures: the hand at rest.

So the calibration keeps the surgeon's rest posture of that day (``rest_reference_``: the median
of every feature over the rest recording that also sets the segmenter's thresholds), and during a
session :class:`DayShift` collects the frames the segmenter sees no movement in and, every
``update_every`` of them (once a second of rest at 75 Hz), moves the library's quantisation
thresholds (as the hand alignment does) by the gap between that reference and the median of the
last ``window`` rest frames.  The update runs while the hand rests, not when a segment is
recognised, so the recognition time per gesture does not grow (one update, a median over 2250 x 4
values, takes about 0.25 ms).  The
surgeon's values then fall into the clusters that the calibration day's values fell into.  The
shift uses no recognised label: a misrecognised gesture cannot pull it (an offset learnt from the
session's confidently recognised gestures was tried first and made things worse, because each
wrong but confident answer moved the thresholds towards the wrong gesture; docs/hals.md stop 12).

The applied shift is kept on the library (``day_shift_``, one value per selected feature) and
saved with it, so a library saved during a session and loaded again goes on from where it was.
"""

from __future__ import annotations

import numpy as np

from gestures.errors import GestureError

__all__ = ["DayShift", "shift_thresholds", "rest_posture", "DEFAULT_REST_WINDOW", "DEFAULT_UPDATE_EVERY",
           "MIN_REST_FRAMES"]

#: rest frames the day's posture is the median of: 30 s at the glove's 75 Hz, long enough that a
#: few frames at the edge of a movement do not move the median, short enough to follow the
#: posture's slow drift during a session
DEFAULT_REST_WINDOW = 2250
#: below this many rest frames the day's posture is not estimated (the shift stays as it is)
MIN_REST_FRAMES = 20
#: rest frames between two updates of the shift (1 s at 75 Hz; every pause is longer than that)
DEFAULT_UPDATE_EVERY = 75


def shift_thresholds(library, offsets) -> None:
    """Move ``library``'s quantisation thresholds (discretiser centres, boundaries, hysteresis
    bands) and its training medians by ``-offsets``, in place: it then encodes a record ``x`` as
    it encoded ``x + offsets`` (one offset per selected feature)."""
    offsets = np.asarray(offsets, dtype=float).reshape(-1)
    cols = np.asarray(library.selected_features_)
    if offsets.shape != cols.shape or not np.all(np.isfinite(offsets)):
        raise GestureError(f"need {len(cols)} finite offsets, one per selected feature; got {offsets.shape}")
    for disc, b in zip(library.discretisers_, offsets):
        for name in ("centres_", "boundaries_", "band_low_", "band_high_"):
            setattr(disc, name, getattr(disc, name) - b)
    if getattr(library, "feature_medians_", None) is not None:
        library.feature_medians_ = library.feature_medians_.copy()
        library.feature_medians_[:, cols] -= offsets


def rest_posture(library, rest) -> np.ndarray:
    """The median of every feature over a recording of the still hand (checked like a record)."""
    from gestures.hals.validation import as_sequence

    rest = as_sequence(rest, library.n_features_in_, MIN_REST_FRAMES, what="rest recording")
    return np.median(rest, axis=0)


class DayShift:
    """Keeps ``library`` (calibrated with a rest recording) aligned with today's hand at rest.

    ``observe(frame)`` for every frame the segmenter sees no movement in; the shift is updated
    when :data:`MIN_REST_FRAMES` of them have been seen and then every ``update_every`` frames
    (``update()`` does it at once).  ``window``: how many of the latest rest frames the day's
    posture is the median of (default :data:`DEFAULT_REST_WINDOW`).  The library is changed in
    place.
    """

    def __init__(self, library, window: int = DEFAULT_REST_WINDOW, update_every: int = DEFAULT_UPDATE_EVERY):
        library._check_fitted()
        if getattr(library, "rest_reference_", None) is None:
            raise GestureError("this library holds no rest posture of its calibration day: calibrate it "
                               "with the surgeon's rest recording (calibrate_library(..., rest=...)) or "
                               "recognise without following the day's shift")
        self.window = _whole(window, "the rest window", MIN_REST_FRAMES)
        self.update_every = _whole(update_every, "update_every", 1)
        self.library = library
        self._cols = np.asarray(library.selected_features_)
        self._rest = np.empty((self.window, len(self._cols)))    # a ring of the latest rest frames
        self._seen = 0
        if getattr(library, "day_shift_", None) is None:
            library.day_shift_ = np.zeros(len(self._cols))

    def observe(self, frame) -> None:
        """One frame of the hand at rest (all features; only the selected ones are kept)."""
        self._rest[self._seen % self.window] = np.asarray(frame, dtype=float)[self._cols]
        self._seen += 1
        if self._seen == MIN_REST_FRAMES or self._seen % self.update_every == 0:
            self.update()

    def update(self) -> np.ndarray:
        """Move the thresholds so that today's rest posture lands on the calibration day's; the
        shift now applied (per selected feature).  With fewer than :data:`MIN_REST_FRAMES` rest
        frames seen the shift stays as it was."""
        lib = self.library
        if self._seen >= MIN_REST_FRAMES:
            today = np.median(self._rest[:min(self._seen, self.window)], axis=0)
            wanted = lib.rest_reference_[self._cols] - today
            shift_thresholds(lib, wanted - lib.day_shift_)
            lib.day_shift_ = wanted
        return lib.day_shift_.copy()


def _whole(value, what: str, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise GestureError(f"{what} must be a whole number of frames >= {low}, got {value!r}")
    return int(value)
