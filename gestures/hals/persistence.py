"""Saving and loading a surgeon's gesture library (kind ``gesture-library`` of
:mod:`gestures.persistence`): one NPZ archive, a JSON manifest, checksummed, atomic.

Layout version 1 of the kind:

* ``meta``: ``params`` (constructor parameters of GestureLibrary), ``feature_names``,
  ``classes`` (the labels as given to ``fit``: JSON strings or numbers), ``selected_features``,
  ``selections`` and ``training_report`` (one entry per class, in ``classes`` order),
  ``discretisers`` (``hysteresis`` and ``ch_score`` of each), ``n_symbols``, ``segmenter``
  (null or its parameters), ``policy`` (null or the SARSA settings and ``decisions``; its
  ``reward``, "ci" or "gain", may be missing from older files, which then load as "ci");
* arrays: ``relevance``, ``disc<i>_centres`` per discretiser, ``hmm<k>_startprob``,
  ``hmm<k>_transmat``, ``hmm<k>_emissionprob`` per class ``k``, ``segmenter_thresholds``,
  ``policy_q``, ``feature_medians`` ((classes, features); files written before it existed
  load without it, and calibration then cannot align a new surgeon's hand), ``rest_reference``
  ((features,)) and ``day_shift`` ((selected features,)), present only in a library calibrated
  with the surgeon's rest recording (:mod:`gestures.hals.day_shift`).

Arrays are stored as they are, so a load gives back bit-identical parameters.  ``load_library``
refuses anything that is not this format, another version, fails a checksum, is larger than
:data:`MAX_BYTES`, has inconsistent shapes, or holds a setting of the wrong type or range (every
parameter of the library, the segmenter and the SARSA policy is checked: ``n_states: "five"``,
a negative ``rate_hz`` or a string ``alpha`` are refused, not coerced) with one
:class:`~gestures.errors.LibraryFormatError`.  It also reads the former JSON format
(``therblig-gesture-library`` version 1, see :func:`library_from_legacy_dict`), so libraries
saved before still load; they are written in the new format when saved again.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

from common import schema
from common.files import check_file_size, parse_json
from gestures.errors import FeatureSetMismatchError, GestureError, LibraryFormatError
from gestures.hals.discretisation import XMeansDiscretiser
from gestures.hals.hmm import GestureHMM
from gestures.hals.library import GestureLibrary, _class_array, _plain
from gestures.hals.sarsa import SarsaWeight
from gestures.hals.segmentation import EnergySegmenter
from gestures.hals.confidence import CI_GROUPS
from gestures.persistence import ModelFile, load_model, save_model

KIND = "gesture-library"
KIND_VERSION = 1
LEGACY_FORMAT = "therblig-gesture-library"
LEGACY_VERSION = 1

_PARAMS = ("n_states", "outlier_factor", "similarity_threshold", "max_per_gesture", "k_min",
           "k_max", "hysteresis", "n_iter", "emission_floor", "min_length", "random_state",
           "similarity", "neighbour_weight", "max_tags")
# Parameters added after legacy version 1 was first written; a file without them gets these
# values (the behaviour such a file was trained and updated with).
_PARAM_DEFAULTS = {"similarity": "gesture", "neighbour_weight": 0.0, "max_tags": 65536}
#: a gesture library is kilobytes to a few megabytes
MAX_BYTES = 256 << 20

_SEG_PARAMS = ("rate_hz", "window_s", "threshold_factor", "max_length_s", "min_length_s",
               "hold_s")


def save_library(path, library: GestureLibrary, segmenter: EnergySegmenter | None = None,
                 policy: SarsaWeight | None = None) -> None:
    """Write the library (and optionally its segmenter and SARSA policy) atomically to ``path``."""
    library._check_fitted()
    classes = [_plain(c) for c in library.classes_]
    meta = {
        "params": {k: getattr(library, k) for k in _PARAMS},
        "feature_names": list(library.feature_names_in_),
        "classes": classes,
        "selected_features": [int(v) for v in library.selected_features_],
        "selections": [library.selections_[c] for c in classes],
        "training_report": [library.training_report_.get(c, {}) for c in classes],
        "discretisers": [{"hysteresis": d.hysteresis, "ch_score": float(d.ch_score_)}
                         for d in library.discretisers_],
        "n_symbols": int(library.n_symbols_),
        "segmenter": None if segmenter is None else {k: getattr(segmenter, k) for k in _SEG_PARAMS},
        "policy": None if policy is None else {
            "alpha": policy.alpha, "gamma": policy.gamma, "epsilon_start": policy.epsilon_start,
            "epsilon_after": policy.epsilon_after, "switch_after": policy.switch_after,
            "weights": list(policy.weights), "per_gesture": bool(policy.per_gesture),
            "reward": policy.reward,
            "ci_groups": [list(g) for g in policy.ci_groups], "decisions": policy.decisions_},
    }
    arrays = {"relevance": library.relevance_}
    for i, d in enumerate(library.discretisers_):
        arrays[f"disc{i}_centres"] = d.centres_
    for k, c in enumerate(classes):
        m = library.models_[c]
        arrays.update({f"hmm{k}_startprob": m.startprob, f"hmm{k}_transmat": m.transmat,
                       f"hmm{k}_emissionprob": m.emissionprob})
    if getattr(library, "feature_medians_", None) is not None:
        arrays["feature_medians"] = library.feature_medians_
    if getattr(library, "rest_reference_", None) is not None:
        arrays["rest_reference"] = library.rest_reference_
        arrays["day_shift"] = library.day_shift_
    if segmenter is not None:
        arrays["segmenter_thresholds"] = segmenter.thresholds_
    if policy is not None:
        arrays["policy_q"] = policy.q_
    save_model(path, ModelFile(KIND, KIND_VERSION, meta, arrays))


def load_library(path, expected_features=None):
    """(library, segmenter or None, policy or None) from a file written by ``save_library``
    (or by the former JSON writer)."""
    try:
        check_file_size(path, MAX_BYTES)
        with open(path, "rb") as fh:
            legacy = fh.read(1) == b"{"
    except FileNotFoundError:
        raise LibraryFormatError(f"no gesture library at {path}") from None
    except ValueError as exc:
        raise LibraryFormatError(f"{path}: not a gesture library: it {exc}") from None
    except OSError as exc:
        raise LibraryFormatError(f"{path}: cannot read a gesture library: {exc.strerror or exc}") from None
    if legacy:
        return _load_legacy(path, expected_features)
    f = load_model(path, KIND, (KIND_VERSION,), LibraryFormatError, what="gesture library", max_bytes=MAX_BYTES)
    try:
        return _from_file(f.meta, f.arrays, expected_features)
    except LibraryFormatError as exc:
        raise LibraryFormatError(f"{path}: {exc}") from None
    except GestureError:
        raise
    except (KeyError, TypeError, IndexError, ValueError, AttributeError) as exc:
        raise LibraryFormatError(f"{path}: gesture library is missing or has a malformed field: {exc}") from None


def _check_settings(params, seg_params, pol) -> None:
    """Type and range of every setting of the library, its segmenter and its SARSA policy."""
    E = LibraryFormatError
    schema.mapping(params, "params", E)
    p = {**_PARAM_DEFAULTS, **params}
    missing = [k for k in _PARAMS if k not in p]
    if missing:
        raise E(f"params lacks {', '.join(missing)}")
    schema.integer(p["n_states"], "params.n_states", E, 1, 1000)
    schema.real(p["outlier_factor"], "params.outlier_factor", E, 0.0, low_open=True)
    schema.real(p["similarity_threshold"], "params.similarity_threshold", E, 0.0)
    schema.integer(p["max_per_gesture"], "params.max_per_gesture", E, 1, 10_000)
    k_min = schema.integer(p["k_min"], "params.k_min", E, 2, 1000)
    schema.integer(p["k_max"], "params.k_max", E, k_min, 1000)
    schema.real(p["hysteresis"], "params.hysteresis", E, 0.0, 1.0, high_open=True)
    schema.integer(p["n_iter"], "params.n_iter", E, 1, 1_000_000)
    schema.real(p["emission_floor"], "params.emission_floor", E, 0.0, 1.0, high_open=True)
    schema.integer(p["min_length"], "params.min_length", E, 1, 10_000_000)
    if p["random_state"] is not None:
        schema.integer(p["random_state"], "params.random_state", E)
    schema.text(p["similarity"], "params.similarity", E, ("library", "gesture"))
    schema.real(p["neighbour_weight"], "params.neighbour_weight", E, 0.0, 1.0)
    schema.integer(p["max_tags"], "params.max_tags", E, 2)
    if seg_params is not None:
        schema.mapping(seg_params, "segmenter", E)
        missing = [k for k in _SEG_PARAMS if k not in seg_params]
        if missing:
            raise E(f"segmenter lacks {', '.join(missing)}")
        schema.real(seg_params["rate_hz"], "segmenter.rate_hz", E, 0.0, 100_000.0, low_open=True)
        for key in ("window_s", "threshold_factor", "max_length_s"):
            schema.real(seg_params[key], f"segmenter.{key}", E, 0.0, 3600.0, low_open=True)
        for key in ("min_length_s", "hold_s"):
            schema.real(seg_params[key], f"segmenter.{key}", E, 0.0, 3600.0)
    if pol is not None:
        schema.mapping(pol, "policy", E)
        schema.real(pol.get("alpha"), "policy.alpha", E, 0.0, 1.0, low_open=True)
        schema.real(pol.get("gamma"), "policy.gamma", E, 0.0, 1.0)
        schema.real(pol.get("epsilon_start"), "policy.epsilon_start", E, 0.0, 1.0)
        schema.real(pol.get("epsilon_after"), "policy.epsilon_after", E, 0.0, 1.0)
        schema.integer(pol.get("switch_after"), "policy.switch_after", E, 0)
        weights = schema.real_list(pol.get("weights"), "policy.weights", E, low=0.0, high=1.0)
        if not weights:
            raise E("policy.weights must list at least one weight")
        if "per_gesture" in pol:
            schema.boolean(pol["per_gesture"], "policy.per_gesture", E)
        schema.integer(pol.get("decisions"), "policy.decisions", E, 0)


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


def _discretiser(centres, hysteresis: float, ch_score: float) -> XMeansDiscretiser:
    hysteresis = schema.real(hysteresis, "discretisers[].hysteresis", LibraryFormatError, 0.0, 1.0, high_open=True)
    ch_score = schema.real(ch_score, "discretisers[].ch_score", LibraryFormatError)
    d = XMeansDiscretiser(hysteresis=hysteresis)
    centres = schema.finite_array(centres, "discretiser centres", LibraryFormatError)
    if centres.ndim != 1 or len(centres) < 2 or np.any(np.diff(centres) <= 0):
        raise LibraryFormatError("discretiser centres must be >= 2 increasing values")
    d.centres_, d.ch_score_, d.n_clusters_ = centres, float(ch_score), len(centres)
    mids = (centres[1:] + centres[:-1]) / 2.0
    half = d.hysteresis * np.diff(centres) / 2.0
    d.boundaries_, d.band_low_, d.band_high_ = mids, mids - half, mids + half
    return d


def _assemble(params, names, relevance, selected, discs, n_symbols, classes, models, selections,
              report, expected_features, seg_params, thresholds, pol, q, medians=None, rest=None, day_shift=None):
    if expected_features is not None and list(expected_features) != names:
        raise FeatureSetMismatchError(
            f"the library was trained on features {names[:4]}... ({len(names)}), not on the "
            f"expected {list(expected_features)[:4]}... ({len(list(expected_features))})")
    _check_settings(params, seg_params, pol)
    lib = GestureLibrary(**{k: params[k] if k in params else _PARAM_DEFAULTS[k] for k in _PARAMS},
                         feature_names=names)
    n_features = len(names)
    relevance = schema.finite_array(relevance, "relevance", LibraryFormatError)
    if relevance.shape != (n_features,):
        raise LibraryFormatError("relevance thresholds do not match the feature names")
    if not isinstance(selected, list) or not all(isinstance(v, int) and not isinstance(v, bool) for v in selected):
        raise LibraryFormatError("selected features must be a list of feature indices")
    selected = np.asarray(selected, dtype=int)
    if len(selected) == 0 or np.any(selected < 0) or np.any(selected >= n_features):
        raise LibraryFormatError("selected features out of range")
    if len(discs) != len(selected):
        raise LibraryFormatError("one discretiser per selected feature is required")
    counts = np.array([d.n_clusters_ for d in discs])
    if schema.integer(n_symbols, "n_symbols", LibraryFormatError, 1) != int(np.prod(counts)):
        raise LibraryFormatError("n_symbols is not the product of the cluster counts")
    if not classes or len(set(classes)) != len(classes) or len(models) != len(classes):
        raise LibraryFormatError("classes and models do not match")
    s = int(params["n_states"])
    lib.models_ = {}
    for c, m in zip(classes, models):
        lib.models_[c] = GestureHMM(_matrix(m[0], (s,), f"{c} startprob"),
                                    _matrix(m[1], (s, s), f"{c} transmat"),
                                    _matrix(m[2], (s, int(n_symbols)), f"{c} emissionprob"))
    lib.n_features_in_ = lib.n_channels_ = n_features
    lib.feature_names_in_ = names
    lib.relevance_ = relevance
    lib.classes_ = _class_array(list(classes))
    lib.selected_features_ = selected
    lib.selections_ = {c: [int(v) for v in sel] for c, sel in zip(classes, selections)}
    lib.discretisers_ = discs
    lib.cluster_counts_ = counts
    lib.n_symbols_ = int(n_symbols)
    lib.training_report_ = report
    lib.feature_medians_ = None
    if medians is not None:
        medians = schema.finite_array(medians, "feature medians", LibraryFormatError)
        if medians.shape != (len(classes), n_features):
            raise LibraryFormatError("feature medians need one row per class and one column per feature")
        lib.feature_medians_ = medians
    lib.rest_reference_ = lib.day_shift_ = None
    if (rest is None) != (day_shift is None):
        raise LibraryFormatError("a rest reference and a day shift are stored together or not at all")
    if rest is not None:
        rest = schema.finite_array(rest, "rest reference", LibraryFormatError)
        day_shift = schema.finite_array(day_shift, "day shift", LibraryFormatError)
        if rest.shape != (n_features,) or day_shift.shape != (len(selected),):
            raise LibraryFormatError("the rest reference needs one value per feature, the day shift one per "
                                     "selected feature")
        lib.rest_reference_, lib.day_shift_ = rest, day_shift
    segmenter = None
    if seg_params is not None:
        segmenter = EnergySegmenter(**{k: seg_params[k] for k in _SEG_PARAMS})
        thresholds = schema.finite_array(thresholds, "segmenter thresholds", LibraryFormatError)
        if thresholds.shape != (n_features,) or np.any(thresholds <= 0):
            raise LibraryFormatError("segmenter thresholds do not match the feature set")
        segmenter.thresholds_, segmenter.n_features_in_ = thresholds, n_features
        segmenter.reset()
    policy = None
    if pol is not None:
        try:   # files written before the CI groups were a parameter have eq. (18)'s
            groups = tuple((float(lo), float(hi)) for lo, hi in pol.get("ci_groups", CI_GROUPS))
        except (TypeError, ValueError):
            raise LibraryFormatError("SARSA CI groups are not [low, high] pairs") from None
        try:
            policy = SarsaWeight(pol["alpha"], pol["gamma"], pol["epsilon_start"],
                                 pol["epsilon_after"], pol["switch_after"], pol["weights"],
                                 per_gesture=bool(pol.get("per_gesture", True)), ci_groups=groups,
                                 reward=str(pol.get("reward", "ci")))
        except LibraryFormatError:
            raise
        except GestureError as exc:   # a setting the policy itself refuses: the file is damaged
            raise LibraryFormatError(f"SARSA policy: {exc}") from None
        q = np.asarray(q, dtype=float)
        if q.shape != policy.q_.shape or not np.all(np.isfinite(q)):
            raise LibraryFormatError("SARSA table has the wrong shape")
        policy.q_, policy.decisions_ = q, int(pol["decisions"])
    return lib, segmenter, policy


def _from_file(meta: dict, arrays: dict, expected_features):
    classes = list(meta["classes"])
    discs = [_discretiser(arrays[f"disc{i}_centres"], d["hysteresis"], d["ch_score"])
             for i, d in enumerate(meta["discretisers"])]
    models = [(arrays[f"hmm{k}_startprob"], arrays[f"hmm{k}_transmat"], arrays[f"hmm{k}_emissionprob"])
              for k in range(len(classes))]
    if len(meta["selections"]) != len(classes) or len(meta["training_report"]) != len(classes):
        raise LibraryFormatError("selections and training report need one entry per class")
    report = dict(zip(classes, meta["training_report"]))
    return _assemble(meta["params"], [str(n) for n in meta["feature_names"]], arrays["relevance"],
                     meta["selected_features"], discs, meta["n_symbols"], classes, models,
                     meta["selections"], report, expected_features, meta["segmenter"],
                     arrays.get("segmenter_thresholds"), meta["policy"], arrays.get("policy_q"),
                     arrays.get("feature_medians"), arrays.get("rest_reference"), arrays.get("day_shift"))


# -- the former JSON format (read only) ---------------------------------------------------------
def _canonical(payload: dict) -> bytes:
    return json.dumps(payload, sort_keys=True, separators=(",", ":"),
                      allow_nan=False).encode("utf-8")


def library_from_legacy_dict(doc, expected_features=None):
    """(library, segmenter or None, policy or None) from a document of the former JSON format
    (``{"format": "therblig-gesture-library", "version": 1, "sha256": ..., "payload": ...}``)."""
    if not isinstance(doc, dict) or doc.get("format") != LEGACY_FORMAT:
        raise LibraryFormatError(f"not a therblig gesture library (format must be {LEGACY_FORMAT!r})")
    if doc.get("version") != LEGACY_VERSION:
        raise LibraryFormatError(
            f"gesture library version {doc.get('version')!r} is not supported (this is "
            f"version {LEGACY_VERSION})")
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
        p = payload
        classes = [str(c) for c in p["classes"]]
        if set(classes) != set(p["models"]):
            raise LibraryFormatError("classes and models do not match")
        discs = [_discretiser(e["centres"], e["hysteresis"], e["ch_score"]) for e in p["discretisers"]]
        models = [(p["models"][c]["startprob"], p["models"][c]["transmat"], p["models"][c]["emissionprob"])
                  for c in classes]
        seg = p.get("segmenter")
        pol = p.get("policy")
        return _assemble(p["params"], [str(n) for n in p["feature_names"]], p["relevance"],
                         p["selected_features"], discs, p["n_symbols"], classes, models,
                         [p["selections"].get(c, []) for c in classes], p.get("training_report", {}),
                         expected_features, None if seg is None else seg["params"],
                         None if seg is None else seg["thresholds"], pol,
                         None if pol is None else pol["q"])
    except (KeyError, TypeError, IndexError, AttributeError) as exc:
        raise LibraryFormatError(f"gesture library is missing or has a malformed field: {exc}") from None


def _load_legacy(path, expected_features):
    with open(path, "rb") as fh:
        raw = fh.read(MAX_BYTES + 1)
    try:
        doc = parse_json(raw)
    except ValueError as exc:
        raise LibraryFormatError(
            f"{path} is not a gesture library (corrupt or truncated: {exc})"
        ) from None
    try:
        return library_from_legacy_dict(doc, expected_features)
    except GestureError as exc:
        if isinstance(exc, LibraryFormatError) and not str(exc).startswith(str(path)):
            raise LibraryFormatError(f"{path}: {exc}") from None
        raise
    except (ValueError, AttributeError) as exc:
        raise LibraryFormatError(f"{path}: gesture library has a malformed field: {exc}") from None
