"""Model files of :class:`~gestures.modern.MiniRocketRecogniser`: kind ``"minirocket"``.

The one format of :mod:`gestures.persistence` (sealed NPZ, JSON manifest, SHA-256 per array,
versioned, atomic, never pickled), layout version 2::

    meta:   {"class": "MiniRocketRecogniser", "params": constructor arguments,
             "classes": the labels as given, "n_channels": D, "length": L (the common length),
             "length_policy": "resample" or "pad" (how a sequence is brought to L; the learned
             ``length_policy_``), "length_policy_scores": {policy: cross-validated accuracy}
             (``{}`` when the policy was not chosen by cross-validation),
             "n_kernels": aeon's fitted kernel count, "max_dilations_per_kernel": aeon's setting,
             "n_samples_seen": the scaler's, "alpha": the ridge's chosen regularisation,
             "written_with": {"aeon": ..., "scikit-learn": ...}}
    arrays: aeon's fitted MiniRocket transform (its ``parameters``):
              n_channels_per_combination (84 x n_dilations,) int32 in [1, min(D, 9)]
              channel_indices (sum of the above,) int32 in [0, D)
              dilations (n_dilations,) int32, increasing, 8 x dilation <= L - 1
              n_features_per_dilation (n_dilations,) int32 >= 1
              biases (84 x sum(n_features_per_dilation),) float32
            scaler_mean, scaler_scale (> 0), scaler_var (F,)   the feature standardisation
            ridge_coef (C, F), ridge_intercept (C,); for two classes one margin: (F,), (1,)
            probe_x (n, D, L) float32, probe_features (n, F) float32   see below

aeon's transform runs compiled code that does not check its indices, so every index and
dilation is checked against the channel count and the length before the transform sees it.
``probe_x`` holds a few training series and ``probe_features`` what the saved transform made of
them; loading recomputes them and refuses a file whose rebuilt transform answers differently
(an aeon that keeps MiniRocket's state otherwise) -- up to a mean difference of 0.005 per
feature, because aeon compiles the transform with fast-math, whose sums may round otherwise on
another processor.  Every refusal is a :class:`MiniRocketModelFileError`.

Layout version 1 (written before the length policy existed) is still read: its parameters lack
``length_policy`` and ``cv`` and its series were resampled, so it loads as
``length_policy="resample"`` (``cv`` at its default) with ``length_policy_ = "resample"``, and
predicts as it did.
"""

from __future__ import annotations

import os

import numpy as np

from gestures.persistence import ModelFile, load_model, save_model
from gestures.recogniser_files import (FileReader, RecogniserFileError, choice, integer, labels_meta,
                                       library_versions, optional, saved_params)

__all__ = ["MiniRocketModelFileError", "KIND", "KIND_VERSION", "save_recogniser", "load_recogniser"]

KIND = "minirocket"
KIND_VERSION = 2
_READS = (1, 2)
_KERNELS = 84            # MiniRocket's fixed kernels
_PROBE_TOLERANCE = 0.005

PARAMS = {"n_kernels": integer(84, 10_000_000), "length": optional(integer(9, 10_000_000)),
          "length_policy": choice("auto", "resample", "pad"), "cv": integer(2, 10_000), "random_state": optional(integer())}
_V1_PARAMS = {"length_policy": "resample", "cv": 5}   # what a layout-1 file's recogniser did


class MiniRocketModelFileError(RecogniserFileError):
    """A MiniRocket recogniser file that is missing, damaged, foreign, newer or inconsistent."""


