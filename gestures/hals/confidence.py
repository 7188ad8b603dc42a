"""Confidence index of seed 000 eq. (9) and its three groups (eq. (18)).

The printed form is CI = min((P_2 - P_max) / (2 P_max), 1) with P the log-likelihoods of the
best and second-best gesture.  Log-likelihoods of a discrete HMM are <= 0, so both numerator
and denominator are negative there and the ratio is positive; the reading we implement is the
sign-safe equivalent

    CI = min((P_max - P_2) / (2 |P_max|), 1),

which equals the printed form whenever P_max < 0, is 0 for a tie, reaches 1 once the runner-up
is three times less likely in log scale (P_2 <= 3 P_max), and does not depend on the record's
length (both log-likelihoods grow with it).  With P_max = 0 (a record certain under the winner)
the index is 1.  A library with a single gesture has no runner-up: CI = 1.
"""

from __future__ import annotations

import numpy as np

CI_GROUPS = ((0.0, 0.5), (0.5, 0.8), (0.8, 1.0))  # eq. (18): [0, .5), [.5, .8), [.8, 1]


def confidence_index(log_likelihoods) -> float:
    """CI of eq. (9) from the log-likelihoods of one record under every gesture."""
    ll = np.sort(np.asarray(log_likelihoods, dtype=float).reshape(-1))[::-1]
    if len(ll) < 2:
        return 1.0
    p_max, p_2 = ll[0], ll[1]
    if not np.isfinite(p_max):
        return 0.0
    if not np.isfinite(p_2):
        return 1.0
    if p_max == 0.0:
        return 1.0
    return float(min((p_max - p_2) / (2.0 * abs(p_max)), 1.0))


def ci_group(ci: float, groups=CI_GROUPS) -> int:
    """Index of the CI group of ``ci``: with eq. (18)'s groups 0 for [0, 0.5), 1 for [0.5, 0.8),
    2 for [0.8, 1.0].  ``groups`` are ascending ``(low, high)`` pairs that tile [0, 1] (a
    protocol's S6); each is half-open except the last, which includes 1."""
    for k, (_, high) in enumerate(groups[:-1]):
        if ci < high:
            return k
    return len(groups) - 1
