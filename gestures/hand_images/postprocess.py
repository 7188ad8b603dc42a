"""Post-processing of transitive frames in continuous motion (§3.2.2).

The rules are lost from the seed; we read them from the worked example of §5.2 (Fig. 18):

1. a frame whose top O8 score is at least ``confident`` (0.9) keeps its class;
2. a frame whose top score lies in [``floor``, ``confident``) takes the class of the closest
   preceding or following frame (the nearer one; the following one on a tie, as frame 2
   took frame 3's class) whose top score exceeds ``confident``, looked for at most
   ``max_distance`` frames away;
3. a frame of rule 2 with no confident frame in reach (a long stretch of moderate scores)
   keeps its own top class: it is uncertain, not transitive;
4. a frame whose scores all stay below ``floor`` (0.5) and a frame without a usable hand
   (scores NaN) are undetermined.
"""

from __future__ import annotations

import numpy as np

UNDETERMINED_INDEX = -1


def resolve_transitive(scores: np.ndarray, confident: float = 0.9, floor: float = 0.5,
                       max_distance: int = 6) -> np.ndarray:
    """Class index per frame (``UNDETERMINED_INDEX`` for undetermined) from O8 scores (N, C)."""
    scores = np.asarray(scores, dtype=float)
    if scores.ndim != 2:
        raise ValueError(f"scores must be (frames, classes), got shape {scores.shape}")
    n = len(scores)
    valid = ~np.isnan(scores).any(axis=1)
    top = np.where(valid, np.nan_to_num(scores).max(axis=1), 0.0)
    best = np.where(valid, np.nan_to_num(scores).argmax(axis=1), UNDETERMINED_INDEX)
    sure = top >= confident
    out = np.full(n, UNDETERMINED_INDEX, dtype=int)
    out[sure] = best[sure]
    sure_idx = np.flatnonzero(sure)
    for i in np.flatnonzero(~sure & (top >= floor)):
        if len(sure_idx) == 0:
            out[i] = best[i]
            continue
        k = np.searchsorted(sure_idx, i)
        candidates = []
        if k < len(sure_idx):
            candidates.append((sure_idx[k] - i, 0, sure_idx[k]))     # following wins a tie
        if k > 0:
            candidates.append((i - sure_idx[k - 1], 1, sure_idx[k - 1]))
        dist, _, j = min(candidates)
        out[i] = best[j] if dist <= max_distance else best[i]
    return out
