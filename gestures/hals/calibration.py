"""A gesture library for a new surgeon: a library of other surgeons, calibrated (issue 18).

Seed 000 trains one library per surgeon from 30 repetitions of each gesture.  A surgeon who
was not in the training data can instead start from a library trained on other surgeons and
make a few prompted repetitions of each gesture, with the label the prompt gives (no
recognition, so no wrong label is learnt).  The discretiser and the alphabet stay those of the
library; only each gesture's HMM moves.

``schedule="map"`` (the default) pools the surgeon's repetitions of a gesture with the library's model by
*maximum a posteriori* re-estimation of a discrete HMM (Gauvain & Lee 1994) instead of blending
records one at a time: the expected tag counts ``E[s, k]`` and transition counts ``X[s, s']`` of
every repetition of g under lambda_g (forward-backward, as eq. (10)-(11) estimate U_new and
V_new) are summed, and

    V'[s, k] = (r V[s, k] + E[s, k]) / (r + sum_k E[s, k])
    U'[s, s'] = (r U[s, s'] + X[s, s']) / (r + sum_s' X[s, s'])

with ``r`` (``relevance``) the library's weight in samples per state.  A state the repetitions
fill is pulled to the surgeon's tags in proportion to the evidence; a state they hardly visit
keeps its row (the running blend moves a row by the same p whether a record spent one sample
or fifty in that state).  The result does not depend on the order of the repetitions.
``smooth`` (default) spreads the surgeon's counts over neighbouring tags with the library's own
``neighbour_weight`` (:func:`gestures.hals.hmm.neighbour_smoothing`): the calibration is
recorded once, the surgeon works on other days, and a tag one cluster away on such a day
should not pay the floor.  Two re-estimations (posteriors under the adapted model).

``schedule="running"`` applies the seed's own online rule, eq. (10)-(11)
(:func:`gestures.hals.online_update.updated_model`), record by record: the k-th record of a
gesture (k = 1, 2, ...) is blended with the running-mean weight ``p_k = 1 / (k + 1)``, so after
k records the library's model and each record weigh alike.  ``schedule=p`` (a float) uses one
weight for every record, like the online update of the session.

Before either schedule, ``align=True`` (the default, issue 18) aligns the new surgeon's hand with
the library's: every selected feature gets one offset, the median (``offsets="median"``, the
default since stop 12; ``"mean"`` was stop 11's rule) over the calibrated gestures of
(the library's median of that feature in gesture g, ``GestureLibrary.feature_medians_``) minus
(the surgeon's median in their repetitions of g), and the library's quantisation thresholds
(the discretisers' centres, boundaries and hysteresis bands) move by it, so the surgeon's
feature values fall into the clusters the library's surgeons' values fell into.  Why: a
surgeon's resting posture differs from another's by about 6 deg per joint and their bones by up
to 15 % (``gestures.glove.simulator.DIFFICULTY``), which moves a fingertip distance or angle by
a cluster or more.  Forceps, which holds most fingers still, then emits tags the library's
forceps never saw, and grabbing, which sweeps every feature across its whole range, wins
(forceps read as grabbing was most of the errors).  Re-estimating the HMMs on such tags
cannot repair it: the surgeon's next day lies a different distance away.  One offset per
feature is what three repetitions can estimate (a median per gesture, then the median of those);
a scale as well, or an offset from the lower and upper quantiles, was worse on development
surgeons (docs/hals.md).  With ``rest`` the calibration also keeps that day's rest posture, which
:mod:`gestures.hals.day_shift` follows later days' shifts from.  Shifting the thresholds, rather
than the surgeon's samples, keeps the adapted library an ordinary library: it encodes, saves and
loads as before.

``relevance = 50`` and ``smooth=True`` were chosen on development surgeons (seeds 200, 201 of
``bench hals --new-surgeon``; docs/hals.md): with fewer samples per state, or without the
smoothing, one or three repetitions recorded on another day made a surgeon's gestures worse.
"""

from __future__ import annotations

import copy

import numpy as np

