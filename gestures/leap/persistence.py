"""Model files of seed 002's recognisers: the posture SVM, k-NN and ANBC, and N-D DTW.

One format for all, that of :mod:`gestures.persistence` (sealed NPZ archive, JSON manifest,
SHA-256 per array, versioned, written atomically, read without pickle), kind
``"leap-recogniser"``, layout version 1::

    meta:   {"class": "SVMPostureRecogniser" | "KNNPostureRecogniser" | "ANBCRecogniser" | "NDDTWRecogniser",
             "params": constructor arguments, "classes": the labels as given, "n_channels": D, ...}
    arrays: SVM      scaler_mean, scaler_scale, scaler_var; the fitted SVC's arrays: support (int32),
                     support_vectors, n_support (int32), dual_coef, intercept (libsvm's signs),
                     gamma (the kernel's), n_iter (int32); probe_decision (see below)
            k-NN     scaler_mean, scaler_scale, scaler_var, fit_x (standardised), fit_y
            ANBC     mu, sigma, w, thresholds
            ND-DTW   mean, scale, template_labels, thresholds, template.<i> (one per template)

The SVM is rebuilt as a scikit-learn ``SVC`` from its fitted arrays (never unpickled) and
predicts bit for bit as the saved one: ``probe_decision`` holds the saved SVC's decision values
on its own support vectors, and loading refuses a file whose rebuilt SVC answers differently
(a scikit-learn whose SVC keeps its state otherwise).  Every setting and every array is
checked (:class:`gestures.recogniser_files.FileReader`): dtypes, shapes against the class and
channel counts, spreads positive, indices in range, everything finite.  Labels and
parameters must be JSON scalars; anything else is refused when saving.  Every unreadable,
damaged, foreign or inconsistent file raises :class:`LeapModelFileError`.
"""

from __future__ import annotations

import os

import numpy as np

from gestures.persistence import ModelFile, load_model, save_model
from gestures.recogniser_files import (FileReader, RecogniserFileError, boolean, choice, either, integer,
                                       labels_meta, library_versions, null_only, optional, real, saved_params,
                                       scalar)

__all__ = ["LeapModelFileError", "save_recogniser", "load_recogniser", "KIND", "KIND_VERSION"]

KIND = "leap-recogniser"
KIND_VERSION = 1
_MAX_TEMPLATES = 1_000_000


class LeapModelFileError(RecogniserFileError):
    """A Leap recogniser file that is missing, damaged, of another version, or not one."""


def _classes():
    from gestures.leap import ANBCRecogniser, KNNPostureRecogniser, NDDTWRecogniser, SVMPostureRecogniser
    return {c.__name__: c for c in (SVMPostureRecogniser, KNNPostureRecogniser, ANBCRecogniser, NDDTWRecogniser)}


_POOL = choice("median", "mean")
PARAMS = {
    "SVMPostureRecogniser": {"C": real(0.0, low_open=True), "gamma": either(choice("scale", "auto"), real(0.0, low_open=True)),
                             "pool": _POOL},
    "KNNPostureRecogniser": {"n_neighbors": integer(1), "pool": _POOL},
    "ANBCRecogniser": {"null_rejection": boolean(), "null_rejection_coeff": real(), "null_label": scalar(),
                       "weights": null_only("per-channel weights are stored in array 'w'"),
                       "min_sigma": real(0.0, low_open=True), "pool": _POOL},
    "NDDTWRecogniser": {"window": optional(real(0.0, 1.0, low_open=True)), "templates": choice("all", "medoid"),
                        "null_rejection": boolean(), "null_rejection_coeff": real(), "null_label": scalar(),
                        "standardise": boolean()},
}


def _scaler_arrays(scaler) -> dict:
    return {"scaler_mean": scaler.mean_, "scaler_scale": scaler.scale_, "scaler_var": scaler.var_}


