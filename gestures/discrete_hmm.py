"""Discrete HMMs over K-means symbols: one banded left-right (or ergodic) HMM per gesture.

The pipeline of seed 003 §III.C, usable on any sensor's ``(T, D)`` sequences:

1. each channel is standardised with the training frames' mean and spread (so that no channel
   dominates the distances below by its unit alone);
2. optionally every sequence is resampled to ``resample_to`` frames by seed 003's Algorithm 1
   (:func:`resample_sequence`);
3. the frames are quantised to ``n_symbols`` symbols by K-means fitted on the training frames;
4. one discrete HMM per class (hmmlearn ``CategoricalHMM``, ``n_features`` set to the whole
   alphabet so that a symbol unseen in one class's training data still has a probability) is
   trained by Baum-Welch, and a sequence is given the class whose HMM explains it best.

Left-right banded topology: a state moves only to itself or to one of the next ``band - 1``
states; the start is state 0.  Baum-Welch re-estimates transitions in proportion to expected
counts, so a transition that starts at zero stays zero and the band survives training.
Emission probabilities are floored at ``emission_floor`` after training (then renormalised), so
a symbol a class never emitted in training costs a lot but not minus infinity.
"""

from __future__ import annotations

import logging
import warnings

import numpy as np
from sklearn.cluster import KMeans

from gestures.base import SequenceRecogniser
from gestures.errors import TrainingDataError
from gestures.hmm_forward import forward_log_likelihoods_any_length

__all__ = ["DiscreteHMMRecogniser", "resample_sequence", "banded_transitions"]


def resample_sequence(features: np.ndarray, T: int, eps: float = 0.0) -> np.ndarray:
    """Seed 003 Algorithm 1: drop near-duplicate frames, then take ``T`` evenly spaced frames.

    A frame whose Euclidean distance to the last kept frame is at most ``eps`` is deleted
    (steps 2-6; the scan computes the distance between successive vectors).  The ``N'`` frames
    left are then sampled every ``d' = N'/T`` frames (steps 8-10).  Reading chosen: step 8's
    "average distance ``D' = N'/T``" is a step in frame index, and a fractional position is
    interpolated linearly between its two neighbours, so that ``T`` larger than ``N'`` works too.
    A sequence of a single kept frame is repeated ``T`` times.
    """
    f = np.asarray(features, dtype=float)
    if T < 1:
        raise TrainingDataError(f"resampling length T must be at least 1, got {T}")
    if eps > 0 and len(f) > 1:
        keep = [0]
        for i in range(1, len(f)):
            if np.linalg.norm(f[i] - f[keep[-1]]) > eps:
                keep.append(i)
        f = f[keep]
    n = len(f)
    if n == 1:
        return np.repeat(f, T, axis=0)
    pos = np.linspace(0.0, n - 1.0, T)
    lo = np.floor(pos).astype(int)
    hi = np.minimum(lo + 1, n - 1)
    w = (pos - lo)[:, None]
    return (1.0 - w) * f[lo] + w * f[hi]


