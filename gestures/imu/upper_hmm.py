"""Upper HMM of seed 001 §2.2.3: a Bayesian filter over the sequence of commands.

The hidden state ``q_t`` is the command a user means with the t-th gesture; the observation
``O_t`` is what the lower layer said about it.

* ``A`` (transition, eq. 9) is estimated from the context statistics of interaction sessions:
  how often one command follows another (a command is rarely repeated; a stop comes between
  forward and backward).
* ``B`` (emission, eq. 11) is the lower layer's confusion matrix ``P(decision j | command i)``
  measured on data the lower layer was not trained on (out-of-fold and validation sessions).
* The forward filter eq. (13)-(14): ``α_0 = π`` (uniform), ``α_{t+1}(j) = b_j(O_{t+1}) Σ_i a_ij α_t(i)``,
  normalised at every step so that ``α_t`` is the posterior ``P(q_t | O_1..O_t)``; the decision is
  its maximum.

What ``b_j(O_t)`` is depends on ``evidence``:

* ``"decision"`` -- the paper's reading: ``O_t`` is the lower layer's majority decision ``o`` and
  ``b_j(O_t) = B[j, o]``.  The filter then cannot tell a confident decision from a near tie.
* ``"soft"`` (default) -- ``O_t`` is everything the lower layer computed for the segment: its
  per-frame log-likelihood under each gesture HMM, ``s`` (mean over the windows), and its
  decision ``o``.  eq. (13) only needs ``b_j(O_t)`` up to a factor common to all ``j``, so we use
  the calibrated posterior of the lower layer under a uniform prior,

      b_j(O_t) ∝ (1 - ε) softmax(τ s)_j + ε B[j, o] / Σ_k B[k, o],

  a standard HMM-filter observation model (soft evidence).  The temperature ``τ`` turns the
  HMMs' over-confident scores (overlapping windows are not independent) into probabilities;
  the share ``ε`` is for segments on which the lower layer is confidently wrong (a cut or a
  sloppy gesture) and falls back on the paper's confusion matrix.  ``τ`` and ``ε`` are fitted
  (maximum a posteriori, see :class:`UpperHMM`) to the true commands of the same held-out
  evidence as ``B``.  With
  ``ε = 1`` the soft filter is the paper's.  A repeat the lower layer is sure of survives the
  low repeat probability of ``A``; a near tie is settled by context.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize
from scipy.special import expit, logsumexp
from sklearn.base import BaseEstimator

from gestures.errors import GestureError, NotFittedError, UnknownCommandError

__all__ = ["UpperHMM", "CommandFilter", "transition_counts", "confusion_counts", "EVIDENCE_KINDS"]

EVIDENCE_KINDS = ("soft", "decision")


def _check_sequence(seq, n: int, what: str) -> np.ndarray:
    s = np.asarray(seq)
    if s.ndim != 1:
        raise GestureError(f"{what} must be a 1-D sequence of command indices, got shape {s.shape}")
    if s.size and (not np.issubdtype(s.dtype, np.integer) or s.min() < 0 or s.max() >= n):
        bad = [v for v in s.tolist() if not (isinstance(v, int) and 0 <= v < n)]
        raise UnknownCommandError(f"{what} holds unknown command(s) {bad[:3]}; known indices are 0..{n - 1}")
    return s.astype(int)


def _check_scores(scores, n: int, length: int, what: str) -> np.ndarray:
    s = np.asarray(scores, dtype=float)
    if s.shape != (length, n):
        raise GestureError(f"{what} must be an array ({length}, {n}) of lower-layer log-likelihoods, got {s.shape}")
    if not np.all(np.isfinite(s)):
        raise GestureError(f"{what} holds NaN or infinite log-likelihoods")
    return s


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
    """Command-sequence filter over lower-layer evidence (scikit-learn-like contract).

    ``X`` is a list of sequences of lower-layer decisions (command indices), ``y`` the list of
    the true command sequences, ``scores`` (soft evidence only) the matching list of (T, n)
    arrays of the lower layer's per-frame log-likelihoods.  ``smoothing`` is the Laplace
    pseudo-count added to every transition and confusion count so that no command becomes
    impossible (0.2 was chosen on a development population of simulated users, seed 99).

    ``τ`` and ``ε`` are maximum a posteriori, not maximum likelihood: with held-out evidence
    that holds no error at all the likelihood keeps rising as ``τ → ∞``, ``ε → 0`` (a filter
    that trusts the lower layer blindly; seen once, τ ≈ 3e18).  ``temperature_prior`` =
    (median, standard deviation of ``ln τ``) is a log-normal prior, ``mix_prior`` = (a, b) a
    Beta prior on ``ε`` (a - 1 = one pseudo-error, mean 0.2).  Both are wide (ln-sd 2: a factor
    7 either way), centred on what held-out evidence gave on development populations (τ 4-16,
    ε 0.05-0.33).  On development populations 5, 7, 11, 99 they changed no fit with errors by
    more than one test gesture and kept every fit without errors finite (τ 22-195).
    """

    def __init__(self, n_commands: int = 5, smoothing: float = 0.2, evidence: str = "soft",
                 temperature_prior: tuple[float, float] = (7.0, 2.0), mix_prior: tuple[float, float] = (2.0, 8.0)):
        self.n_commands = n_commands
        self.smoothing = smoothing
        self.evidence = evidence
        self.temperature_prior = temperature_prior
        self.mix_prior = mix_prior

    def fit(self, X, y, context=None, scores=None) -> "UpperHMM":
        """``B`` (and for soft evidence ``τ``, ``ε``) from held-out (X, y[, scores]); ``A`` from
        ``context`` (lists of true command sequences of interaction sessions; ``y`` when not given)."""
        n = self.n_commands
        if self.evidence not in EVIDENCE_KINDS:
            raise GestureError(f"evidence must be one of {EVIDENCE_KINDS}, got {self.evidence!r}")
        if len(X) != len(y):
            raise GestureError(f"fit needs as many observed as true sequences, got {len(X)} and {len(y)}")
        context = y if context is None else context
        if self.evidence == "soft":  # every check before anything is learnt: bad input changes nothing
            self._check_priors()
            if scores is None or len(scores) != len(y):
                raise GestureError("soft evidence needs the lower layer's scores of every held-out sequence")
            S = [_check_scores(s, n, len(t), "a score sequence") for s, t in zip(scores, y)]
        self.set_matrices(
            transition=transition_counts(context, n) + self.smoothing,
            emission=confusion_counts(y, X, n) + self.smoothing,
        )
        if self.evidence == "soft":
            self.set_calibration(*self._fit_calibration(np.vstack(S) if S else np.zeros((0, n)),
                                                        np.concatenate([np.asarray(o, int) for o in X]),
                                                        np.concatenate([np.asarray(t, int) for t in y])))
        return self

    def _fit_calibration(self, S: np.ndarray, decisions: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
        """Maximum a posteriori ``(τ, ε)`` of the true commands (ln τ and logit ε unconstrained)."""
        if len(truth) == 0:
            return 1.0, 1.0  # no held-out evidence: fall back on the confusion matrix alone
        (median, sd), (a, b) = self._check_priors()
        hard = self._decision_posterior(decisions)

        def nll(p):
            eps = expit(p[1])
            prior = 0.5 * ((p[0] - np.log(median)) / sd) ** 2 - (a - 1) * np.log(eps) - (b - 1) * np.log1p(-eps)
            return prior - np.log(self._mix(S, hard, np.exp(p[0]), eps)[np.arange(len(truth)), truth]).sum()

        # the posterior can have two modes (trust the scores, or the confusion matrix): start
        # from the best point of a coarse grid, not from a fixed guess
        grid = [[np.log(t), np.log(e / (1.0 - e))] for t in (0.3, 1.0, 3.0, 10.0, 30.0, 100.0) for e in (0.03, 0.1, 0.3, 0.7)]
        start = min(grid, key=nll)
        res = minimize(nll, start, method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-6, "maxiter": 2000})
        return float(np.exp(res.x[0])), float(expit(res.x[1]))

    def _check_priors(self) -> tuple[tuple[float, float], tuple[float, float]]:
        try:
            (median, sd), (a, b) = (tuple(float(v) for v in self.temperature_prior),
                                    tuple(float(v) for v in self.mix_prior))
        except (TypeError, ValueError):
            median = sd = a = b = float("nan")
        if not (median > 0 and sd > 0 and a >= 1 and b >= 1):
            raise GestureError(f"need temperature_prior (median > 0, sd > 0) and mix_prior (a, b >= 1), "
                               f"got {self.temperature_prior} and {self.mix_prior}")
        return (median, sd), (a, b)

    def _decision_posterior(self, decisions: np.ndarray) -> np.ndarray:
        """(T, n) ``P(command | decision)`` under a uniform prior: normalised columns of ``B``."""
        cols = self.emissionprob_[:, np.asarray(decisions, int)].T
        return cols / cols.sum(axis=1, keepdims=True)

    @staticmethod
    def _mix(S: np.ndarray, hard: np.ndarray, tau: float, eps: float) -> np.ndarray:
        z = tau * S
        return (1.0 - eps) * np.exp(z - logsumexp(z, axis=1, keepdims=True)) + eps * hard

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
        if not hasattr(self, "temperature_"):
            self.temperature_, self.mix_ = 1.0, 1.0
        return self

    def restore(self, transition: np.ndarray, emission: np.ndarray, startprob: np.ndarray) -> "UpperHMM":
        """Take saved, already normalised matrices exactly as they are (no renormalisation, so a
        loaded model predicts bit for bit as the saved one); rows must sum to 1."""
        n = self.n_commands
        mats = [np.asarray(m, dtype=float) for m in (transition, emission, startprob)]
        if mats[0].shape != (n, n) or mats[1].shape != (n, n) or mats[2].shape != (n,):
            raise GestureError(f"transition and emission must be ({n}, {n}) and startprob ({n},)")
        for m in mats:
            if not np.all(np.isfinite(m)) or (m < 0).any() or not np.allclose(m.sum(axis=-1), 1.0, atol=1e-9):
                raise GestureError("saved upper-HMM matrices must be non-negative with rows summing to 1")
        self.transmat_, self.emissionprob_, self.startprob_ = mats
        if not hasattr(self, "temperature_"):
            self.temperature_, self.mix_ = 1.0, 1.0
        return self

    def set_calibration(self, temperature: float, mix: float) -> "UpperHMM":
        """Use a given soft-evidence temperature ``τ > 0`` and confusion-matrix share ``0 <= ε <= 1``."""
        if not (np.isfinite(temperature) and temperature > 0.0 and 0.0 <= mix <= 1.0):
            raise GestureError(f"need temperature > 0 and 0 <= mix <= 1, got {temperature} and {mix}")
        self.temperature_, self.mix_ = float(temperature), float(mix)
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "transmat_"):
            raise NotFittedError("the upper HMM is not fitted; call fit() or load a model")

    def observation_likelihood(self, decision: int, score=None) -> np.ndarray:
        """``b_j(O_t)`` for every command ``j`` (up to a common factor), see the module docstring."""
        self._check_fitted()
        o = _check_sequence([decision], self.n_commands, "an observation")
        if self.evidence == "decision":
            return self.emissionprob_[:, o[0]].copy()
        if score is None:
            raise GestureError("soft evidence needs the lower layer's scores with the decision")
        s = _check_scores(np.atleast_2d(score), self.n_commands, 1, "a score")
        return self._mix(s, self._decision_posterior(o), self.temperature_, self.mix_)[0]

    # -- one step of the filter ----------------------------------------------------------
    def step(self, belief: np.ndarray, observation: int, score=None) -> np.ndarray:
        """One step of eq. (13): the posterior over commands after ``belief`` (the previous
        posterior, ``α_t``) and the lower layer's decision ``observation`` (and, for soft evidence,
        its (n,) per-frame log-likelihoods).  The model is not changed: the belief belongs to the
        stream (see :class:`CommandFilter`)."""
        b = self.observation_likelihood(observation, score)
        alpha = b * (np.asarray(belief) @ self.transmat_)
        return alpha / alpha.sum()

    # -- batch ---------------------------------------------------------------------------
    def filter(self, observations, scores=None) -> np.ndarray:
        """(T, n) posteriors of one sequence, from a fresh ``α_0``."""
        self._check_fitted()
        obs = _check_sequence(observations, self.n_commands, "an observed sequence")
        if self.evidence == "soft":
            if scores is None:
                raise GestureError("soft evidence needs the lower layer's scores with the decisions")
            sc = _check_scores(scores, self.n_commands, len(obs), "a score sequence")
        else:
            sc = [None] * len(obs)
        stream = CommandFilter(self)
        return np.array([stream.update(int(o), s) for o, s in zip(obs, sc)]).reshape(len(obs), self.n_commands)

    def predict_proba(self, X, scores=None) -> list[np.ndarray]:
        scores = [None] * len(X) if scores is None else scores
        return [self.filter(seq, s) for seq, s in zip(X, scores)]

    def predict(self, X, scores=None) -> list[np.ndarray]:
        return [np.argmax(p, axis=1) if len(p) else np.zeros(0, dtype=int) for p in self.predict_proba(X, scores)]

    def score(self, X, y, scores=None) -> float:
        """Accuracy over all gestures of all sequences."""
        pred = np.concatenate([np.asarray(p) for p in self.predict(X, scores)])
        true = np.concatenate([np.asarray(t) for t in y])
        return float(np.mean(pred == true))


class CommandFilter:
    """The upper HMM's belief over one stream of commands: the filter's state, kept apart from
    the (shared, read-only) :class:`UpperHMM` so one trained model can serve many streams."""

    def __init__(self, hmm: UpperHMM):
        hmm._check_fitted()
        self.hmm = hmm
        self.reset()

    def reset(self) -> None:
        """Forget the session: the belief returns to ``α_0 = π``."""
        self.belief = self.hmm.startprob_.copy()

    def update(self, observation: int, score=None) -> np.ndarray:
        """The posterior after one more lower-layer observation (a copy)."""
        self.belief = self.hmm.step(self.belief, observation, score)
        return self.belief.copy()
