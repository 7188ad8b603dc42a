"""A gesture library for a new surgeon: a library of other surgeons, calibrated online (issue 18).

Seed 000 trains one library per surgeon from 30 repetitions of each gesture.  A surgeon who
was not in the training data can instead start from a library trained on other surgeons and
make a few prompted repetitions of each gesture; each one updates its gesture's model with the
seed's own online rule, eq. (10)-(11) (:func:`gestures.hals.online_update.updated_model`), with
the label the prompt gives (no recognition, so no wrong label is learnt).

The weight of the k-th calibration record of a gesture (k = 1, 2, ...) is, by default, the
running-mean weight ``p_k = 1 / (k + 1)``: after k records the library's model and each record
weigh alike, as if averaged, so the last repetition does not wash out the earlier ones
(``schedule="running"``).  ``schedule=p`` (a float) uses one weight for every record, like the
online update of the session.  The discretiser and the alphabet stay those of the library.
"""

from __future__ import annotations

import copy

from gestures.base import check_labels
from gestures.errors import GestureError, UnknownGestureError
from gestures.hals.library import GestureLibrary
from gestures.hals.online_update import updated_model

__all__ = ["calibrate_library", "calibration_weight"]


def calibration_weight(k: int, schedule="running") -> float:
    """The eq. (10)-(11) weight ``p`` of the ``k``-th (1-based) calibration record of a gesture."""
    if int(k) < 1:
        raise GestureError(f"calibration records are counted from 1, got {k}")
    if schedule == "running":
        return 1.0 / (int(k) + 1.0)
    try:
        p = float(schedule)
    except (TypeError, ValueError):
        raise GestureError(f"schedule must be 'running' or a weight in (0, 1], got {schedule!r}") from None
    if not 0.0 < p <= 1.0:
        raise GestureError(f"a fixed calibration weight must lie in (0, 1], got {p}")
    return p


def calibrate_library(library: GestureLibrary, records, labels, schedule="running") -> GestureLibrary:
    """A copy of ``library`` adapted to a surgeon's prompted ``records`` (a list of (T, D)
    arrays) of the gestures ``labels``, in the order they were made; ``library`` is unchanged.
    Every record is checked before anything is learnt."""
    library._check_fitted()
    calibration_weight(1, schedule)
    records = list(records)
    labels = check_labels(labels, len(records))
    known = set(library.classes_.tolist())
    unknown = sorted({str(v) for v in labels if v not in known})
    if unknown:
        raise UnknownGestureError(f"unknown gesture(s) {unknown}; the library knows "
                                  f"{', '.join(map(str, library.classes_))}")
    encoded = [library.encode(x) for x in records]          # validates every record first
    out = copy.deepcopy(library)
    seen: dict = {}
    for symbols, g in zip(encoded, labels):
        seen[g] = seen.get(g, 0) + 1
        p = calibration_weight(seen[g], schedule)
        out.replace_model(g, updated_model(out.model(g), symbols, p, out.emission_floor))
    return out