from gestures.base import check_labels
from gestures.errors import GestureError, UnknownGestureError
from gestures.hals.day_shift import rest_posture, shift_thresholds
from gestures.hals.hmm import GestureHMM, floor_emissions, neighbour_smoothing
from gestures.hals.library import GestureLibrary
from gestures.hals.online_update import expectation, updated_model

__all__ = ["calibrate_library", "OFFSET_RULES", "calibration_weight", "map_calibrated_model", "hand_offsets",
           "aligned_library", "SCHEDULES", "DEFAULT_RELEVANCE"]

#: the named schedules (a float in (0, 1] is the third kind)
SCHEDULES = ("running", "map")
#: how the per-gesture gaps of :func:`hand_offsets` make one offset per feature
OFFSET_RULES = ("median", "mean")
#: MAP relevance: the library's model weighs as much as this many of the surgeon's samples per state
DEFAULT_RELEVANCE = 50.0


def calibration_weight(k: int, schedule="running") -> float:
    """The eq. (10)-(11) weight ``p`` of the ``k``-th (1-based) calibration record of a gesture."""
    if int(k) < 1:
        raise GestureError(f"calibration records are counted from 1, got {k}")
    if schedule == "running":
        return 1.0 / (int(k) + 1.0)
    if schedule == "map":
        raise GestureError("the 'map' schedule pools all repetitions at once: it has no per-record weight")
    try:
        p = float(schedule)
    except (TypeError, ValueError):
        raise GestureError(f"schedule must be 'running', 'map' or a weight in (0, 1], got {schedule!r}") from None
    if not 0.0 < p <= 1.0:
        raise GestureError(f"a fixed calibration weight must lie in (0, 1], got {p}")
    return p


