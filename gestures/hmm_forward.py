"""The scaled forward algorithm of discrete HMMs, for several models at once.

Every discrete-HMM recogniser of therblig (the glove library's gesture HMMs, the IMU lower
layer, the seed-003 banded HMMs, the generic discrete HMM) scores a record with this one
function: ``log P(O | λ_c)`` for every model ``c`` of a set in one pass over the record, so a
record is read once whatever the number of gestures.  Rabiner's scaling keeps the lattice in
range; ``tests/test_hmm_forward.py`` checks the result against hmmlearn's public ``score``.
(The online update of the glove library needs the whole lattice and hmmlearn's exact summation
order: that is :mod:`gestures.hals.forward`.)
"""

from __future__ import annotations

import numpy as np

__all__ = ["forward_log_likelihood"]


def forward_log_likelihood(symbols: np.ndarray, startprob: np.ndarray, transmat: np.ndarray,
                           emission: np.ndarray) -> np.ndarray:
    """log P(O | λ_c) for every model c at once by the scaled forward recursion.

    ``symbols`` (T,) 0-based; ``startprob`` (C, N), ``transmat`` (C, N, N), ``emission``
    (C, N, M); returns (C,).  A record impossible under a model scores ``-inf`` for it.
    """
    o = np.asarray(symbols, dtype=int)
    alpha = startprob * emission[:, :, o[0]]
    scale = alpha.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        log_l = np.log(scale)
        alpha = alpha / scale[:, None]
        for sym in o[1:]:
            alpha = np.einsum("cn,cnm->cm", alpha, transmat) * emission[:, :, sym]
            scale = alpha.sum(axis=1)
            log_l = log_l + np.log(scale)
            alpha = alpha / scale[:, None]
    return np.where(np.isnan(log_l), -np.inf, log_l)
