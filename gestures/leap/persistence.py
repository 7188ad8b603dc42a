"""Model files of seed 002's recognisers that learn plain arrays: ANBC, k-NN and N-D DTW.

One format for all, that of :mod:`gestures.persistence` (NPZ archive, JSON manifest, SHA-256
per array, versioned, written atomically, read without pickle), kind ``"leap-recogniser"``::

    meta:   {"class": "ANBCRecogniser" | "KNNPostureRecogniser" | "NDDTWRecogniser",
             "params": constructor arguments, "classes": the labels as given, "n_channels": D}
    arrays: ANBC     mu, sigma, w, thresholds
            k-NN     scaler_mean, scaler_scale, scaler_var, fit_x (standardised), fit_y
            ND-DTW   mean, scale, template_labels, thresholds, template.<i> (one per template)

Labels and parameters must be JSON values (strings, numbers, booleans, ``None``); anything
else is refused at save time.  ``SVMPostureRecogniser`` (an SVC's dual state) is not covered
yet.  Every unreadable, damaged or foreign file raises :class:`LeapModelFileError`.
"""

from __future__ import annotations

import os

import numpy as np

from gestures.errors import ModelFileError
from gestures.persistence import ModelFile, load_model, save_model

__all__ = ["LeapModelFileError", "save_recogniser", "load_recogniser", "KIND", "KIND_VERSION"]

KIND = "leap-recogniser"
KIND_VERSION = 1


class LeapModelFileError(ModelFileError):
    """A Leap recogniser file that is missing, damaged, of another version, or not one."""


def _classes():
    from gestures.leap import ANBCRecogniser, KNNPostureRecogniser, NDDTWRecogniser
    return {c.__name__: c for c in (ANBCRecogniser, KNNPostureRecogniser, NDDTWRecogniser)}


def _json_value(v, what: str):
    if isinstance(v, np.generic):
        v = v.item()
    if v is None or isinstance(v, (str, bool, int, float)):
        return v
    raise LeapModelFileError(f"cannot save {what} {v!r}: only strings, numbers, booleans and None are stored")


def save_recogniser(model, path: str | os.PathLike):
    """Write a fitted ANBC, k-NN or N-D DTW recogniser to ``path`` (atomically)."""
    from gestures.errors import NotFittedError

    name = type(model).__name__
    if name not in _classes():
        raise LeapModelFileError(f"no Leap model file for {name}; saved are: {', '.join(_classes())}")
    if not hasattr(model, "classes_"):
        raise NotFittedError(f"{name} is not fitted: nothing to save")
    params = {k: _json_value(v, f"parameter {k}") for k, v in model.get_params(deep=False).items()
              if not isinstance(v, (list, tuple, np.ndarray))}
    if name == "ANBCRecogniser" and model.weights is not None:
        raise LeapModelFileError("cannot save an ANBC with per-channel weights given as a parameter yet")
    meta = {"class": name, "params": params, "n_channels": int(model.n_channels_),
            "classes": [_json_value(c, "label") for c in model.classes_.tolist()]}
    if name == "ANBCRecogniser":
        arrays = {"mu": model.mu_, "sigma": model.sigma_, "w": model.w_, "thresholds": model.thresholds_}
    elif name == "KNNPostureRecogniser":
        scaler, knn = model.model_.steps[0][1], model.model_.steps[1][1]
        arrays = {"scaler_mean": scaler.mean_, "scaler_scale": scaler.scale_, "scaler_var": scaler.var_,
                  "fit_x": np.asarray(knn._fit_X), "fit_y": np.asarray(knn._y)}
        meta["n_neighbors_fit"] = int(knn.n_neighbors)
        meta["n_samples_seen"] = int(scaler.n_samples_seen_)
        meta["n_classes_fit"] = int(model.n_classes_fit_)
    else:
        arrays = {"mean": model.mean_, "scale": model.scale_, "template_labels": model.template_labels_,
                  "thresholds": model.thresholds_}
        arrays.update({f"template.{i}": t for i, t in enumerate(model.templates_)})
        meta["n_templates"] = len(model.templates_)
    return save_model(path, ModelFile(KIND, KIND_VERSION, meta, {k: np.asarray(v) for k, v in arrays.items()}))


def load_recogniser(path: str | os.PathLike):
    """The recogniser saved at ``path``, ready to predict (or :class:`LeapModelFileError`)."""
    f = load_model(path, KIND, (KIND_VERSION,), LeapModelFileError, what="Leap recogniser")
    meta, a = f.meta, f.arrays
    cls = _classes().get(meta.get("class"))
    if cls is None:
        raise LeapModelFileError(f"{path}: unknown recogniser class {meta.get('class')!r}")
    try:
        model = cls(**meta["params"])
        classes = meta["classes"]
        model.classes_ = np.array(classes, dtype=object) if len({type(c) for c in classes}) > 1 else np.array(classes)
        model.n_channels_ = int(meta["n_channels"])
        if cls.__name__ == "ANBCRecogniser":
            model.mu_, model.sigma_, model.w_, model.thresholds_ = a["mu"], a["sigma"], a["w"], a["thresholds"]
        elif cls.__name__ == "KNNPostureRecogniser":
            from sklearn.neighbors import KNeighborsClassifier
            from sklearn.pipeline import Pipeline
            from sklearn.preprocessing import StandardScaler

            scaler = StandardScaler()
            scaler.mean_, scaler.scale_, scaler.var_ = a["scaler_mean"], a["scaler_scale"], a["scaler_var"]
            scaler.n_features_in_, scaler.n_samples_seen_ = a["fit_x"].shape[1], int(meta["n_samples_seen"])
            knn = KNeighborsClassifier(n_neighbors=int(meta["n_neighbors_fit"])).fit(a["fit_x"], a["fit_y"])
            model.model_ = Pipeline([("standardscaler", scaler), ("kneighborsclassifier", knn)])
            model.n_classes_fit_ = int(meta["n_classes_fit"])
        else:
            model.mean_, model.scale_ = a["mean"], a["scale"]
            model.template_labels_, model.thresholds_ = a["template_labels"], a["thresholds"]
            model.templates_ = [np.ascontiguousarray(a[f"template.{i}"], dtype=np.double)
                                for i in range(int(meta["n_templates"]))]
    except (KeyError, TypeError, ValueError) as exc:
        raise LeapModelFileError(f"{path}: the {meta.get('class')} file is incomplete or inconsistent: {exc}") from None
    return model