def save_recogniser(model, path: str | os.PathLike, probe=None):
    """Write a fitted :class:`~gestures.modern.MiniRocketRecogniser` to ``path`` (atomically).

    ``probe``: the series (a list of ``(T, D)`` arrays) whose features check the transform on
    loading; by default the first few the recogniser keeps for that (its training series)."""
    if type(model).__name__ != "MiniRocketRecogniser":
        raise MiniRocketModelFileError(f"a minirocket file holds a MiniRocketRecogniser, not a {type(model).__name__}")
    rocket, scaler, ridge = model.rocket_, model.scaler_, model.ridge_
    names = ("n_channels_per_combination", "channel_indices", "dilations", "n_features_per_dilation", "biases")
    arrays = dict(zip(names, rocket.parameters))
    if probe is None:
        probe_x = getattr(model, "probe_", np.zeros((0, model.n_channels_, model.length_)))
    else:
        from gestures.base import check_sequences

        probe_x = model._batch(check_sequences(probe, model.n_channels_), model.length_)
    probe_x = np.asarray(probe_x, dtype=np.float32)
    arrays.update(scaler_mean=scaler.mean_, scaler_scale=scaler.scale_, scaler_var=scaler.var_,
                  ridge_coef=ridge.coef_, ridge_intercept=np.atleast_1d(ridge.intercept_),
                  probe_x=probe_x, probe_features=rocket.transform(probe_x))
    meta = {"class": "MiniRocketRecogniser", "params": saved_params(model, MiniRocketModelFileError, PARAMS),
            "classes": labels_meta(model, MiniRocketModelFileError), "n_channels": int(model.n_channels_),
            "length": int(model.length_), "length_policy": model.length_policy_,
            "length_policy_scores": {k: float(v) for k, v in model.length_policy_scores_.items()},
            "n_kernels": int(rocket.n_kernels_),
            "max_dilations_per_kernel": int(rocket.max_dilations_per_kernel),
            "n_samples_seen": int(scaler.n_samples_seen_), "alpha": float(ridge.alpha_),
            "written_with": library_versions("aeon", "scikit-learn")}
    return save_model(path, ModelFile(KIND, KIND_VERSION, meta, {k: np.asarray(v) for k, v in arrays.items()}))


