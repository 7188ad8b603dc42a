"""The scaled forward algorithm of discrete HMMs, for several models at once.

Every discrete-HMM recogniser of therblig (the glove library's gesture HMMs, the IMU lower
layer, the seed-003 banded HMMs, the generic discrete HMM) scores a record with this one
function: ``log P(O | λ_c)`` for every model ``c`` of a set in one pass over the record, so a
record is read once whatever the number of gestures.  Rabiner's scaling keeps the lattice in
range; ``tests/test_hmm_forward.py`` checks the result against hmmlearn's public ``score``.
:func:`forward_log_likelihoods` does the same for many records of one length at once (the
windows of a segment, a batch of resampled gestures): one array operation per time step for
the whole batch instead of one per record, which is what makes a short record cheap to score.
(The online update of the glove library needs the whole lattice and hmmlearn's exact summation
order: that is :mod:`gestures.hals.forward`.)

:func:`forward_log_likelihood_pairwise` gives the same log-likelihoods (to rounding) by another
route for recognisers with few states and a short record to score at once (the glove library:
5 states, one segment of ~150 samples): the forward sum is ``pi e_0 M_1 ... M_{T-1} 1`` with
``M_t = U diag(e_t)``, and the matrix product is taken pairwise, ``log2 T`` vectorised steps
instead of ``T`` Python-level ones.  That does ``N`` times more arithmetic, so it pays only
while ``N`` is small; the sequential pass stays the one for long streams and many states.
"""

from __future__ import annotations

import numpy as np

__all__ = ["forward_log_likelihood", "forward_log_likelihoods", "forward_log_likelihoods_any_length",
           "forward_log_likelihood_pairwise"]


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


#: records x time x models x states of one batch step of :func:`forward_log_likelihoods` (memory)
_BATCH_CELLS = 2_000_000


def forward_log_likelihoods(symbols: np.ndarray, startprob: np.ndarray, transmat: np.ndarray,
                            emission: np.ndarray) -> np.ndarray:
    """:func:`forward_log_likelihood` of many records of one length at once.

    ``symbols`` (B, T) 0-based, one record per row; the models as there; returns (B, C).  The
    recursion, the rescaling steps and the sums are those of the single-record function, so
    each row agrees with it to rounding (``tests/test_hmm_forward.py``)."""
    o = np.asarray(symbols, dtype=int)
    if o.ndim != 2:
        raise ValueError(f"symbols must be a (records, time) array, got shape {o.shape}")
    B, T = o.shape
    C, N = startprob.shape
    if B == 0:
        return np.zeros((0, C))
    per_record = max(1, T * C * N)
    chunk = max(1, _BATCH_CELLS // per_record)
    if B > chunk:
        return np.concatenate([forward_log_likelihoods(o[i:i + chunk], startprob, transmat, emission)
                               for i in range(0, B, chunk)])
    by_symbol = np.ascontiguousarray(np.moveaxis(emission, 2, 0))                  # (M, C, N)
    # (T, C, B, N): per time step and model one (records x states) matrix, so that each step is
    # C matrix products (B x N) @ (N x N) rather than B x C tiny ones
    frame = np.ascontiguousarray(by_symbol[o.T].transpose(0, 2, 1, 3))
    alpha = startprob[:, None, :] * frame[0]                                        # (C, B, N)
    log_l = np.zeros((C, B))
    matmul = np.matmul
    with np.errstate(divide="ignore", invalid="ignore"):
        for t in range(1, T):
            alpha = matmul(alpha, transmat)
            alpha *= frame[t]
            if t % RESCALE_EVERY == 0:
                scale = alpha.sum(axis=2)
                log_l += np.log(scale)
                alpha /= scale[:, :, None]
        log_l += np.log(alpha.sum(axis=2))
    log_l = log_l.T
    return np.where(np.isnan(log_l), -np.inf, log_l)


def forward_log_likelihoods_any_length(sequences, startprob: np.ndarray, transmat: np.ndarray,
                                       emission: np.ndarray) -> np.ndarray:
    """:func:`forward_log_likelihoods` of records of any lengths: the records of each length
    are one batch.  ``sequences`` a list of 1-D symbol arrays; returns (len(sequences), C), in
    their order."""
    out = np.empty((len(sequences), len(startprob)))
    lengths = np.array([len(o) for o in sequences])
    for T in np.unique(lengths):
        rows = np.flatnonzero(lengths == T)
        out[rows] = forward_log_likelihoods(np.stack([sequences[i] for i in rows]), startprob, transmat, emission)
    return out


def forward_log_likelihood_pairwise(symbols: np.ndarray, startprob: np.ndarray, transmat: np.ndarray,
                                    emission: np.ndarray) -> np.ndarray:
    """:func:`forward_log_likelihood` (same arguments, same result to rounding) by a pairwise
    product of the per-step matrices ``M_t[c] = U_c diag(e_t[c])`` (see the module).

    Each pair product is rescaled every second level by its largest entry (a product of four
    rescaled factors cannot underflow: the recognisers floor their emissions); a record
    impossible under a model scores ``-inf`` for it alone.  Each model's result is bit for bit
    the same whether it is scored alone or with others."""
    o = np.asarray(symbols, dtype=np.intp)
    e = np.ascontiguousarray(emission[:, :, o].transpose(2, 0, 1))        # (T, C, N)
    alpha = startprob * e[0]                                             # (C, N)
    log_l = np.zeros(len(startprob))
    with np.errstate(divide="ignore", invalid="ignore"):
        if len(o) > 1:
            m = transmat * e[1:, :, None, :]                                 # (T-1, C, N, N)
            level = 0
            while len(m) > 1:
                if len(m) % 2:
                    m = np.concatenate([np.matmul(m[0:-1:2], m[1::2]), m[-1:]])
                else:
                    m = np.matmul(m[0::2], m[1::2])
                level += 1
                if level % 2 == 0 or len(m) == 1:
                    scale = m.reshape(len(m), m.shape[1], -1).max(axis=2)     # (K, C)
                    # Summed along contiguous rows, so a model's value does not depend on
                    # which other models are scored with it (the bits, not only the value).
                    log_l += np.ascontiguousarray(np.log(scale).T).sum(axis=1)
                    m /= scale[:, :, None, None]
            alpha = np.matmul(alpha[:, None, :], m[0])[:, 0, :]
        log_l += np.log(alpha.sum(axis=1))
    return np.where(np.isnan(log_l), -np.inf, log_l)
