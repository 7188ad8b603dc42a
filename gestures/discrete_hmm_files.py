"""Model files of :class:`~gestures.discrete_hmm.DiscreteHMMRecogniser`: kind ``"discrete-hmm"``.

The one format of :mod:`gestures.persistence` (sealed NPZ, JSON manifest, SHA-256 per array,
versioned, atomic, never pickled), layout version 1::

    meta:   {"class": "DiscreteHMMRecogniser", "params": constructor arguments,
             "classes": the labels as given, "n_channels": D,
             "n_symbols": k (the alphabet K-means learnt; at most params.n_symbols)}
    arrays: mean (D,), scale (D,) > 0          the standardisation of every channel
            centres (k, D)                     the K-means codebook
            startprob (C, S)                   per class HMM (hmmlearn CategoricalHMM,
            transmat (C, S, S)                 n_features = k): rows are probabilities;
            emissionprob (C, S, k)             emissions > 0 (floored in training)

A left-right file must keep its band: it starts in state 0 and no transition leaves the band
(a state reaches itself and the next ``band - 1`` states).  :func:`pack` and :func:`unpack`
do the same under a name prefix for recognisers that hold a discrete HMM (the Laban HMM of
:mod:`gestures.skeleton.persistence`).  Every refusal is a :class:`HMMModelFileError`.
"""

from __future__ import annotations

import os

import numpy as np

from gestures.persistence import ModelFile, load_model, save_model
from gestures.recogniser_files import (FileReader, RecogniserFileError, boolean, choice, integer, labels_meta,
                                       optional, real, saved_params)

__all__ = ["HMMModelFileError", "KIND", "KIND_VERSION", "save_recogniser", "load_recogniser", "pack", "unpack",
           "PARAMS"]

KIND = "discrete-hmm"
KIND_VERSION = 1


class HMMModelFileError(RecogniserFileError):
    """A discrete-HMM recogniser file that is missing, damaged, foreign, newer or inconsistent."""


PARAMS = {"n_states": integer(1, 10_000), "n_symbols": integer(1, 100_000),
          "topology": choice("left-right", "ergodic"), "band": integer(1, 10_000),
          "resample_to": optional(integer(1, 1_000_000)), "resample_eps": real(0.0), "n_iter": integer(1),
          "emission_floor": real(0.0, 1.0, low_open=True, high_open=True), "standardise": boolean(),
          "random_state": optional(integer())}


def pack(model, error: type[RecogniserFileError], prefix: str = "") -> tuple[dict, dict]:
    """The manifest entries and arrays of a fitted DiscreteHMMRecogniser (names under ``prefix``)."""
    meta = {"class": type(model).__name__, "params": saved_params(model, error, PARAMS),
            "classes": labels_meta(model, error), "n_channels": int(model.n_channels_),
            "n_symbols": int(model.n_symbols_)}
    arrays = {"mean": model.mean_, "scale": model.scale_, "centres": model.kmeans_.cluster_centers_,
              "startprob": model.start_, "transmat": model.trans_, "emissionprob": model.emit_}
    return meta, {prefix + k: np.asarray(v) for k, v in arrays.items()}


def _codebook(centres: np.ndarray, random_state: int):
    """A fitted K-means answering with ``centres`` (what the recogniser and ``predict`` use)."""
    from sklearn.cluster import KMeans
    from sklearn.utils._openmp_helpers import _openmp_effective_n_threads

    km = KMeans(n_clusters=len(centres), n_init=3, random_state=random_state)
    km.cluster_centers_, km.n_features_in_ = centres, centres.shape[1]
    km._n_features_out = len(centres)
    km._n_threads = _openmp_effective_n_threads()
    return km


def _hmms(start, trans, emit, n_iter: int, random_state: int) -> list:
    from hmmlearn.hmm import CategoricalHMM

    models = []
    for s, a, b in zip(start, trans, emit):
        m = CategoricalHMM(n_components=len(s), n_features=b.shape[1], n_iter=n_iter, init_params="",
                           implementation="scaling", random_state=random_state)
        m.startprob_, m.transmat_, m.emissionprob_ = s, a, b
        models.append(m)
    return models


def unpack(r: FileReader, prefix: str = "", meta_key: tuple = ()):
    """The DiscreteHMMRecogniser whose entries :func:`pack` wrote (meta under ``meta_key``)."""
    from gestures.discrete_hmm import DiscreteHMMRecogniser

    sub = r.section(*meta_key) if meta_key else r
    params = sub.params(DiscreteHMMRecogniser, PARAMS)
    model = DiscreteHMMRecogniser(**params)
    classes = sub.labels()
    C, D = len(classes), sub.integer("n_channels", low=1)
    k = sub.integer("n_symbols", low=1, high=params["n_symbols"])
    if not params["emission_floor"] < 1.0 / params["n_symbols"]:
        sub.fail(f"{sub.where}.params.emission_floor must be below 1 / n_symbols")
    S = params["n_states"]
    a = lambda name: prefix + name  # noqa: E731 - the array's name in the file
    model.mean_ = sub.array(a("mean"), (D,))
    model.scale_ = sub.array(a("scale"), (D,), low=0.0, low_open=True)
    centres = sub.array(a("centres"), (k, D))
    start = sub.stochastic(a("startprob"), (C, S))
    trans = sub.stochastic(a("transmat"), (C, S, S))
    emit = sub.stochastic(a("emissionprob"), (C, S, k))
    if emit.min() <= 0.0:
        sub.fail(f"array {a('emissionprob')!r} holds a zero probability (emissions are floored above 0)")
    if params["topology"] == "left-right":
        if not np.all(start[:, 0] == 1.0):
            sub.fail(f"array {a('startprob')!r}: a left-right HMM starts in state 0")
        i, j = np.indices((S, S))
        outside = (j < i) | (j >= i + params["band"])
        if np.any(trans[:, outside] != 0.0):
            sub.fail(f"array {a('transmat')!r} leaves the left-right band of {params['band']} states")
    model.kmeans_ = _codebook(centres, params["random_state"])
    model.hmms_ = _hmms(start, trans, emit, params["n_iter"], params["random_state"])
    model.start_, model.trans_, model.emit_, model.n_symbols_ = start, trans, emit, k
    model.classes_, model.n_channels_ = classes, D
    return model


def save_recogniser(model, path: str | os.PathLike):
    """Write a fitted :class:`~gestures.discrete_hmm.DiscreteHMMRecogniser` to ``path`` (atomically)."""
    if type(model).__name__ != "DiscreteHMMRecogniser":
        raise HMMModelFileError(f"a discrete-HMM file holds a DiscreteHMMRecogniser, not a {type(model).__name__}")
    meta, arrays = pack(model, HMMModelFileError)
    return save_model(path, ModelFile(KIND, KIND_VERSION, meta, arrays))


def load_recogniser(path: str | os.PathLike):
    """The DiscreteHMMRecogniser saved at ``path``, ready to predict (or :class:`HMMModelFileError`)."""
    f = load_model(path, KIND, (KIND_VERSION,), HMMModelFileError, what="discrete-HMM recogniser")
    r = FileReader(f, path, HMMModelFileError)
    r.text("class", choices=("DiscreteHMMRecogniser",))
    return unpack(r)