def save_recogniser(model, path: str | os.PathLike):
    """Write a fitted SVM, k-NN, ANBC or N-D DTW recogniser to ``path`` (atomically)."""
    name = type(model).__name__
    if name not in _classes():
        raise LeapModelFileError(f"no Leap model file for {name}; saved are: {', '.join(_classes())}")
    if name == "ANBCRecogniser" and model.weights is not None:
        raise LeapModelFileError("cannot save an ANBC with per-channel weights given as a parameter yet")
    meta = {"class": name, "classes": labels_meta(model, LeapModelFileError),
            "params": saved_params(model, LeapModelFileError, PARAMS[name]), "n_channels": int(model.n_channels_)}
    if name == "SVMPostureRecogniser":
        scaler, svc = model.model_.steps[0][1], model.model_.steps[1][1]
        arrays = dict(_scaler_arrays(scaler), support=svc.support_, support_vectors=svc.support_vectors_,
                      n_support=svc._n_support, dual_coef=svc._dual_coef_, intercept=svc._intercept_,
                      gamma=np.float64(svc._gamma), n_iter=svc.n_iter_,
                      probe_decision=svc.decision_function(svc.support_vectors_))
        meta.update(n_samples_seen=int(scaler.n_samples_seen_), n_train=int(svc.shape_fit_[0]),
                    written_with=library_versions("scikit-learn"))
    elif name == "KNNPostureRecogniser":
        scaler, knn = model.model_.steps[0][1], model.model_.steps[1][1]
        arrays = dict(_scaler_arrays(scaler), fit_x=np.asarray(knn._fit_X), fit_y=np.asarray(knn._y))
        meta.update(n_neighbors_fit=int(knn.n_neighbors), n_samples_seen=int(scaler.n_samples_seen_),
                    n_classes_fit=int(model.n_classes_fit_))
    elif name == "ANBCRecogniser":
        arrays = {"mu": model.mu_, "sigma": model.sigma_, "w": model.w_, "thresholds": model.thresholds_}
    else:
        arrays = {"mean": model.mean_, "scale": model.scale_, "template_labels": model.template_labels_,
                  "thresholds": model.thresholds_}
        arrays.update({f"template.{i}": t for i, t in enumerate(model.templates_)})
        meta["n_templates"] = len(model.templates_)
    return save_model(path, ModelFile(KIND, KIND_VERSION, meta, {k: np.asarray(v) for k, v in arrays.items()}))


def _scaler(r: FileReader, D: int):
    from sklearn.preprocessing import StandardScaler

    scaler = StandardScaler()
    scaler.mean_ = r.array("scaler_mean", (D,))
    scaler.scale_ = r.array("scaler_scale", (D,), low=0.0, low_open=True)
    scaler.var_ = r.array("scaler_var", (D,), low=0.0)
    scaler.n_features_in_ = D
    scaler.n_samples_seen_ = r.integer("n_samples_seen", low=1)
    return scaler


def _svc(r: FileReader, params: dict, K: int, D: int):
    """The fitted SVC rebuilt from its arrays, checked to answer as the saved one did."""
    from sklearn.svm import SVC

    sv = r.array("support_vectors", (None, D), dtype=np.float64)
    n_sv = len(sv)
    n_train = r.integer("n_train", low=max(n_sv, K))
    support = r.array("support", (n_sv,), "i", low=0, high=n_train - 1, dtype=np.int32)
    n_support = r.array("n_support", (K,), "i", low=0, dtype=np.int32)
    if int(n_support.sum()) != n_sv:
        r.fail(f"array 'n_support' sums to {int(n_support.sum())}, but there are {n_sv} support vectors")
    pairs = K * (K - 1) // 2
    svc = SVC(C=params["C"], gamma=params["gamma"], decision_function_shape="ovr")
    svc.support_, svc.support_vectors_, svc._n_support = support, sv, n_support
    svc._dual_coef_ = r.array("dual_coef", (K - 1, n_sv), dtype=np.float64)
    svc._intercept_ = r.array("intercept", (pairs,), dtype=np.float64)
    gamma = r.array("gamma", (), low=0.0, low_open=True, dtype=np.float64)
    svc._gamma = float(gamma)
    svc.n_iter_ = svc._num_iter = r.array("n_iter", (pairs,), "i", low=0, dtype=np.int32)
    sign = -1.0 if K == 2 else 1.0     # scikit-learn's public binary coefficients have the other sign
    svc.dual_coef_, svc.intercept_ = sign * svc._dual_coef_, sign * svc._intercept_
    svc._probA = svc._probB = np.empty(0, dtype=np.float64)
    svc._sparse, svc._effective_probability, svc.fit_status_ = False, False, 0
    svc.classes_, svc.class_weight_ = np.arange(K), np.ones(K)
    svc.shape_fit_, svc.n_features_in_ = (n_train, D), D
    probe = r.array("probe_decision", (n_sv, K) if K > 2 else (n_sv,), dtype=np.float64)
    try:
        answer = svc.decision_function(sv)
    except Exception as exc:  # noqa: BLE001 - a scikit-learn that keeps an SVC's state otherwise
        r.fail(f"the SVC cannot be rebuilt from its arrays with this scikit-learn: {exc}")
    if not np.array_equal(answer, probe):
        written = r.meta.get("written_with")
        r.fail(f"the rebuilt SVC does not answer as the saved one did (written with {written!r}, "
               f"read with scikit-learn {library_versions('scikit-learn')['scikit-learn']})")
    return svc


