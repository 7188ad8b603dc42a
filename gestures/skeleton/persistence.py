"""Model files of seed 003's :class:`~gestures.skeleton.LabanHMMRecogniser`: kind ``"laban-hmm"``.

The one format of :mod:`gestures.persistence` (sealed NPZ, JSON manifest, SHA-256 per array,
versioned, atomic, never pickled), layout version 1::

    meta:   {"class": "LabanHMMRecogniser", "params": constructor arguments (T, n_symbols, ...),
             "classes": the commands as given, "n_channels": 57 (19 joints x 3),
             "n_features": 27 (the Laban features),
             "hmm": the manifest entries of its discrete HMM (gestures/discrete_hmm_files.py)}
    arrays: hmm.mean, hmm.scale          the feature normalisation (mean 0, scale 1: not standardised)
            hmm.centres (k, 27)          the 12-symbol K-means codebook of Laban feature frames
            hmm.startprob, hmm.transmat, hmm.emissionprob
                                         the per-command left-right banded HMMs

The skeleton normalisation (eq. 1-4) and the Laban features (eq. 5-8) learn nothing: they are
recomputed from the parameters (``smooth``).  The discrete HMM must be the one the parameters
make (Algorithm 1 to ``T`` frames, left-right with ``band``, no standardisation) and hold one
HMM per command.  Every refusal is a :class:`SkeletonModelFileError`.
"""

from __future__ import annotations

import os

from gestures.discrete_hmm_files import pack, unpack
from gestures.persistence import ModelFile, load_model, save_model
from gestures.recogniser_files import (FileReader, RecogniserFileError, integer, labels_meta, optional, real,
                                       saved_params)

__all__ = ["SkeletonModelFileError", "KIND", "KIND_VERSION", "save_recogniser", "load_recogniser"]

KIND = "laban-hmm"
KIND_VERSION = 1

PARAMS = {"T": integer(1, 1_000_000), "n_symbols": integer(1, 100_000), "n_states": integer(1, 10_000),
          "band": integer(1, 10_000), "resample_eps": real(0.0), "n_iter": integer(1), "smooth": integer(1, 10_000),
          "random_state": optional(integer())}


class SkeletonModelFileError(RecogniserFileError):
    """A skeleton (Laban HMM) recogniser file that is missing, damaged, foreign, newer or inconsistent."""


def save_recogniser(model, path: str | os.PathLike):
    """Write a fitted :class:`~gestures.skeleton.LabanHMMRecogniser` to ``path`` (atomically)."""
    from gestures.skeleton.features import N_FEATURES

    if type(model).__name__ != "LabanHMMRecogniser":
        raise SkeletonModelFileError(f"a laban-hmm file holds a LabanHMMRecogniser, not a {type(model).__name__}")
    meta = {"class": "LabanHMMRecogniser", "params": saved_params(model, SkeletonModelFileError, PARAMS),
            "classes": labels_meta(model, SkeletonModelFileError), "n_channels": int(model.n_channels_),
            "n_features": N_FEATURES}
    meta["hmm"], arrays = pack(model.hmm_, SkeletonModelFileError, prefix="hmm.")
    return save_model(path, ModelFile(KIND, KIND_VERSION, meta, arrays))


def load_recogniser(path: str | os.PathLike):
    """The LabanHMMRecogniser saved at ``path``, ready to predict (or :class:`SkeletonModelFileError`)."""
    from gestures.skeleton import LabanHMMRecogniser
    from gestures.skeleton.features import N_FEATURES
    from gestures.skeleton.joints import N_CHANNELS

    f = load_model(path, KIND, (KIND_VERSION,), SkeletonModelFileError, what="skeleton recogniser")
    r = FileReader(f, path, SkeletonModelFileError)
    r.text("class", choices=("LabanHMMRecogniser",))
    model = LabanHMMRecogniser(**r.params(LabanHMMRecogniser, PARAMS))
    classes = r.labels()
    r.integer("n_channels", low=N_CHANNELS, high=N_CHANNELS)
    r.integer("n_features", low=N_FEATURES, high=N_FEATURES)
    hmm = unpack(r, prefix="hmm.", meta_key=("hmm",))
    if hmm.get_params() != model._hmm().get_params():
        r.fail("meta.hmm.params are not those the recogniser's parameters make")
    if len(hmm.classes_) != len(classes):
        r.fail(f"meta.hmm holds {len(hmm.classes_)} HMMs for {len(classes)} commands")
    if hmm.n_channels_ != N_FEATURES:
        r.fail(f"meta.hmm.n_channels must be {N_FEATURES} (the Laban features), got {hmm.n_channels_}")
    model.hmm_, model.classes_, model.n_channels_ = hmm, classes, N_CHANNELS
    return model
