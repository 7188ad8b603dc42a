"""Model files of the IMU lower layer on its own: kind ``"imu-lower-hmm"``.

Two recognisers of :mod:`gestures.imu` are trained without the spotting network and the upper
HMM, and are saved here rather than in an ``imu-recogniser`` file (whose format is unchanged):
:class:`~gestures.imu.lower_hmm.LowerHMMClassifier` (observation vectors of any width) and
:class:`~gestures.imu.isolated.IsolatedImuRecogniser` (raw recordings at any rate: the
preprocessing of §2.2.1, then a LowerHMMClassifier).  The one format of
:mod:`gestures.persistence` (sealed NPZ, JSON manifest, SHA-256 per array, versioned, atomic,
never pickled), layout version 1::

    meta:   {"class": "LowerHMMClassifier" | "IsolatedImuRecogniser",
             "params": constructor arguments (an IsolatedImuRecogniser's ``lower`` is null or
                       the unfitted LowerHMMClassifier's own params object),
             "classes": the labels as given, "n_channels": D (vector width or raw channels),
             IsolatedImuRecogniser only:
             "lower": {"params": the fitted lower layer's constructor arguments,
                       "n_channels": the observation vectors' width}}
    arrays: mean (W,), scale (W,) > 0          the standardisation of the vectors
            centroids (n_symbols, W)           the K-means symbols
            startprob (C, S)                   one discrete HMM per class, in ``classes``
            transmat (C, S, S)                 order: rows are probabilities; emissions > 0
            emissionprob (C, S, n_symbols)     (floored in training)

All arrays are float64, as fitted.  An isolated recogniser's settings are checked as
:class:`~gestures.imu.preprocessing.FeatureExtractor` checks them (a cut-off at or above the
Nyquist frequency, a gravity frame on a channel count that is not a multiple of three), and
its lower layer's width must be the width of the vectors those settings make.  Saving runs the
loader's own checks on what it is about to write, so a file written always loads.  Every
refusal is an :class:`ImuLowerModelFileError` naming the field.
"""

from __future__ import annotations

import os

import numpy as np

from gestures.errors import GestureError
from gestures.persistence import ModelFile, load_model, save_model
from gestures.recogniser_files import (FileReader, RecogniserFileError, choice, integer, json_scalar, labels_meta,
                                       optional, real, saved_params)

__all__ = ["ImuLowerModelFileError", "KIND", "KIND_VERSION", "CLASSES", "LOWER_PARAMS", "ISOLATED_PARAMS",
           "save_recogniser", "load_recogniser"]

KIND = "imu-lower-hmm"
KIND_VERSION = 1
CLASSES = ("LowerHMMClassifier", "IsolatedImuRecogniser")
_BIG = 1_000_000


class ImuLowerModelFileError(RecogniserFileError):
    """An IMU lower-layer file that is missing, damaged, foreign, newer or inconsistent."""


#: LowerHMMClassifier's constructor arguments, checked as its ``fit`` checks them
LOWER_PARAMS = {"n_symbols": integer(2, _BIG), "n_states": integer(1, 10_000), "window": integer(1, _BIG),
                "step": integer(1, _BIG), "n_iter": integer(1, _BIG),
                "emission_floor": real(0.0, 1.0, low_open=True, high_open=True),
                "max_kmeans_frames": integer(1, 10**12), "n_restarts": integer(1, _BIG),
                "random_state": integer(0, 2**32 - 1)}


def _lower_params(value, field, error):
    """A nested LowerHMMClassifier params object (an IsolatedImuRecogniser's ``lower``)."""
    if not isinstance(value, dict):
        raise error(f"{field} must be null or a JSON object of LowerHMMClassifier's parameters")
    missing = [k for k in LOWER_PARAMS if k not in value]
    unknown = [k for k in value if k not in LOWER_PARAMS]
    if missing or unknown:
        raise error(f"{field} does not match LowerHMMClassifier's parameters (missing: {', '.join(missing) or 'none'}; "
                    f"unknown: {', '.join(map(str, unknown)) or 'none'})"[:400])
    return {k: check(value[k], f"{field}.{k}", error) for k, check in LOWER_PARAMS.items()}


#: IsolatedImuRecogniser's constructor arguments (the cut-off against the rate is checked after)
ISOLATED_PARAMS = {"rate_hz": real(0.0, 1e6, low_open=True), "frame": choice("gravity", "sensor"),
                   "cutoff_hz": optional(real(0.0, low_open=True)), "mean_window_s": real(0.0, 1e6, low_open=True),
                   "lower": optional(_lower_params)}


# -- saving ---------------------------------------------------------------------------------
def _lower_meta(lower, error) -> dict:
    return saved_params(lower, error, LOWER_PARAMS)