def _rocket(r: FileReader, params: dict, D: int, L: int):
    """aeon's MiniRocket with the file's fitted parameters, every index checked."""
    from gestures.modern.minirocket import _aeon_minirocket

    per_comb = r.array("n_channels_per_combination", (None,), "i", low=1, high=min(D, 9), dtype=np.int32)
    dilations = r.array("dilations", (None,), "i", low=1, high=max(1, (L - 1) // 8), dtype=np.int32)
    n_dil = len(dilations)
    if n_dil == 0 or np.any(np.diff(dilations) <= 0):
        r.fail("array 'dilations' must be a non-empty increasing list")
    per_dil = r.array("n_features_per_dilation", (n_dil,), "i", low=1, dtype=np.int32)
    if len(per_comb) != _KERNELS * n_dil:
        r.fail(f"array 'n_channels_per_combination' has {len(per_comb)} entries, expected {_KERNELS} x {n_dil}")
    channels = r.array("channel_indices", (int(per_comb.sum()),), "i", low=0, high=D - 1, dtype=np.int32)
    n_features = _KERNELS * int(per_dil.sum())
    biases = r.array("biases", (n_features,), dtype=np.float32)
    n_kernels = r.integer("n_kernels", low=_KERNELS, high=10_000_000)
    if n_features != n_kernels // _KERNELS * _KERNELS:
        r.fail(f"meta.n_kernels {n_kernels} does not match the {n_features} features of the transform")
    MiniRocket = _aeon_minirocket()
    rocket = MiniRocket(n_kernels=params["n_kernels"], max_dilations_per_kernel=r.integer(
        "max_dilations_per_kernel", low=1, high=10_000), n_jobs=1, random_state=params["random_state"])
    rocket.parameters = (per_comb, channels, dilations, per_dil, biases)
    rocket.n_kernels_, rocket._n_jobs, rocket.is_fitted = n_kernels, 1, True
    rocket.metadata_ = {"multivariate": D > 1, "missing_values": False, "unequal_length": False,
                        "n_cases": 1, "n_channels": D, "n_timepoints": L}
    return rocket, n_features


def load_recogniser(path: str | os.PathLike):
    """The MiniRocketRecogniser saved at ``path``, ready to predict (or :class:`MiniRocketModelFileError`)."""
    from sklearn.linear_model import RidgeClassifierCV
    from sklearn.preprocessing import LabelBinarizer, StandardScaler

    from gestures.modern import MiniRocketRecogniser
    from gestures.modern.minirocket import LENGTH_POLICIES

    f = load_model(path, KIND, _READS, MiniRocketModelFileError, what="MiniRocket recogniser")
    r = FileReader(f, path, MiniRocketModelFileError)
    r.text("class", choices=("MiniRocketRecogniser",))
    if f.kind_version == 1:
        saved = r.value("params")
        if isinstance(saved, dict) and not set(_V1_PARAMS) & set(saved):
            r.meta = dict(r.meta, params=dict(saved, **_V1_PARAMS), length_policy="resample", length_policy_scores={})
    params = r.params(MiniRocketRecogniser, PARAMS)
    policy = r.text("length_policy", choices=LENGTH_POLICIES)
    if params["length_policy"] != "auto" and policy != params["length_policy"]:
        r.fail(f"meta.length_policy {policy!r} is not the policy the parameters set ({params['length_policy']!r})")
    scores = r.value("length_policy_scores")
    if not isinstance(scores, dict) or not set(scores) <= set(LENGTH_POLICIES):
        r.fail(f"meta.length_policy_scores must map some of {', '.join(LENGTH_POLICIES)} to accuracies")
    scores = {k: r.real("length_policy_scores", k, low=0.0, high=1.0) for k in scores}
    model = MiniRocketRecogniser(**params)
    classes = r.labels()
    C, D = len(classes), r.integer("n_channels", low=1, high=100_000)
    L = r.integer("length", low=9, high=10_000_000)
    if params["length"] is not None and L != params["length"]:
        r.fail(f"meta.length {L} is not the length the parameters set ({params['length']})")
    rocket, F = _rocket(r, params, D, L)
    scaler = StandardScaler(with_mean=True)
    scaler.mean_ = r.array("scaler_mean", (F,))
    scaler.scale_ = r.array("scaler_scale", (F,), low=0.0, low_open=True)
    scaler.var_ = r.array("scaler_var", (F,), low=0.0)
    scaler.n_features_in_, scaler.n_samples_seen_ = F, r.integer("n_samples_seen", low=1)
    ridge = RidgeClassifierCV(alphas=np.logspace(-3, 3, 10))
    ridge.coef_ = r.array("ridge_coef", (F,) if C == 2 else (C, F))    # two classes: one margin
    ridge.intercept_ = r.array("ridge_intercept", (1,) if C == 2 else (C,))
    ridge.alpha_ = r.real("alpha", low=0.0, low_open=True)
    ridge.n_features_in_, ridge.classes_ = F, np.arange(C)
    ridge._label_binarizer = LabelBinarizer(pos_label=1, neg_label=-1).fit(np.arange(C))
    probe_x = r.array("probe_x", (None, D, L), dtype=np.float32)
    probe_f = r.array("probe_features", (len(probe_x), F), low=0.0, high=1.0, dtype=np.float32)
    if len(probe_x):
        try:
            answer = rocket.transform(probe_x)
        except Exception as exc:  # noqa: BLE001 - an aeon that keeps MiniRocket's state otherwise
            r.fail(f"the MiniRocket transform cannot be rebuilt with this aeon: {exc}")
        gap = float(np.abs(np.asarray(answer, dtype=np.float64) - probe_f).mean())
        if not gap <= _PROBE_TOLERANCE:
            r.fail(f"the rebuilt MiniRocket transform does not answer as the saved one did (mean feature "
                   f"difference {gap:.3g}; written with {r.meta.get('written_with')!r}, read with "
                   f"{library_versions('aeon', 'scikit-learn')})")
    model.length_, model.rocket_, model.scaler_, model.ridge_ = L, rocket, scaler, ridge
    model.length_policy_, model.length_policy_scores_ = policy, scores
    model.probe_ = probe_x
    model.classes_, model.n_channels_ = classes, D
    return model
