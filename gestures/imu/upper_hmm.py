"""Upper HMM of seed 001 §2.2.3: a Bayesian filter over the sequence of commands.

The hidden state ``q_t`` is the command a user means with the t-th gesture; the observation
``O_t`` is the lower layer's (majority) decision for it.

* ``A`` (transition, eq. 9) is estimated from the context statistics of interaction sessions:
  how often one command follows another (a command is rarely repeated; a stop comes between
  forward and backward).
* ``B`` (emission, eq. 11) is the lower layer's confusion matrix ``P(decision j | command i)``
  measured on validation data (never on the data the lower layer was trained on, which would
  make it look better than it is).
* The forward filter eq. (13)-(14): ``α_0 = π`` (uniform), ``α_{t+1}(j) = b_j(O_{t+1}) Σ_i a_ij α_t(i)``,
  normalised at every step so that ``α_t`` is the posterior ``P(q_t | O_1..O_t)``; the decision is
  its maximum.
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator

from gestures.errors import GestureError, NotFittedError, UnknownCommandError

__all__ = ["UpperHMM", "transition_counts", "confusion_counts"]


def _check_sequence(seq, n: int, what: str) -> np.ndarray:
    s = np.asarray(seq)
    if s.ndim != 1:
        raise GestureError(f"{what} must be a 1-D sequence of command indices, got shape {s.shape}")
    if s.size and (not np.issubdtype(s.dtype, np.integer) or s.min() < 0 or s.max() >= n):
        bad = [v for v in s.tolist() if not (isinstance(v, int) and 0 <= v < n)]
        raise UnknownCommandError(f"{what} holds unknown command(s) {bad[:3]}; known indices are 0..{n - 1}")
    return s.astype(int)


def transition_counts(sequences, n: int) -> np.ndarray:
    """How often command j followed command i, over all sequences."""
    counts = np.zeros((n, n))
    for seq in sequences:
        s = _check_sequence(seq, n, "a context sequence")
        np.add.at(counts, (s[:-1], s[1:]), 1.0)
    return counts


def confusion_counts(true_sequences, observed_sequences, n: int) -> np.ndarray:
    """How often the lower layer decided j when the command was i."""
    counts = np.zeros((n, n))
    for t, o in zip(true_sequences, observed_sequences):
        t = _check_sequence(t, n, "a true sequence")
        o = _check_sequence(o, n, "an observed sequence")
        if len(t) != len(o):
            raise GestureError(f"true and observed sequences differ in length ({len(t)} vs {len(o)})")
        np.add.at(counts, (t, o), 1.0)
    return counts


class UpperHMM(BaseEstimator):
    """Command-sequence filter over lower-layer decisions (scikit-learn-like contract).

    ``X`` is a list of sequences of lower-layer decisions (command indices), ``y`` the list of
    the true command sequences.  ``smoothing`` is the Laplace pseudo-count added to every
    transition and confusion count so that no command becomes impossible (0.2 was chosen on
    a development population of simulated users, seed 99, never on the benchmark's).
    """

    def __init__(self, n_commands: int = 5, smoothing: float = 0.2):
        self.n_commands = n_commands
        self.smoothing = smoothing

    def fit(self, X, y, context=None) -> "UpperHMM":
        """``B`` from (X, y) -- validation decisions and truth; ``A`` from ``context`` (lists of
        true command sequences of interaction sessions; ``y`` when not given)."""
        n = self.n_commands
        if len(X) != len(y):
            raise GestureError(f"fit needs as many observed as true sequences, got {len(X)} and {len(y)}")
        context = y if context is None else context
        self.set_matrices(
            transition=transition_counts(context, n) + self.smoothing,
            emission=confusion_counts(y, X, n) + self.smoothing,
        )
        return self

    def set_matrices(self, transition: np.ndarray, emission: np.ndarray, startprob: np.ndarray | None = None) -> "UpperHMM":
        """Use given (unnormalised, non-negative) matrices; rows are normalised."""
        n = self.n_commands
        A = np.asarray(transition, dtype=float)
        B = np.asarray(emission, dtype=float)
        if A.shape != (n, n) or B.shape != (n, n) or (A < 0).any() or (B < 0).any():
            raise GestureError(f"transition and emission must be non-negative ({n}, {n}) matrices")
        if (A.sum(axis=1) <= 0).any() or (B.sum(axis=1) <= 0).any():
            raise GestureError("every row of the transition and emission matrices needs some mass")
        self.transmat_ = A / A.sum(axis=1, keepdims=True)
        self.emissionprob_ = B / B.sum(axis=1, keepdims=True)
        pi = np.full(n, 1.0 / n) if startprob is None else np.asarray(startprob, dtype=float)
        if pi.shape != (n,) or (pi < 0).any() or pi.sum() <= 0:
            raise GestureError(f"startprob must be a non-negative vector of length {n}")
        self.startprob_ = pi / pi.sum()  # eq. (14): uniform by default
        self.reset()
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "transmat_"):
            raise NotFittedError("the upper HMM is not fitted; call fit() or load a model")

    # -- streaming -----------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the session: the posterior returns to ``α_0 = π``."""
        self.alpha_ = self.startprob_.copy()

    def update(self, observation: int) -> np.ndarray:
        """One step of eq. (13): the posterior over commands after ``observation``."""
        self._check_fitted()
        o = _check_sequence([observation], self.n_commands, "an observation")[0]
        alpha = self.emissionprob_[:, o] * (self.alpha_ @ self.transmat_)
        self.alpha_ = alpha / alpha.sum()
        return self.alpha_.copy()

    # -- batch ---------------------------------------------------------------------------
    def filter(self, observations) -> np.ndarray:
        """(T, n) posteriors of one sequence, from a fresh ``α_0``."""
        self._check_fitted()
        obs = _check_sequence(observations, self.n_commands, "an observed sequence")
        saved = self.alpha_
        self.reset()
        out = np.array([self.update(int(o)) for o in obs]).reshape(len(obs), self.n_commands)
        self.alpha_ = saved
        return out

    def predict_proba(self, X) -> list[np.ndarray]:
        return [self.filter(seq) for seq in X]

    def predict(self, X) -> list[np.ndarray]:
        return [np.argmax(p, axis=1) if len(p) else np.zeros(0, dtype=int) for p in self.predict_proba(X)]

    def score(self, X, y) -> float:
        """Accuracy over all gestures of all sequences."""
        pred = np.concatenate([np.asarray(p) for p in self.predict(X)])
        true = np.concatenate([np.asarray(t) for t in y])
        return float(np.mean(pred == true))
