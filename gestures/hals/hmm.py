"""One discrete HMM per gesture (seed 000 §2.3.2): banded initialisation, Baum-Welch, forward.

lambda_g = {SQ, SE, U, V, pi}: 5 states, the full tag alphabet SE, transition matrix U,
emission matrix V, initial distribution pi.  U starts as the symmetric tridiagonal matrix of
§2.3.2 (main, upper and lower diagonals non-null, rows summing to 1; zeros stay zero under
Baum-Welch).  V starts from the tags seen in successive fifths of the training records (state s
<-> s-th fifth), which breaks the symmetry between states.  After training, V is floored at
``emission_floor`` and renormalised, so a tag never seen in training costs a bounded penalty
instead of -inf.  Training uses hmmlearn's CategoricalHMM with ``n_features`` = alphabet size;
scoring is the one scaled forward pass of :mod:`gestures.hmm_forward`, all gestures of a
library at once (hmmlearn's public ``score`` validates its model on every call, which costs
more than the recursion itself; a test checks the two agree).  The online update needs the forward and backward
lattices, which hmmlearn does not expose publicly: :mod:`gestures.hals.forward` computes them
(the same arithmetic, checked against hmmlearn's ``score`` and posteriors by a test).

Neighbouring tags: eq. (7) tags are mixed-radix numbers of ordered cluster indices, so two tags
one digit apart are neighbouring values of one feature.  The trained V gives each tag a share
``neighbour_weight`` of the mean of its neighbours' probability (``neighbour_smoothing``): a
feature that crossed a cluster boundary since training (another day, a recalibrated glove)
then costs little, while a tag far from everything the gesture emits still costs the floor.
Without it the gesture that sweeps a feature's whole range absorbs every shifted record.
Only the offline-trained V is smoothed: the online update (eq. (10)-(11)) blends in records of
the current day as they are, so this tolerance fades as the library adapts to the day (on
development users, smoothing the record estimates too kept the CI 0.03-0.05 lower).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hmmlearn.hmm import CategoricalHMM

from gestures.hmm_forward import forward_log_likelihood_pairwise


@dataclass
class GestureHMM:
    """The trained parameters of one gesture set lambda_g (symbols 0-based)."""

    startprob: np.ndarray   # pi, (S,)
    transmat: np.ndarray    # U, (S, S)
    emissionprob: np.ndarray  # V, (S, n_symbols)

    @property
    def n_states(self) -> int:
        return len(self.startprob)

    def log_likelihood(self, symbols: np.ndarray) -> float:
        """log P(E | lambda_g) by the scaled forward algorithm (:mod:`gestures.hmm_forward`), the
        same function and so the same bits as :meth:`GestureLibrary.log_likelihoods` (the online
        update's ``gain`` reward subtracts the two)."""
        symbols = np.asarray(symbols, dtype=np.int64).reshape(-1)
        return float(forward_log_likelihood_pairwise(symbols, self.startprob[None], self.transmat[None],
                                            self.emissionprob[None])[0])

    def copy(self) -> "GestureHMM":
        return GestureHMM(self.startprob.copy(), self.transmat.copy(), self.emissionprob.copy())


def banded_transmat(n_states: int, off_diagonal: float = 0.25) -> np.ndarray:
    """Symmetric tridiagonal, doubly stochastic: diag 1 - 2a inside, 1 - a at the ends."""
    u = np.zeros((n_states, n_states))
    for s in range(n_states):
        if s > 0:
            u[s, s - 1] = off_diagonal
        if s < n_states - 1:
            u[s, s + 1] = off_diagonal
        u[s, s] = 1.0 - u[s].sum()
    return u


def floor_emissions(v: np.ndarray, floor: float) -> np.ndarray:
    """Rows of V floored at ``floor`` and renormalised to sum to 1."""
    v = np.maximum(v, floor)
    return v / v.sum(axis=1, keepdims=True)


def neighbour_smoothing(v: np.ndarray, counts, weight: float) -> np.ndarray:
    """(1 - w) V + w x mean of V over the tags one cluster away in one feature.

    Tags are mixed-radix numbers of ordered cluster indices (eq. (7)); the tags one digit
    apart are the neighbouring values of one feature (Fig. 6).  A record whose feature drifted
    across a cluster boundary (another day, a recalibrated glove) then still scores like its
    gesture instead of paying the floor on every sample.
    """
    if weight <= 0.0:
        return v
    counts = np.asarray(counts, dtype=np.int64)
    shape = tuple(int(c) for c in counts[::-1])          # digit of feature 1 varies fastest
    cube = v.reshape((v.shape[0],) + shape)
    total = np.zeros_like(cube)
    n = np.zeros(shape)
    for axis in range(1, cube.ndim):
        for step in (-1, 1):
            shifted = np.zeros_like(cube)
            ones = np.zeros(shape)
            src = [slice(None)] * cube.ndim
            dst = [slice(None)] * cube.ndim
            if step == 1:
                src[axis], dst[axis] = slice(0, -1), slice(1, None)
            else:
                src[axis], dst[axis] = slice(1, None), slice(0, -1)
            shifted[tuple(dst)] = cube[tuple(src)]
            ones[tuple(dst[1:])] = 1.0
            total += shifted
            n += ones
    neighbours = total / np.maximum(n, 1.0)
    out = ((1.0 - weight) * cube + weight * neighbours).reshape(v.shape)
    return out / np.maximum(out.sum(axis=1, keepdims=True), 1e-300)


def _initial_emissions(seqs: list[np.ndarray], n_states: int, n_symbols: int,
                       floor: float) -> np.ndarray:
    counts = np.full((n_states, n_symbols), floor)
    for s in seqs:
        part = np.minimum((np.arange(len(s)) * n_states) // len(s), n_states - 1)
        np.add.at(counts, (part, s), 1.0)
    return counts / counts.sum(axis=1, keepdims=True)


def train_hmm(seqs: list[np.ndarray], n_symbols: int, n_states: int = 5, n_iter: int = 25,
              emission_floor: float = 1e-4, random_state: int | None = 0,
              counts=None, neighbour_weight: float = 0.0) -> GestureHMM:
    """Baum-Welch on the 0-based tag sequences of one gesture.

    ``counts`` (clusters per feature) and ``neighbour_weight`` smooth the trained V towards
    neighbouring tags (:func:`neighbour_smoothing`) before the floor.
    """
    model = CategoricalHMM(n_components=n_states, n_features=n_symbols, n_iter=n_iter,
                           tol=1e-3, params="ste", init_params="", random_state=random_state,
                           implementation="scaling")
    start = np.full(n_states, 0.1 / max(n_states - 1, 1))
    start[0] = 0.9
    model.startprob_ = start / start.sum()
    model.transmat_ = banded_transmat(n_states)
    model.emissionprob_ = _initial_emissions(seqs, n_states, n_symbols, emission_floor)
    x = np.concatenate(seqs)[:, None]
    model.fit(x, lengths=[len(s) for s in seqs])
    start, u, v = repair(model.startprob_, model.transmat_, model.emissionprob_,
                         emission_floor, n_states)
    if counts is not None and neighbour_weight > 0.0:
        v = floor_emissions(neighbour_smoothing(v, counts, neighbour_weight), emission_floor)
    return GestureHMM(start, u, v)


def repair(startprob, transmat, emissionprob, emission_floor: float, n_states: int):
    """Normalise the parameters; a state Baum-Welch never visited keeps its banded row."""
    start = np.nan_to_num(np.asarray(startprob, dtype=float))
    start = start / start.sum() if start.sum() > 0 else np.full(n_states, 1.0 / n_states)
    u = np.nan_to_num(np.asarray(transmat, dtype=float))
    band = banded_transmat(n_states)
    rows = u.sum(axis=1)
    u[rows <= 0] = band[rows <= 0]
    u = u / u.sum(axis=1, keepdims=True)
    v = np.nan_to_num(np.asarray(emissionprob, dtype=float))
    return start, u, floor_emissions(v, emission_floor)