def _nearest(z: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Index of the nearest K-means centre of every frame (what ``KMeans.predict`` answers,
    without its per-call overhead)."""
    d = (z * z).sum(axis=1)[:, None] - 2.0 * z @ centres.T + (centres * centres).sum(axis=1)[None, :]
    return np.argmin(d, axis=1)


def banded_transitions(n_states: int, band: int) -> np.ndarray:
    """Left-right banded transition matrix: state i goes to i .. i+band-1 with equal weight."""
    A = np.zeros((n_states, n_states))
    for i in range(n_states):
        j = np.arange(i, min(n_states, i + max(1, band)))
        A[i, j] = 1.0 / len(j)
    return A


class DiscreteHMMRecogniser(SequenceRecogniser):
    """One discrete HMM per class over K-means symbols of standardised frames.

    Parameters
    ----------
    n_states: hidden states per class HMM.
    n_symbols: size of the K-means alphabet (seed 003 uses 12).
    topology: ``"left-right"`` (banded, seed 003) or ``"ergodic"``.
    band: for left-right: a state reaches itself and the next ``band - 1`` states.
    resample_to: if set, Algorithm 1 resamples every sequence to this many frames (seed 003:
        T = 60); ``None`` keeps each sequence's own length.
    resample_eps: Algorithm 1's deletion threshold, in (standardised) channel units.
    n_iter: Baum-Welch iterations.
    emission_floor: smallest emission probability after training.
    standardise: scale every channel by its training spread before K-means (``False``: channels
        already share one unit, as Laban features in body lengths and radians do; standardising
        would blow a nearly constant channel's noise up to the weight of an informative one).
    random_state: seed of K-means and of the HMMs' initial emissions.
    """

    def __init__(self, n_states: int = 8, n_symbols: int = 12, topology: str = "left-right", band: int = 3,
                 resample_to: int | None = 60, resample_eps: float = 0.0, n_iter: int = 20,
                 emission_floor: float = 1e-3, standardise: bool = True, random_state: int = 0):
        self.n_states = n_states
        self.n_symbols = n_symbols
        self.topology = topology
        self.band = band
        self.resample_to = resample_to
        self.resample_eps = resample_eps
        self.n_iter = n_iter
        self.emission_floor = emission_floor
        self.standardise = standardise
        self.random_state = random_state

    # -- learning ---------------------------------------------------------------------------
    def _check_params(self) -> None:
        if self.topology not in ("left-right", "ergodic"):
            raise TrainingDataError(f"topology must be 'left-right' or 'ergodic', got {self.topology!r}")
        for name in ("n_states", "n_symbols", "band", "n_iter"):
            if int(getattr(self, name)) < 1:
                raise TrainingDataError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.resample_to is not None and int(self.resample_to) < 1:
            raise TrainingDataError(f"resample_to must be None or at least 1, got {self.resample_to}")
        if not 0.0 < self.emission_floor < 1.0 / self.n_symbols:
            raise TrainingDataError(f"emission_floor must lie in (0, 1/n_symbols), got {self.emission_floor}")

    def _symbols(self, sequences, mean, scale, kmeans) -> list[np.ndarray]:
        zs = [(s - mean) / scale for s in sequences]
        if self.resample_to is not None:
            zs = [resample_sequence(z, int(self.resample_to), self.resample_eps) for z in zs]
        # every frame of every sequence against the codebook at once, then split per sequence
        symbols = _nearest(np.concatenate(zs), kmeans.cluster_centers_)
        return np.split(symbols, np.cumsum([len(z) for z in zs])[:-1])

    def _fit(self, sequences, y_index) -> None:
        from hmmlearn.hmm import CategoricalHMM

        self._check_params()
        frames = np.concatenate(sequences)
        mean = frames.mean(axis=0)
        if self.standardise:
            scale = frames.std(axis=0)
            scale[scale < 1e-12] = 1.0  # a constant channel carries no information; leave it at 0
        else:
            scale = np.ones(frames.shape[1])
        z_seqs = [(s - mean) / scale for s in sequences]
        if self.resample_to is not None:
            z_seqs = [resample_sequence(z, int(self.resample_to), self.resample_eps) for z in z_seqs]
        z_all = np.concatenate(z_seqs)
        n_distinct = len(np.unique(np.round(z_all, 9), axis=0))
        k = min(int(self.n_symbols), n_distinct)  # fewer distinct frames than symbols: smaller alphabet
        kmeans = KMeans(n_clusters=k, n_init=3, random_state=self.random_state).fit(z_all)
        symbols = [_nearest(z, kmeans.cluster_centers_) for z in z_seqs]
        rng = np.random.default_rng(self.random_state)
        S = int(self.n_states)
        models = []
        logging.getLogger("hmmlearn").setLevel(logging.ERROR)
        for c in range(int(y_index.max()) + 1):
            obs = [symbols[i] for i in np.flatnonzero(y_index == c)]
            counts = np.bincount(np.concatenate(obs), minlength=k) + 1.0
            m = CategoricalHMM(n_components=S, n_features=k, n_iter=int(self.n_iter), tol=1e-3,
                               init_params="", params="te" if self.topology == "left-right" else "ste",
                               implementation="scaling", random_state=self.random_state)
            if self.topology == "left-right":
                m.startprob_ = np.eye(S)[0]
                m.transmat_ = banded_transitions(S, int(self.band))
            else:
                m.startprob_ = np.full(S, 1.0 / S)
                m.transmat_ = np.full((S, S), 1.0 / S)
            # segmental start: state s emits what the s-th of S equal slices of each sequence holds
            # (plus one count of every symbol and a small perturbation to break ties)
            B = np.ones((S, k))
            for o in obs:
                parts = np.minimum((np.arange(len(o)) * S) // len(o), S - 1)
                np.add.at(B, (parts, o), 1.0)
            if self.topology == "ergodic":
                B = B + counts[None, :]
            B = B * rng.uniform(0.9, 1.1, size=(S, k))
            m.emissionprob_ = B / B.sum(axis=1, keepdims=True)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                m.fit(np.concatenate(obs)[:, None], [len(o) for o in obs])
            E = np.maximum(m.emissionprob_, float(self.emission_floor))
            m.emissionprob_ = E / E.sum(axis=1, keepdims=True)
            models.append(m)
        # everything learnt: only now becomes the estimator's state
        self.mean_, self.scale_, self.kmeans_, self.hmms_ = mean, scale, kmeans, models
        self.n_symbols_ = k
        self.start_ = np.stack([m.startprob_ for m in models])
        self.trans_ = np.stack([m.transmat_ for m in models])
        self.emit_ = np.stack([m.emissionprob_ for m in models])

    # -- answering --------------------------------------------------------------------------
    def _scores(self, symbols: list[np.ndarray]) -> np.ndarray:
        """Scaled forward algorithm (:mod:`gestures.hmm_forward`), all class HMMs and all
        sequences of one length at once: ``(n, n_classes)`` log-likelihoods."""
        return forward_log_likelihoods_any_length(symbols, self.start_, self.trans_, self.emit_)

    def log_likelihoods(self, X) -> np.ndarray:
        """``(n, n_classes)`` log-likelihood of each sequence under each class's HMM."""
        sequences = self._checked(X)
        return self._scores(self._symbols(sequences, self.mean_, self.scale_, self.kmeans_))

    def _predict_proba(self, sequences) -> np.ndarray:
        ll = self._scores(self._symbols(sequences, self.mean_, self.scale_, self.kmeans_))
        ll = ll - ll.max(axis=1, keepdims=True)
        return np.exp(ll)
