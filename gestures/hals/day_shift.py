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
session :class:`DayShift` collects the frames the segmenter sees no movement in and, before each
segment is recognised, moves the library's quantisation thresholds (as the hand alignment does)
by the gap between that reference and the median of the last ``window`` rest frames.  The
surgeon's values then fall into the clusters that the calibration day's values fell into.  The
shift uses no recognised label: a misrecognised gesture cannot pull it (an offset learnt from the
session's confidently recognised gestures was tried first and made things worse, because each
wrong but confident answer moved the thresholds towards the wrong gesture; docs/hals.md stop 12).

The applied shift is kept on the library (``day_shift_``, one value per selected feature) and
saved with it, so a library saved during a session and loaded again goes on from where it was.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from gestures.errors import GestureError

__all__ = ["DayShift", "shift_thresholds", "rest_posture", "DEFAULT_REST_WINDOW", "MIN_REST_FRAMES"]

#: rest frames the day's posture is the median of: 30 s at the glove's 75 Hz, long enough that a
#: few frames at the edge of a movement do not move the median, short enough to follow the
#: posture's slow drift during a session
DEFAULT_REST_WINDOW = 2250
#: below this many rest frames the day's posture is not estimated (the shift stays as it is)
MIN_REST_FRAMES = 20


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

    ``observe(frame)`` for every frame the segmenter sees no movement in, ``update()`` before a
    segment is recognised.  ``window``: how many of the latest rest frames the day's posture is
    the median of (default :data:`DEFAULT_REST_WINDOW`).  The library is changed in place.
    """

    def __init__(self, library, window: int = DEFAULT_REST_WINDOW):
        library._check_fitted()
        if getattr(library, "rest_reference_", None) is None:
            raise GestureError("this library holds no rest posture of its calibration day: calibrate it "
                               "with the surgeon's rest recording (calibrate_library(..., rest=...)) or "
                               "recognise without following the day's shift")
        if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < MIN_REST_FRAMES:
            raise GestureError(f"the rest window must be a whole number of frames >= {MIN_REST_FRAMES}, got {window!r}")
        self.library = library
        self.window = int(window)
        self._cols = np.asarray(library.selected_features_)
        self._rest = deque(maxlen=self.window)
        if getattr(library, "day_shift_", None) is None:
            library.day_shift_ = np.zeros(len(self._cols))

    def observe(self, frame) -> None:
        """One frame of the hand at rest (all features; only the selected ones are kept)."""
        self._rest.append(np.asarray(frame, dtype=float)[self._cols])

    def update(self) -> np.ndarray:
        """Move the thresholds so that today's rest posture lands on the calibration day's; the
        shift now applied (per selected feature).  With fewer than :data:`MIN_REST_FRAMES` rest
        frames seen the shift stays as it was."""
        lib = self.library
        if len(self._rest) >= MIN_REST_FRAMES:
            wanted = lib.rest_reference_[self._cols] - np.median(np.asarray(self._rest), axis=0)
            shift_thresholds(lib, wanted - lib.day_shift_)
            lib.day_shift_ = wanted
        return lib.day_shift_.copy()