def _pack(model, error) -> tuple[dict, dict]:
    from gestures.imu.isolated import IsolatedImuRecogniser
    from gestures.imu.lower_hmm import LowerHMMClassifier

    name = type(model).__name__
    if name not in CLASSES:
        raise error(f"an {KIND} file holds a LowerHMMClassifier or an IsolatedImuRecogniser, not a {name}")
    classes = labels_meta(model, error)
    meta = {"class": name, "classes": classes, "n_channels": int(model.n_channels_)}
    if isinstance(model, IsolatedImuRecogniser):
        params = {}
        for k, v in model.get_params(deep=False).items():
            if k == "lower":
                if v is not None and not isinstance(v, LowerHMMClassifier):
                    raise error(f"cannot save IsolatedImuRecogniser: lower is a {type(v).__name__}")
                params[k] = None if v is None else _lower_meta(v, error)
            else:
                params[k] = json_scalar(v, f"parameter {k}", error)
        meta["params"] = params
        lower = model.lower_
        if lower.classes_.tolist() != list(range(len(classes))):
            raise error("cannot save IsolatedImuRecogniser: its lower layer is not trained on the class indices")
        meta["lower"] = {"params": _lower_meta(lower, error), "n_channels": int(lower.n_channels_)}
    else:
        meta["params"] = _lower_meta(model, error)
        lower = model
    arrays = {"mean": lower.mean_, "scale": lower.scale_, "centroids": lower.centroids_,
              "startprob": lower.startprob_, "transmat": lower.transmat_, "emissionprob": lower.emissionprob_}
    return meta, {k: np.asarray(v) for k, v in arrays.items()}


def save_recogniser(model, path: str | os.PathLike):
    """Write a fitted LowerHMMClassifier or IsolatedImuRecogniser to ``path`` (atomically)."""
    meta, arrays = _pack(model, ImuLowerModelFileError)
    f = ModelFile(KIND, KIND_VERSION, meta, arrays)
    try:     # the loader's own checks on what is about to be written
        _unpack(FileReader(f, path, ImuLowerModelFileError))
    except ImuLowerModelFileError as exc:
        raise ImuLowerModelFileError(f"cannot save {type(model).__name__}, it would not load: {exc}"[:500]) from None
    return save_model(path, f)


# -- loading --------------------------------------------------------------------------------
def _lower(r: FileReader, params: dict, n_classes: int, width: int):
    """The LowerHMMClassifier of ``params`` over ``width``-wide vectors, its arrays checked."""
    from gestures.imu.lower_hmm import LowerHMMClassifier

    M, S, C, W = params["n_symbols"], params["n_states"], n_classes, width
    lower = LowerHMMClassifier(**params)
    lower.mean_ = r.array("mean", (W,), dtype=np.float64)
    lower.scale_ = r.array("scale", (W,), low=0.0, low_open=True, dtype=np.float64)
    lower.centroids_ = r.array("centroids", (M, W), dtype=np.float64)
    for name, shape in (("startprob", (C, S)), ("transmat", (C, S, S)), ("emissionprob", (C, S, M))):
        r.array(name, shape, dtype=np.float64)
        setattr(lower, name + "_", r.stochastic(name, shape))
    if lower.emissionprob_.min() <= 0.0:
        r.fail("array 'emissionprob' holds a zero probability (emissions are floored above 0)")
    lower.n_channels_ = W
    return lower


def _unpack(r: FileReader):
    cls = r.text("class", choices=CLASSES)
    classes = r.labels()
    D = r.integer("n_channels", low=1, high=_BIG)
    if cls == "LowerHMMClassifier":
        from gestures.imu.lower_hmm import LowerHMMClassifier

        model = _lower(r, r.params(LowerHMMClassifier, LOWER_PARAMS), len(classes), D)
        model.classes_ = classes
        return model
    from gestures.imu.isolated import IsolatedImuRecogniser
    from gestures.imu.preprocessing import FeatureExtractor, window_samples

    params = r.params(IsolatedImuRecogniser, ISOLATED_PARAMS)
    try:
        width = FeatureExtractor(params["rate_hz"], params["frame"], params["cutoff_hz"], params["mean_window_s"],
                                 channels=D).n_features
    except GestureError as exc:
        r.fail(f"meta.params cannot preprocess {D}-channel recordings: {exc}")
    mean_samples = window_samples(params["mean_window_s"], params["rate_hz"], minimum=2)
    if mean_samples > _BIG:   # the moving mean keeps that many samples in memory
        r.fail(f"meta.params.mean_window_s {params['mean_window_s']} s is {mean_samples} samples at "
               f"{params['rate_hz']} Hz; at most {_BIG} are kept")
    from gestures.imu.lower_hmm import LowerHMMClassifier

    sub = r.section("lower")
    lower_params = sub.params(LowerHMMClassifier, LOWER_PARAMS)
    W = sub.integer("n_channels", low=1, high=_BIG)
    if W != width:
        sub.fail(f"{sub.where}.n_channels is {W}, but the preprocessing makes {width}-wide vectors "
                 f"of {D} channels")
    model = IsolatedImuRecogniser(**{k: v for k, v in params.items() if k != "lower"})
    if params["lower"] is not None:
        model.lower = LowerHMMClassifier(**params["lower"])
    model.lower_ = _lower(r, lower_params, len(classes), W)
    model.lower_.classes_ = np.arange(len(classes))
    model.classes_, model.n_channels_ = classes, D
    return model


def load_recogniser(path: str | os.PathLike):
    """The LowerHMMClassifier or IsolatedImuRecogniser saved at ``path``, ready to predict
    (or :class:`ImuLowerModelFileError` naming what is wrong; nothing is half-loaded)."""
    f = load_model(path, KIND, (KIND_VERSION,), ImuLowerModelFileError, what="IMU lower-layer recogniser")
    return _unpack(FileReader(f, path, ImuLowerModelFileError))
