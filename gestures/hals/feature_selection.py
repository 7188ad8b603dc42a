"""Automatic feature selection by relevance and similarity (seed 000 §2.3.1 step 2).

Relevance: a feature whose movement peak (median over the valid repetitions of its robust
peak-to-peak range, 2nd to 98th percentile) stays under its relevance threshold -- about 1 cm
for fingertip distances and 15 degrees for angles on the glove -- carries no movement of that
gesture and is ignored.

Similarity: relevant features are visited from the most to the least relevant (peak divided
by threshold); one is dropped when its template (the DTW-averaged repetition, scaled to [0, 1])
is within ``similarity_threshold`` of a feature already kept, in DTW distance, either as is or
mirrored (a distance that shrinks while an angle grows carries the same information).  At most
``max_per_gesture`` features are kept per gesture, which bounds the tag alphabet of eq. (7).

All gestures share one alphabet (the union of their selections), so "only one is used" must
not discard what tells two gestures apart: given the other gestures' templates and peaks
(``others``), two features are twins only if they are also alike in every other gesture in
which one of them moves.  The hand closing in grabbing moves the thumb-index distance and the
middle-finger flexion together, but forceps moves only the first; the flexion is then kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gestures.hals.dtw_fit import dtw_distance_1d


@dataclass
class Selection:
    """Features chosen for one gesture, with the evidence for the choice."""

    selected: list[int]
    peaks: np.ndarray          # movement peak of every feature
    relevant: list[int]        # features above their relevance threshold
    redundant: dict            # dropped feature -> the kept feature it duplicates


def movement_peaks(seqs: list[np.ndarray]) -> np.ndarray:
    """Median over repetitions of each feature's 2nd-98th percentile range."""
    ranges = [np.percentile(s, 98, axis=0) - np.percentile(s, 2, axis=0) for s in seqs]
    return np.median(np.asarray(ranges), axis=0)


def _shape(x: np.ndarray) -> np.ndarray:
    lo, hi = x.min(), x.max()
    return (x - lo) / (hi - lo) if hi > lo else np.zeros_like(x)


def _similar(template: np.ndarray, x: int, y: int, threshold: float) -> bool:
    sx, sy = _shape(template[:, x]), _shape(template[:, y])
    return min(dtw_distance_1d(sx, sy), dtw_distance_1d(sx, 1.0 - sy)) < threshold


def select_features(seqs: list[np.ndarray], template: np.ndarray, relevance: np.ndarray,
                    similarity_threshold: float = 0.12, max_per_gesture: int = 2,
                    others=()) -> Selection:
    """Choose the features of one gesture from its valid repetitions and DTW template.

    ``others``: (template, peaks) of the library's other gestures.  Two features are twins only
    if they are also similar in every other gesture in which one of them moves; otherwise they
    carry different information for the shared alphabet.
    """
    relevance = np.asarray(relevance, dtype=float)
    peaks = movement_peaks(seqs)
    ratio = peaks / relevance
    relevant = [int(i) for i in np.argsort(-ratio) if ratio[i] >= 1.0]
    selected: list[int] = []
    redundant: dict[int, int] = {}

    def twins(x: int, y: int) -> bool:
        if not _similar(template, x, y, similarity_threshold):
            return False
        for other_template, other_peaks in others:
            moving = other_peaks[[x, y]] >= relevance[[x, y]]
            if moving.any() and not (moving.all() and _similar(other_template, x, y,
                                                               similarity_threshold)):
                return False
        return True

    for x in relevant:
        twin = next((y for y in selected if twins(x, y)), None)
        if twin is not None:
            redundant[x] = twin
            continue
        if len(selected) < max_per_gesture:
            selected.append(x)
    return Selection(selected, peaks, relevant, redundant)


def union_of_selections(selections: dict) -> list[int]:
    """The library's feature set: every feature some gesture selected, in first-seen order."""
    out: list[int] = []
    for sel in selections.values():
        for x in sel.selected:
            if x not in out:
                out.append(x)
    return out