def load_recogniser(path: str | os.PathLike):
    """The recogniser saved at ``path``, ready to predict (or :class:`LeapModelFileError`)."""
    f = load_model(path, KIND, (KIND_VERSION,), LeapModelFileError, what="Leap recogniser")
    r = FileReader(f, path, LeapModelFileError)
    name = r.text("class", choices=tuple(_classes()))
    cls = _classes()[name]
    model = cls(**r.params(cls, PARAMS[name]))
    classes = r.labels()
    K, D = len(classes), r.integer("n_channels", low=1)
    if name in ("SVMPostureRecogniser", "KNNPostureRecogniser"):
        from sklearn.pipeline import Pipeline

        scaler = _scaler(r, D)
        if name == "SVMPostureRecogniser":
            model.model_ = Pipeline([("standardscaler", scaler), ("svc", _svc(r, model.get_params(), K, D))])
        else:
            from sklearn.neighbors import KNeighborsClassifier

            fit_x = r.array("fit_x", (None, D))
            fit_y = r.array("fit_y", (len(fit_x),), "i", low=0, high=K - 1)
            if set(fit_y.tolist()) != set(range(K)):
                r.fail(f"array 'fit_y' must hold every one of the {K} classes")
            if r.integer("n_classes_fit", low=K, high=K) != K:  # pragma: no cover - bounds above
                r.fail("meta.n_classes_fit does not match the classes")
            k = r.integer("n_neighbors_fit", low=1, high=len(fit_x))
            model.model_ = Pipeline([("standardscaler", scaler),
                                     ("kneighborsclassifier", KNeighborsClassifier(n_neighbors=k).fit(fit_x, fit_y))])
            model.n_classes_fit_ = K
    elif name == "ANBCRecogniser":
        model.mu_ = r.array("mu", (K, D))
        model.sigma_ = r.array("sigma", (K, D), low=0.0, low_open=True)
        model.w_ = r.array("w", (K, D), low=0.0)
        model.thresholds_ = r.array("thresholds", (K,))
    else:
        n = r.integer("n_templates", low=K, high=_MAX_TEMPLATES)
        model.mean_ = r.array("mean", (D,))
        model.scale_ = r.array("scale", (D,), low=0.0, low_open=True)
        labels = r.array("template_labels", (n,), "i", low=0, high=K - 1)
        if set(labels.tolist()) != set(range(K)):
            r.fail(f"array 'template_labels' must give every one of the {K} classes a template")
        model.template_labels_ = labels
        model.thresholds_ = r.array("thresholds", (K,))
        model.templates_ = [np.ascontiguousarray(r.array(f"template.{i}", (None, D)), dtype=np.double)
                            for i in range(n)]
        if any(len(t) == 0 for t in model.templates_):
            r.fail("a template holds no samples")
    model.classes_, model.n_channels_ = classes, D
    return model
