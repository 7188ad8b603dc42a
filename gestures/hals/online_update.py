"""Dynamic gesture library update of seed 000 eq. (10)-(11).

    U_h = (1 - p) U_{h-1} + p U_new        V_h = (1 - p) V_{h-1} + p V_new

U_new and V_new are "the transition and emission matrices of the new record": we estimate them
by one Baum-Welch re-estimation on that record alone, started from the recognised gesture's
current model (expected transition counts and expected tag counts per state, normalised by
row).  A state the record never visits gets no evidence; its rows of U_new and V_new are copied
from the current model, so the blend leaves them unchanged instead of pulling them to zero.
The banded zeros of U stay zero (a convex blend of two banded matrices).  V_h is floored like
the trained V so a tag absent from the record does not vanish from the library.
"""

from __future__ import annotations

import numpy as np

from gestures.errors import GestureError
from gestures.hals.forward import backward_scaling, forward_scaling, posteriors, xi_sum
from gestures.hals.hmm import GestureHMM, floor_emissions


def expectation(hmm: GestureHMM, symbols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The E-step of one record under ``hmm``: (expected tag counts (S, n_symbols), the scaled
    transition sums ``xi_sum`` (S, S), zero for a one-tag record).  The online update and the
    MAP calibration (:mod:`gestures.hals.calibration`) both start from it."""
    symbols = np.asarray(symbols, dtype=np.int64)
    frameprob = np.ascontiguousarray(hmm.emissionprob[:, symbols].T)
    _, fwd, scaling = forward_scaling(hmm.startprob, hmm.transmat, frameprob)
    bwd = backward_scaling(hmm.transmat, frameprob, scaling)
    gamma = posteriors(fwd, bwd)
    if len(symbols) > 1:
        xi = xi_sum(fwd, hmm.transmat, bwd, frameprob)
    else:
        xi = np.zeros_like(hmm.transmat)
    counts = np.zeros_like(hmm.emissionprob)
    np.add.at(counts.T, symbols, gamma)
    return counts, xi


def record_matrices(hmm: GestureHMM, symbols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(U_new, V_new) of one record: a single Baum-Welch step from ``hmm``."""
    counts, xi = expectation(hmm, symbols)
    u_new = hmm.transmat.copy()
    rows = xi.sum(axis=1)
    seen = rows > 1e-9
    u_new[seen] = xi[seen] / rows[seen, None]
    occupancy = counts.sum(axis=1)
    v_new = hmm.emissionprob.copy()
    visited = occupancy > 1e-9
    v_new[visited] = counts[visited] / occupancy[visited, None]
    return u_new, v_new


def blend(old: np.ndarray, new: np.ndarray, p: float) -> np.ndarray:
    """(1 - p) old + p new: eq. (10) for U, eq. (11) for V."""
    if not 0.0 <= p <= 1.0:
        raise GestureError(f"update weight p must lie in [0, 1]; got {p}")
    return (1.0 - p) * old + p * new


def updated_model(hmm: GestureHMM, symbols: np.ndarray, p: float,
                  emission_floor: float) -> GestureHMM:
    """The gesture set lambda_g after learning from one record with weight ``p``."""
    if p == 0.0:
        return hmm.copy()
    u_new, v_new = record_matrices(hmm, symbols)
    u = blend(hmm.transmat, u_new, p)
    v = floor_emissions(blend(hmm.emissionprob, v_new, p), emission_floor)
    return GestureHMM(hmm.startprob.copy(), u / u.sum(axis=1, keepdims=True), v)
