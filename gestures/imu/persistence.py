"""Saving and loading a trained IMU recogniser in a safe, versioned format.

A model is one NumPy ``.npz`` file, written atomically (temporary file in the same directory,
fsync, ``os.replace``) so that an interrupted save leaves the old model intact.  It holds

* the arrays of the layers (scalers, K-means centroids, the lower HMMs, the upper HMM),
* ``spotter_state``: the spotting network's torch ``state_dict`` as the bytes of
  ``torch.save``, read back with ``torch.load(..., weights_only=True)``,
* ``meta``: a JSON header (format name and version, settings, the SHA-256 of the network bytes).

The file is read with ``allow_pickle=False``; a damaged network or another version is refused.
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path

import numpy as np
import torch

from gestures.errors import ModelFileError
from common.files import atomic_write_bytes, read_npz
from gestures.imu.lower_hmm import LowerHMMClassifier
from gestures.imu.preprocessing import FRAMES
from gestures.imu.recognizer import ImuRecognizer
from gestures.imu.spotting import GestureSpotter, SpotFeatures, SpottingNetwork
from gestures.imu.upper_hmm import UpperHMM

__all__ = ["FORMAT", "VERSION", "save_recognizer", "load_recognizer", "atomic_write_bytes"]

FORMAT = "therblig-imu-recognizer"
VERSION = 3  # 2: the upper HMM's soft-evidence observation model; the counters' join_gap; 3: the feature frame


def save_recognizer(model: ImuRecognizer, path) -> Path:
    """Save ``model`` at ``path`` (``.npz`` added if missing); returns the NPZ path."""
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    if model.upper is None:
        raise ModelFileError("only a complete recogniser (with its upper HMM) can be saved")
    buf = io.BytesIO()
    torch.save(model.spotter.network_.state_dict(), buf)
    net_bytes = buf.getvalue()
    sp, lo, up = model.spotter, model.lower, model.upper
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "commands": list(model.commands),
        "rate_hz": model.rate_hz,
        "frame": model.frame,
        "counters": {"start_threshold": model.start_threshold, "end_threshold": model.end_threshold,
                     "min_length": model.min_length, "join_gap": model.join_gap},
        "spotter": {"n_hidden": sp.n_hidden, "n_inputs": int(sp.mean_.size),
                    "sha256": hashlib.sha256(net_bytes).hexdigest()},
        "lower": {"n_symbols": lo.n_symbols, "n_states": lo.n_states, "window": lo.window, "step": lo.step,
                  "emission_floor": lo.emission_floor},
        "upper": {"smoothing": up.smoothing, "evidence": up.evidence, "temperature": up.temperature_,
                  "mix": up.mix_, "temperature_prior": list(up.temperature_prior), "mix_prior": list(up.mix_prior)},
        "info": model.info,
    }
    arrays = {
        "spot_mean": sp.mean_, "spot_scale": sp.scale_,
        "lower_classes": lo.classes_, "lower_mean": lo.mean_, "lower_scale": lo.scale_,
        "lower_centroids": lo.centroids_, "lower_startprob": lo.startprob_,
        "lower_transmat": lo.transmat_, "lower_emission": lo.emissionprob_,
        "upper_transmat": up.transmat_, "upper_emission": up.emissionprob_, "upper_startprob": up.startprob_,
        "spotter_state": np.frombuffer(net_bytes, dtype=np.uint8),
        "meta": np.array(json.dumps(meta)),
    }
    out = io.BytesIO()
    np.savez(out, **arrays)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, out.getvalue())
    return path


def load_recognizer(path) -> ImuRecognizer:
    """Load a recogniser saved by :func:`save_recognizer`; damaged or foreign files raise."""
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"no recogniser model at {path}")
    try:
        arrays = read_npz(path)
        meta = json.loads(str(arrays.pop("meta")))
    except (OSError, ValueError, KeyError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"{path} is not a readable recogniser model ({exc})") from exc
    if meta.get("format") != FORMAT:
        raise ModelFileError(f"{path} is not a {FORMAT} file")
    if meta.get("version") != VERSION:
        raise ModelFileError(f"{path} has format version {meta.get('version')}; this library reads version {VERSION}")
    if meta.get("frame") not in FRAMES:
        raise ModelFileError(f"{path} names an unknown feature frame {meta.get('frame')!r} (known: {', '.join(FRAMES)})")
    net_bytes = arrays.get("spotter_state", np.zeros(0, dtype=np.uint8)).tobytes()
    if hashlib.sha256(net_bytes).hexdigest() != meta.get("spotter", {}).get("sha256"):
        raise ModelFileError(f"the spotting network in {path} is damaged (digest mismatch)")
    try:
        state = torch.load(io.BytesIO(net_bytes), weights_only=True)
        spotter = GestureSpotter(n_hidden=meta["spotter"]["n_hidden"])
        net = SpottingNetwork(meta["spotter"]["n_inputs"], meta["spotter"]["n_hidden"])
        net.load_state_dict(state)
        spotter.network_ = net.eval()
        spotter.mean_, spotter.scale_ = arrays["spot_mean"], arrays["spot_scale"]
        spotter.train_accuracy_ = float(meta["info"].get("spotting_train_accuracy", float("nan")))
        spotter._export_weights()
        n_inputs = SpotFeatures(float(meta["rate_hz"])).n_features
        if int(meta["spotter"]["n_inputs"]) != n_inputs or spotter.mean_.shape != (n_inputs,) \
                or spotter.scale_.shape != (n_inputs,):
            raise ValueError(f"its spotting network takes {meta['spotter']['n_inputs']} inputs, "
                             f"this library computes {n_inputs}")
        lm = meta["lower"]
        lower = LowerHMMClassifier(n_symbols=lm["n_symbols"], n_states=lm["n_states"], window=lm["window"],
                                   step=lm["step"], emission_floor=lm["emission_floor"])
        lower.classes_ = arrays["lower_classes"].astype(int)
        lower.mean_, lower.scale_ = arrays["lower_mean"], arrays["lower_scale"]
        lower.centroids_ = arrays["lower_centroids"]
        lower.startprob_, lower.transmat_ = arrays["lower_startprob"], arrays["lower_transmat"]
        lower.emissionprob_ = arrays["lower_emission"]
        if lower.mean_.shape != (9,) or lower.centroids_.shape != (lower.n_symbols, 9):
            raise ValueError(f"its lower layer expects vectors of shape {lower.mean_.shape}, not the 9-D vectors of eq. (3)")
        um = meta["upper"]
        upper = UpperHMM(n_commands=len(meta["commands"]), smoothing=um["smoothing"], evidence=um["evidence"],
                         temperature_prior=tuple(um["temperature_prior"]), mix_prior=tuple(um["mix_prior"]))
        upper.set_matrices(arrays["upper_transmat"], arrays["upper_emission"], arrays["upper_startprob"])
        upper.set_calibration(float(um["temperature"]), float(um["mix"]))
        c = meta["counters"]
        return ImuRecognizer(spotter, lower, upper, float(meta["rate_hz"]), int(c["start_threshold"]),
                             int(c["end_threshold"]), int(c["min_length"]), int(c["join_gap"]),
                             tuple(meta["commands"]), meta["info"], str(meta["frame"]))
    except (KeyError, RuntimeError, ValueError, TypeError, EOFError) as exc:
        raise ModelFileError(f"{path} is damaged or inconsistent ({exc})") from exc