def _counts(hmm: GestureHMM, symbols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Expected (tag counts (S, n_symbols), transition counts (S, S)) of one record under ``hmm``."""
    tags, xi = expectation(hmm, symbols)
    xi = xi / max(float(xi.sum()), 1e-300) * max(len(symbols) - 1, 0)   # xi_sum is scaled: back to counts
    return tags, xi


def map_calibrated_model(hmm: GestureHMM, records, relevance: float, emission_floor: float,
                         cluster_counts=None, neighbour_weight: float = 0.0,
                         iterations: int = 2) -> GestureHMM:
    """lambda_g re-estimated by MAP from a surgeon's encoded ``records`` of g (see the module)."""
    if not (np.isfinite(relevance) and relevance > 0):
        raise GestureError(f"relevance must be > 0 samples per state, got {relevance}")
    model = hmm
    for _ in range(int(iterations)):
        E = np.zeros_like(hmm.emissionprob)
        X = np.zeros_like(hmm.transmat)
        for symbols in records:
            e, x = _counts(model, symbols)
            E += e
            X += x
        if cluster_counts is not None and neighbour_weight > 0.0:
            n = E.sum(axis=1, keepdims=True)
            E = neighbour_smoothing(E / np.maximum(n, 1e-300), cluster_counts, neighbour_weight) * n
        v = (relevance * hmm.emissionprob + E) / (relevance + E.sum(axis=1, keepdims=True))
        u = (relevance * hmm.transmat + X) / (relevance + X.sum(axis=1, keepdims=True))
        model = GestureHMM(hmm.startprob.copy(), u / u.sum(axis=1, keepdims=True),
                           floor_emissions(v, emission_floor))
    return model


def _check_offset_rule(rule) -> None:
    if rule not in OFFSET_RULES:
        raise GestureError(f"the hand offsets are the 'median' or the 'mean' of the gestures' gaps, got {rule!r}")


def hand_offsets(library: GestureLibrary, records, labels, rule: str = "median") -> np.ndarray:
    """Per selected feature (``library.selected_features_`` order), the offset that carries the
    surgeon's values of ``records`` (checked (T, D) arrays labelled ``labels``) onto the
    library's: the median (``rule="median"``) or the mean (``"mean"``, stop 11) over the gestures
    present of (library median - surgeon median).  Why the median: one gesture's own median can
    jump with which repetitions made it (forceps with one pinch or two moved a development
    surgeon's beta3 gap by 0.35 rad between 1 and 3 repetitions); the median of the three
    gestures' gaps ignores one such gesture, the mean carries a third of it."""
    _check_offset_rule(rule)
    medians = getattr(library, "feature_medians_", None)
    if medians is None:
        raise GestureError("this library holds no training medians (saved before they existed), so a new "
                           "surgeon's hand cannot be aligned with it: refit the library, or calibrate with "
                           "align=False")
    cols = np.asarray(library.selected_features_)
    index = {g: i for i, g in enumerate(library.classes_.tolist())}
    gaps = []
    for g in dict.fromkeys(labels):
        mine = np.concatenate([x for x, lab in zip(records, labels) if lab == g])[:, cols]
        gaps.append(medians[index[g], cols] - np.median(mine, axis=0))
    return np.median(gaps, axis=0) if rule == "median" else np.mean(gaps, axis=0)


def aligned_library(library: GestureLibrary, offsets) -> GestureLibrary:
    """A copy of ``library`` whose quantisation thresholds are moved by ``-offsets`` (one per
    selected feature): it encodes a record ``x`` as ``library`` encodes ``x + offsets``."""
    out = copy.deepcopy(library)
    shift_thresholds(out, offsets)       # checks the offsets before anything moves
    return out


def calibrate_library(library: GestureLibrary, records, labels, schedule="map",
                      relevance: float = DEFAULT_RELEVANCE, smooth: bool = True,
                      align: bool = True, rest=None, offsets: str = "median") -> GestureLibrary:
    """A copy of ``library`` adapted to a surgeon's prompted ``records`` (a list of (T, D)
    arrays) of the gestures ``labels``, in the order they were made; ``library`` is unchanged.
    Every record is checked before anything is learnt.  ``align``: first move the library's
    quantisation thresholds onto the surgeon's hand (see the module; needs the library's
    ``feature_medians_``; ``offsets``, the rule of :func:`hand_offsets`).  ``relevance`` and
    ``smooth`` apply to ``schedule="map"``.  ``rest``:
    the surgeon's recording of the still hand on the calibration day (the one that sets the
    segmenter's thresholds); its median is kept as ``rest_reference_``, which
    :class:`gestures.hals.day_shift.DayShift` follows the day's shift from on later days."""
    library._check_fitted()
    _check_offset_rule(offsets)
    if getattr(library, "day_shift_", None) is not None and np.any(library.day_shift_):
        # a library that followed a day's shift: calibrate from its thresholds without that day
        library = copy.deepcopy(library)
        shift_thresholds(library, -library.day_shift_)
        library.day_shift_ = np.zeros(len(library.selected_features_))
    if schedule == "map":
        if not (np.isfinite(relevance) and relevance > 0):
            raise GestureError(f"relevance must be > 0 samples per state, got {relevance}")
    else:
        calibration_weight(1, schedule)
    records = list(records)
    labels = check_labels(labels, len(records))
    known = set(library.classes_.tolist())
    unknown = sorted({str(v) for v in labels if v not in known})
    if unknown:
        raise UnknownGestureError(f"unknown gesture(s) {unknown}; the library knows "
                                  f"{', '.join(map(str, library.classes_))}")
    encoded = [library.encode(x) for x in records]          # validates every record first
    reference = None if rest is None else rest_posture(library, rest)
    if align and records:
        out = aligned_library(library, hand_offsets(library, [library._record(x, "record") for x in records], labels,
                                                    offsets))
        encoded = [out.encode(x) for x in records]
    else:
        out = copy.deepcopy(library)
    if reference is not None:
        out.rest_reference_, out.day_shift_ = reference, np.zeros(len(out.selected_features_))
    if schedule == "map":
        for g in dict.fromkeys(labels):
            mine = [sym for sym, lab in zip(encoded, labels) if lab == g]
            out.replace_model(g, map_calibrated_model(
                out.model(g), mine, relevance, out.emission_floor, out.cluster_counts_,
                out.neighbour_weight if smooth else 0.0))
        return out
    seen: dict = {}
    for symbols, g in zip(encoded, labels):
        seen[g] = seen.get(g, 0) + 1
        p = calibration_weight(seen[g], schedule)
        out.replace_model(g, updated_model(out.model(g), symbols, p, out.emission_floor))
    return out
