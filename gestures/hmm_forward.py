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


RESCALE_EVERY = 8  # steps between rescalings of the lattice


def forward_log_likelihood(symbols: np.ndarray, startprob: np.ndarray, transmat: np.ndarray,
                           emission: np.ndarray) -> np.ndarray:
    """log P(O | λ_c) for every model c at once by the scaled forward recursion.

    ``symbols`` (T,) 0-based; ``startprob`` (C, N), ``transmat`` (C, N, N), ``emission``
    (C, N, M); returns (C,).  A record impossible under a model scores ``-inf`` for it.

    The lattice is rescaled every :data:`RESCALE_EVERY` steps rather than every step (the
    recursion is a Python loop, so each array operation per step counts): between rescalings
    the forward sum shrinks at most by the product of the observed symbols' largest emission
    probabilities, which the recognisers floor (1e-4 and up), far from underflow.
    """
    o = np.asarray(symbols, dtype=int)
    frame = np.ascontiguousarray(np.moveaxis(emission[:, :, o], 2, 0))[:, :, None, :]  # (T, C, 1, N)
    alpha = (startprob * frame[0, :, 0])[:, None, :]                                  # (C, 1, N)
    log_l = np.zeros(len(startprob))
    matmul = np.matmul
    with np.errstate(divide="ignore", invalid="ignore"):
        for t in range(1, len(o)):
            alpha = matmul(alpha, transmat)
            alpha *= frame[t]
            if t % RESCALE_EVERY == 0:
                scale = alpha.sum(axis=2)
                log_l += np.log(scale[:, 0])
                alpha /= scale[:, :, None]
        log_l += np.log(alpha.sum(axis=2)[:, 0])
    return np.where(np.isnan(log_l), -np.inf, log_l)
