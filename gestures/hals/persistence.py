"""Saving and loading a surgeon's gesture library: versioned JSON, atomic, checksummed.

File format ``therblig-gesture-library`` version 1 (UTF-8 JSON object)::

    {
      "format":  "therblig-gesture-library",
      "version": 1,
      "sha256":  hex SHA-256 of the canonical JSON of "payload" (sorted keys, no spaces),
      "payload": {
        "params":            constructor parameters of GestureLibrary,
        "feature_names":     [names of the input columns],
        "relevance":         [relevance threshold per feature],
        "classes":           [gesture names],
        "selected_features": [column indices used for tags, in eq. (7) order],
        "selections":        {gesture: [column indices that gesture selected]},
        "discretisers":      [{"centres": [...], "hysteresis": h, "ch_score": s}, ...],
        "n_symbols":         prod of the cluster counts,
        "models":            {gesture: {"startprob": [S], "transmat": [[S x S]],
                                        "emissionprob": [[S x n_symbols]]}},
        "training_report":   {gesture: {...}},
        "segmenter":         null or {"params": {...}, "thresholds": [...]},
        "policy":            null or the SARSA state {"q": [[3 x 5]], "decisions": n,
                             "per_gesture": bool (optional, default true), ...}
      }
    }

Floats are written with Python's shortest round-trip repr, so a load gives back bit-identical
parameters.  No pickle anywhere.  ``save_library`` writes a temporary file in the target
directory, fsyncs it and renames it over the target (``os.replace``), so an interrupted save
leaves the previous file intact.  ``load_library`` refuses anything that is not valid JSON, not
this format, another version, fails the checksum or has inconsistent shapes.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

from gestures.errors import FeatureSetMismatchError, LibraryFormatError
from common.files import atomic_write_bytes
from gestures.hals.discretisation import XMeansDiscretiser
from gestures.hals.hmm import GestureHMM
from gestures.hals.library import GestureLibrary
from gestures.hals.sarsa import SarsaWeight
from gestures.hals.segmentation import EnergySegmenter

FORMAT = "therblig-gesture-library"
VERSION = 1

_PARAMS = ("n_states", "outlier_factor", "similarity_threshold", "max_per_gesture", "k_min",
           "k_max", "hysteresis", "n_iter", "emission_floor", "min_length", "random_state",
           "similarity", "neighbour_weight")
# Parameters added after version 1 was first written; a file without them gets these values
# (the behaviour such a file was trained and updated with).
_PARAM_DEFAULTS = {"similarity": "gesture", "neighbour_weight": 0.0}
_SEG_PARAMS = ("rate_hz", "window_s", "threshold_factor", "max_length_s", "min_length_s",
               "hold_s")


def _canonical(payload: dict) -> bytes:
    return json.dumps(payload, sort_keys=True, separators=(",", ":"),
                      allow_nan=False).encode("utf-8")


def library_to_dict(library: GestureLibrary, segmenter: EnergySegmenter | None = None,
                    policy: SarsaWeight | None = None) -> dict:
    """The whole document (header and payload) of a fitted library."""
    library._check_fitted()
    payload = {
        "params": {k: getattr(library, k) for k in _PARAMS},
        "feature_names": list(library.feature_names_in_),
        "relevance": library.relevance_.tolist(),
        "classes": [str(c) for c in library.classes_],
        "selected_features": [int(v) for v in library.selected_features_],
        "selections": library.selections_,
        "discretisers": [{"centres": d.centres_.tolist(), "hysteresis": d.hysteresis,
                          "ch_score": float(d.ch_score_)} for d in library.discretisers_],
        "n_symbols": int(library.n_symbols_),
        "models": {g: {"startprob": m.startprob.tolist(), "transmat": m.transmat.tolist(),
                       "emissionprob": m.emissionprob.tolist()}
                   for g, m in library.models_.items()},
        "training_report": library.training_report_,
        "segmenter": None if segmenter is None else {
            "params": {k: getattr(segmenter, k) for k in _SEG_PARAMS},
            "thresholds": segmenter.thresholds_.tolist()},
        "policy": None if policy is None else {
            "alpha": policy.alpha, "gamma": policy.gamma, "epsilon_start": policy.epsilon_start,
            "epsilon_after": policy.epsilon_after, "switch_after": policy.switch_after,
            "weights": list(policy.weights), "per_gesture": bool(policy.per_gesture),
            "q": policy.q_.tolist(),
            "decisions": policy.decisions_},
    }
    return {"format": FORMAT, "version": VERSION,
            "sha256": hashlib.sha256(_canonical(payload)).hexdigest(), "payload": payload}


def save_library(path, library: GestureLibrary, segmenter: EnergySegmenter | None = None,
                 policy: SarsaWeight | None = None) -> None:
    """Write the library atomically to ``path`` (JSON)."""
    data = json.dumps(library_to_dict(library, segmenter, policy), allow_nan=False).encode()
    atomic_write_bytes(path, data)


def _matrix(value, shape, what: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise LibraryFormatError(f"{what} is not a numeric array") from None
    if arr.shape != shape:
        raise LibraryFormatError(f"{what} has shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise LibraryFormatError(f"{what} holds negative or non-finite probabilities")
    rows = arr.sum(axis=-1)
    if not np.allclose(rows, 1.0, atol=1e-6):
        raise LibraryFormatError(f"{what} rows do not sum to 1")
    return arr


def library_from_dict(doc, expected_features=None):
    """(library, segmenter or None, policy or None) from a document; checks everything."""
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise LibraryFormatError(f"not a therblig gesture library (format must be {FORMAT!r})")
    if doc.get("version") != VERSION:
        raise LibraryFormatError(
            f"gesture library version {doc.get('version')!r} is not supported (this is "
            f"version {VERSION})")
    payload = doc.get("payload")
    if not isinstance(payload, dict):
        raise LibraryFormatError("gesture library has no payload")
    try:
        digest = hashlib.sha256(_canonical(payload)).hexdigest()
    except (TypeError, ValueError):
        raise LibraryFormatError("gesture library payload is not canonical JSON") from None
    if digest != doc.get("sha256"):
        raise LibraryFormatError("gesture library checksum mismatch: the file is corrupt")
    try:
        return _build(payload, expected_features)
    except (KeyError, TypeError, IndexError) as exc:
        raise LibraryFormatError(f"gesture library is missing or has a malformed field: {exc}")


def _build(payload: dict, expected_features):
    names = [str(n) for n in payload["feature_names"]]
    if expected_features is not None and list(expected_features) != names:
        raise FeatureSetMismatchError(
            f"the library was trained on features {names[:4]}... ({len(names)}), not on the "
            f"expected {list(expected_features)[:4]}... ({len(list(expected_features))})")
    params = payload["params"]
    lib = GestureLibrary(**{k: params[k] if k in params else _PARAM_DEFAULTS[k]
                            for k in _PARAMS}, feature_names=names)
    n_features = len(names)
    relevance = np.asarray(payload["relevance"], dtype=float)
    if relevance.shape != (n_features,):
        raise LibraryFormatError("relevance thresholds do not match the feature names")
    selected = np.asarray(payload["selected_features"], dtype=int)
    if len(selected) == 0 or np.any(selected < 0) or np.any(selected >= n_features):
        raise LibraryFormatError("selected features out of range")
    discs = []
    for entry in payload["discretisers"]:
        d = XMeansDiscretiser(hysteresis=float(entry["hysteresis"]))
        centres = np.asarray(entry["centres"], dtype=float)
        if centres.ndim != 1 or len(centres) < 2 or np.any(np.diff(centres) <= 0):
            raise LibraryFormatError("discretiser centres must be >= 2 increasing values")
        d.centres_, d.ch_score_, d.n_clusters_ = centres, float(entry["ch_score"]), len(centres)
        mids = (centres[1:] + centres[:-1]) / 2.0
        half = d.hysteresis * np.diff(centres) / 2.0
        d.boundaries_, d.band_low_, d.band_high_ = mids, mids - half, mids + half
        discs.append(d)
    if len(discs) != len(selected):
        raise LibraryFormatError("one discretiser per selected feature is required")
    counts = np.array([d.n_clusters_ for d in discs])
    n_symbols = int(payload["n_symbols"])
    if n_symbols != int(np.prod(counts)):
        raise LibraryFormatError("n_symbols is not the product of the cluster counts")
    classes = [str(c) for c in payload["classes"]]
    if not classes or set(classes) != set(payload["models"]):
        raise LibraryFormatError("classes and models do not match")
    s = int(params["n_states"])
    models = {}
    for g in classes:
        m = payload["models"][g]
        models[g] = GestureHMM(_matrix(m["startprob"], (s,), f"{g} startprob"),
                               _matrix(m["transmat"], (s, s), f"{g} transmat"),
                               _matrix(m["emissionprob"], (s, n_symbols), f"{g} emissionprob"))
    lib.n_features_in_ = n_features
    lib.feature_names_in_ = names
    lib.relevance_ = relevance
    lib.classes_ = np.array(classes)
    lib.selected_features_ = selected
    lib.selections_ = {g: [int(v) for v in payload["selections"].get(g, [])] for g in classes}
    lib.discretisers_ = discs
    lib.cluster_counts_ = counts
    lib.n_symbols_ = n_symbols
    lib.models_ = models
    lib.training_report_ = payload.get("training_report", {})

    segmenter = None
    if payload.get("segmenter") is not None:
        seg = payload["segmenter"]
        segmenter = EnergySegmenter(**{k: seg["params"][k] for k in _SEG_PARAMS})
        thresholds = np.asarray(seg["thresholds"], dtype=float)
        if thresholds.shape != (n_features,) or np.any(thresholds <= 0):
            raise LibraryFormatError("segmenter thresholds do not match the feature set")
        segmenter.thresholds_, segmenter.n_features_in_ = thresholds, n_features
        segmenter.reset()
    policy = None
    if payload.get("policy") is not None:
        pol = payload["policy"]
        policy = SarsaWeight(pol["alpha"], pol["gamma"], pol["epsilon_start"],
                             pol["epsilon_after"], pol["switch_after"], pol["weights"],
                             per_gesture=bool(pol.get("per_gesture", True)))
        q = np.asarray(pol["q"], dtype=float)
        if q.shape != policy.q_.shape or not np.all(np.isfinite(q)):
            raise LibraryFormatError("SARSA table has the wrong shape")
        policy.q_, policy.decisions_ = q, int(pol["decisions"])
    return lib, segmenter, policy


def load_library(path, expected_features=None):
    """(library, segmenter or None, policy or None) from a file written by ``save_library``."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except FileNotFoundError:
        raise LibraryFormatError(f"no gesture library at {path}") from None
    try:
        doc = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise LibraryFormatError(
            f"{path} is not a gesture library (not valid JSON: corrupt or truncated: {exc})"
        ) from None
    return library_from_dict(doc, expected_features)
