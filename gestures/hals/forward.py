"""The scaled forward-backward pass of a discrete HMM (Rabiner's scaling), in numpy.

The online update of eq. (10)-(11) needs the forward and backward lattices and the expected
transition counts of one record, which hmmlearn computes but does not expose publicly.  These
functions do the same arithmetic in the same order (every sum accumulated state by state, as a
plain loop does), so they agree with hmmlearn's ``score`` and posteriors; ``tests/
test_hals_forward.py`` checks that against hmmlearn's public API.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["forward_scaling", "backward_scaling", "xi_sum", "posteriors"]


def _ordered_sum(terms: np.ndarray):
    """Sum over the first axis in index order (numpy's pairwise sum would reorder it)."""
    acc = terms[0].copy() if terms.ndim > 1 else terms[0]
    for k in range(1, len(terms)):
        acc = acc + terms[k]
    return acc


def forward_scaling(startprob: np.ndarray, transmat: np.ndarray, frameprob: np.ndarray):
    """(log P(O), scaled forward lattice (T, S), scaling factors (T,)).

    ``frameprob[t, s]`` is the probability of observation ``t`` in state ``s``."""
    T, S = frameprob.shape
    fwd = np.empty((T, S))
    scaling = np.empty(T)
    logprob = 0.0
    a = startprob * frameprob[0]
    for t in range(T):
        if t:
            a = _ordered_sum(fwd[t - 1][:, None] * transmat) * frameprob[t]
        scale = 1.0 / _ordered_sum(a)
        scaling[t] = scale
        logprob -= math.log(scale)
        fwd[t] = a * scale
    return logprob, fwd, scaling


def backward_scaling(transmat: np.ndarray, frameprob: np.ndarray, scaling: np.ndarray) -> np.ndarray:
    """The backward lattice (T, S) scaled by the forward pass's factors."""
    T, S = frameprob.shape
    bwd = np.empty((T, S))
    bwd[T - 1] = scaling[T - 1]
    tt = np.ascontiguousarray(transmat.T)
    for t in range(T - 2, -1, -1):
        bwd[t] = _ordered_sum((tt * frameprob[t + 1][:, None]) * bwd[t + 1][:, None]) * scaling[t]
    return bwd


def xi_sum(fwd: np.ndarray, transmat: np.ndarray, bwd: np.ndarray, frameprob: np.ndarray) -> np.ndarray:
    """Expected transition counts (S, S) summed over the record."""
    T, S = frameprob.shape
    xi = np.zeros((S, S))
    for t in range(T - 1):
        xi += ((fwd[t][:, None] * transmat) * frameprob[t + 1]) * bwd[t + 1]
    return xi


def posteriors(fwd: np.ndarray, bwd: np.ndarray) -> np.ndarray:
    """State posteriors gamma (T, S), rows summing to 1."""
    gamma = fwd * bwd
    return gamma / gamma.sum(axis=1, keepdims=True)
