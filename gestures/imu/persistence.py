"""Saving and loading a trained IMU recogniser (kind ``imu-recogniser`` of :mod:`gestures.persistence`).

One file (``.npz``) holds the arrays of the layers (scalers, K-means centroids, the lower HMMs,
the upper HMM), the spotting network's torch ``state_dict`` (loaded with ``weights_only=True``)
and a JSON manifest with the settings, SHA-256 checksums of every array and weight, and what the
model was trained on.  Beyond the checksums (which catch damage, not a consistent file with wrong
content), :func:`load_recogniser` checks every setting's type and range and every array's shape,
finiteness and range: scalers positive, centroids finite, the start, transition and emission
probabilities of both HMM layers non-negative with rows summing to 1, the network's tensors
finite.  A recogniser fitted on isolated recordings (no spotting network, no upper
layer) saves and loads too.  Damaged, foreign or other-version files raise
:class:`~gestures.errors.ImuModelFileError`.

:func:`load_legacy_v3` reads the former single-purpose format (``therblig-imu-recognizer``
version 3) so that ``therblig models convert`` can re-save old files without retraining.
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path

import numpy as np
import torch

from common import schema
from common.files import read_npz
from gestures.errors import ImuModelFileError
from gestures.imu.lower_hmm import LowerHMMClassifier
from gestures.imu.preprocessing import FRAMES
from gestures.imu.recogniser import ImuRecogniser
from gestures.imu.spotting import GestureSpotter, SpotFeatures, SpottingNetwork
from gestures.imu.upper_hmm import UpperHMM
from gestures.persistence import ModelFile, load_model, save_model

__all__ = ["KIND", "KIND_VERSION", "save_recogniser", "load_recogniser", "load_legacy_v3"]

KIND = "imu-recogniser"
KIND_VERSION = 1
LEGACY_FORMAT = "therblig-imu-recognizer"   # the former format's name, spelt as it was written
LEGACY_VERSION = 3


def save_recogniser(model: ImuRecogniser, path) -> Path:
    """Save a fitted ``model`` at ``path`` (``.npz`` added if missing); returns the path."""
    model._check_fitted()
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    sp, lo, up = model.spotter_, model.lower_, model.upper_
    meta = {
        "commands": list(model.commands), "rate_hz": model.rate_hz, "frame": model.frame,
        "counters": {"start_threshold": model.start_threshold, "end_threshold": model.end_threshold,
                     "min_length": model.min_length, "join_gap": model.join_gap},
        "spotter": None if sp is None else {"n_hidden": sp.n_hidden, "n_inputs": int(sp.mean_.size),
                                            "train_accuracy": float(sp.train_accuracy_)},
        "lower": {"n_symbols": lo.n_symbols, "n_states": lo.n_states, "window": lo.window, "step": lo.step,
                  "emission_floor": lo.emission_floor},
        "upper": None if up is None else {
            "n_commands": up.n_commands, "smoothing": up.smoothing, "evidence": up.evidence,
            "temperature": up.temperature_, "mix": up.mix_, "temperature_prior": list(up.temperature_prior),
            "mix_prior": list(up.mix_prior)},
        "info": model.info_,
    }
    arrays = {"lower_classes": lo.classes_, "lower_mean": lo.mean_, "lower_scale": lo.scale_,
              "lower_centroids": lo.centroids_, "lower_startprob": lo.startprob_,
              "lower_transmat": lo.transmat_, "lower_emission": lo.emissionprob_}
    weights = {}
    if sp is not None:
        arrays.update(spot_mean=sp.mean_, spot_scale=sp.scale_)
        weights["spotter"] = sp.network_.state_dict()
    if up is not None:
        arrays.update(upper_transmat=up.transmat_, upper_emission=up.emissionprob_, upper_startprob=up.startprob_)
    return save_model(path, ModelFile(KIND, KIND_VERSION, meta, arrays, weights))


def load_recogniser(path) -> ImuRecogniser:
    """Load a recogniser saved by :func:`save_recogniser`; damaged, foreign or inconsistent files
    raise :class:`ImuModelFileError` and nothing is loaded."""
    f = load_model(path, KIND, (KIND_VERSION,), ImuModelFileError, what="IMU recogniser", max_bytes=MAX_BYTES)
    meta, arrays = f.meta, f.arrays
    if meta.get("frame") not in FRAMES:
        raise ImuModelFileError(f"{path} names an unknown feature frame {meta.get('frame')!r} "
                                f"(known: {', '.join(FRAMES)})")
    try:
        _check_file(meta, arrays, f.weights)
        spotter = None
        if meta["spotter"] is not None:
            sm = meta["spotter"]
            spotter = _spotter(f.weights["spotter"], sm["n_hidden"], sm["n_inputs"], arrays["spot_mean"],
                               arrays["spot_scale"], float(sm["train_accuracy"]), float(meta["rate_hz"]))
        lower = _lower(meta["lower"], arrays)
        upper = None
        if meta["upper"] is not None:
            um = meta["upper"]
            upper = _upper(um, len(meta["commands"]), arrays["upper_transmat"], arrays["upper_emission"],
                           arrays["upper_startprob"])
        return _assemble(meta, spotter, lower, upper, meta["info"])
    except ImuModelFileError as exc:
        raise ImuModelFileError(f"{path}: {exc}") from None
    except (KeyError, RuntimeError, ValueError, TypeError) as exc:
        raise ImuModelFileError(f"{path} is damaged or inconsistent ({exc})") from exc


#: an IMU recogniser file is tens of kilobytes; no honest one comes near this
MAX_BYTES = 64 << 20
MIN_RATE_HZ, MAX_RATE_HZ = 10.0, 10_000.0


def _check_file(meta: dict, arrays: dict, weights: dict) -> None:
    """Every setting and array of an IMU recogniser file, checked before anything is built."""
    E = ImuModelFileError
    commands = meta.get("commands")
    if (not isinstance(commands, list) or len(commands) < 2 or len(set(map(str, commands))) != len(commands)
            or not all(isinstance(c, str) and c for c in commands)):
        raise E(f"commands must be a list of two or more distinct names, got {commands!r}"[:300])
    schema.real(meta.get("rate_hz"), "rate_hz", E, MIN_RATE_HZ, MAX_RATE_HZ)
    c = schema.mapping(meta.get("counters"), "counters", E)
    for key in ("start_threshold", "end_threshold", "min_length", "join_gap"):
        schema.integer(c.get(key), f"counters.{key}", E, 0, 1_000_000)
    lm = schema.mapping(meta.get("lower"), "lower", E)
    n_sym = schema.integer(lm.get("n_symbols"), "lower.n_symbols", E, 2, 10_000)
    n_st = schema.integer(lm.get("n_states"), "lower.n_states", E, 1, 10_000)
    schema.integer(lm.get("window"), "lower.window", E, 1, 1_000_000)
    schema.integer(lm.get("step"), "lower.step", E, 1, 1_000_000)
    schema.real(lm.get("emission_floor"), "lower.emission_floor", E, 0.0, 1.0, high_open=True)
    for name in ("lower_classes", "lower_mean", "lower_scale", "lower_centroids", "lower_startprob",
                 "lower_transmat", "lower_emission"):
        if name not in arrays:
            raise E(f"array {name!r} is missing")
    classes = arrays["lower_classes"]
    if (classes.dtype.kind not in "iu" or classes.ndim != 1 or len(classes) < 2
            or len(np.unique(classes)) != len(classes) or classes.min() < 0 or classes.max() >= len(commands)):
        raise E(f"lower_classes must be distinct command indices below {len(commands)}, got {classes!r}"[:300])
    n_cls = len(classes)
    schema.finite_array(arrays["lower_mean"], "lower_mean", E, (9,))
    schema.finite_array(arrays["lower_scale"], "lower_scale", E, (9,), low=0.0, low_open=True)
    schema.finite_array(arrays["lower_centroids"], "lower_centroids", E, (n_sym, 9))
    schema.stochastic(arrays["lower_startprob"], "lower_startprob", E, (n_cls, n_st))
    schema.stochastic(arrays["lower_transmat"], "lower_transmat", E, (n_cls, n_st, n_st))
    schema.stochastic(arrays["lower_emission"], "lower_emission", E, (n_cls, n_st, n_sym))
    sm = meta.get("spotter")
    if sm is not None:
        sm = schema.mapping(sm, "spotter", E)
        schema.integer(sm.get("n_hidden"), "spotter.n_hidden", E, 1, 100_000)
        n_in = schema.integer(sm.get("n_inputs"), "spotter.n_inputs", E, 1, 100_000)
        schema.real(sm.get("train_accuracy"), "spotter.train_accuracy", E, 0.0, 1.0)
        if "spotter" not in weights or "spot_mean" not in arrays or "spot_scale" not in arrays:
            raise E("the spotting network's weights or scaler are missing")
        schema.finite_array(arrays["spot_mean"], "spot_mean", E, (n_in,))
        schema.finite_array(arrays["spot_scale"], "spot_scale", E, (n_in,), low=0.0, low_open=True)
    um = meta.get("upper")
    if um is not None:
        um = schema.mapping(um, "upper", E)
        if um.get("n_commands") != len(commands):
            raise E(f"upper.n_commands {um.get('n_commands')!r} differs from the {len(commands)} commands")
        schema.real(um.get("smoothing"), "upper.smoothing", E, 0.0, 1.0)
        schema.text(um.get("evidence"), "upper.evidence", E, ("soft", "decision"))
        schema.real(um.get("temperature"), "upper.temperature", E, 0.0, low_open=True)
        schema.real(um.get("mix"), "upper.mix", E, 0.0, 1.0)
        schema.real_list(um.get("temperature_prior"), "upper.temperature_prior", E, 2, low=0.0, low_open=True)
        schema.real_list(um.get("mix_prior"), "upper.mix_prior", E, 2, low=0.0, low_open=True)
        n = len(commands)
        for name, shape in (("upper_transmat", (n, n)), ("upper_emission", (n, n)), ("upper_startprob", (n,))):
            if name not in arrays:
                raise E(f"array {name!r} is missing")
            schema.stochastic(arrays[name], name, E, shape, atol=1e-9)
    schema.mapping(meta.get("info"), "info", E)


def _spotter(state, n_hidden, n_inputs, mean, scale, accuracy, rate_hz) -> GestureSpotter:
    spotter = GestureSpotter(n_hidden=n_hidden)
    net = SpottingNetwork(n_inputs, n_hidden)
    net.load_state_dict(state)
    spotter.network_ = net.eval()
    spotter.mean_, spotter.scale_ = mean, scale
    spotter.train_accuracy_ = accuracy
    spotter._export_weights()
    expected = SpotFeatures(rate_hz).n_features
    if int(n_inputs) != expected or mean.shape != (expected,) or scale.shape != (expected,):
        raise ValueError(f"its spotting network takes {n_inputs} inputs (scaler of {mean.shape[0]} and "
                         f"{scale.shape[0]}), this library computes {expected}")
    return spotter


def _lower(lm: dict, arrays: dict) -> LowerHMMClassifier:
    lower = LowerHMMClassifier(n_symbols=lm["n_symbols"], n_states=lm["n_states"], window=lm["window"],
                               step=lm["step"], emission_floor=lm["emission_floor"])
    lower.classes_ = arrays["lower_classes"].astype(int)
    lower.mean_, lower.scale_ = arrays["lower_mean"], arrays["lower_scale"]
    lower.centroids_ = arrays["lower_centroids"]
    lower.startprob_, lower.transmat_ = arrays["lower_startprob"], arrays["lower_transmat"]
    lower.emissionprob_ = arrays["lower_emission"]
    if lower.mean_.shape != (9,) or lower.centroids_.shape != (lower.n_symbols, 9):
        raise ValueError(f"its lower layer expects vectors of shape {lower.mean_.shape}, not the 9-D vectors of eq. (3)")
    return lower


def _upper(um: dict, n_commands: int, transmat, emission, startprob, legacy: bool = False) -> UpperHMM:
    upper = UpperHMM(n_commands=n_commands, smoothing=um["smoothing"], evidence=um["evidence"],
                     temperature_prior=tuple(um["temperature_prior"]), mix_prior=tuple(um["mix_prior"]))
    if legacy:   # the former format's reader normalised the saved rows once more: do as it did
        upper.set_matrices(transmat, emission, startprob)
    else:
        upper.restore(transmat, emission, startprob)
    upper.set_calibration(float(um["temperature"]), float(um["mix"]))
    return upper


def _assemble(meta, spotter, lower, upper, info) -> ImuRecogniser:
    c = meta["counters"]
    model = ImuRecogniser(rate_hz=float(meta["rate_hz"]), start_threshold=int(c["start_threshold"]),
                          end_threshold=int(c["end_threshold"]), min_length=int(c["min_length"]),
                          join_gap=int(c["join_gap"]), commands=tuple(meta["commands"]), frame=str(meta["frame"]))
    model.spotter_, model.lower_, model.upper_, model.info_ = spotter, lower, upper, info
    model.classes_, model.n_channels_ = np.array(model.commands), ImuRecogniser.n_channels
    return model


def load_legacy_v3(path) -> ImuRecogniser:
    """Read a model of the former single-purpose format (version 3), for ``therblig models convert``."""
    path = Path(path)
    try:
        arrays = read_npz(path)
        meta = json.loads(str(arrays.pop("meta")))
    except (OSError, ValueError, KeyError, json.JSONDecodeError) as exc:
        raise ImuModelFileError(f"{path} is not a readable recogniser model ({exc})") from exc
    if meta.get("format") != LEGACY_FORMAT or meta.get("version") != LEGACY_VERSION:
        raise ImuModelFileError(f"{path} is not a {LEGACY_FORMAT} version {LEGACY_VERSION} file")
    net_bytes = arrays.get("spotter_state", np.zeros(0, dtype=np.uint8)).tobytes()
    if hashlib.sha256(net_bytes).hexdigest() != meta.get("spotter", {}).get("sha256"):
        raise ImuModelFileError(f"the spotting network in {path} is damaged (digest mismatch)")
    try:
        state = torch.load(io.BytesIO(net_bytes), weights_only=True)
        sm = meta["spotter"]
        spotter = _spotter(state, sm["n_hidden"], sm["n_inputs"], arrays["spot_mean"], arrays["spot_scale"],
                           float(meta["info"].get("spotting_train_accuracy", float("nan"))), float(meta["rate_hz"]))
        upper = _upper(meta["upper"], len(meta["commands"]), arrays["upper_transmat"], arrays["upper_emission"],
                       arrays["upper_startprob"], legacy=True)
        return _assemble(meta, spotter, _lower(meta["lower"], arrays), upper, meta["info"])
    except (KeyError, RuntimeError, ValueError, TypeError, EOFError) as exc:
        raise ImuModelFileError(f"{path} is damaged or inconsistent ({exc})") from exc
