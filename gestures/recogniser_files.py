"""Model files of the sequence recognisers: the checks every kind's loader shares, and one
``save_recogniser`` / ``load_recogniser`` for all of them.

Every recogniser of ``gestures/`` is saved in the one format of :mod:`gestures.persistence`
(sealed NPZ archive, JSON manifest, SHA-256 per array, versioned, written atomically, never
pickled), each kind in its own module with its own error class:

=====================  ==========================================  ===============================
kind                   recognisers                                 module
=====================  ==========================================  ===============================
``leap-recogniser``    SVM, k-NN, ANBC postures; N-D DTW           :mod:`gestures.leap.persistence`
``discrete-hmm``       :class:`~gestures.discrete_hmm.DiscreteHMMRecogniser`  :mod:`gestures.discrete_hmm_files`
``laban-hmm``          :class:`~gestures.skeleton.LabanHMMRecogniser`        :mod:`gestures.skeleton.persistence`
``minirocket``         :class:`~gestures.modern.MiniRocketRecogniser`        :mod:`gestures.modern.persistence`
``imu-lower-hmm``      ``LowerHMMClassifier``, ``IsolatedImuRecogniser``    :mod:`gestures.imu.lower_files`
=====================  ==========================================  ===============================

A loader trusts nothing but the checksums: :class:`FileReader` checks every setting's type and
range (the recogniser's constructor arguments against the kind's :data:`ParamSpec`) and every
array's dtype, shape, range and finiteness, and refuses with the kind's error class naming the
field (``meta.params.n_states must be >= 1, got 0``; ``array 'transmat' has shape (3, 4, 4),
expected (3, 5, 5)``).  Labels and settings are JSON scalars (strings, numbers, booleans,
``None``); anything else is refused when saving.
"""

from __future__ import annotations

import importlib
import inspect
import os
from typing import Any, Callable

import numpy as np

from common import schema
from gestures.errors import ModelFileError, NotFittedError
from gestures.persistence import ModelFile

__all__ = ["RecogniserFileError", "FileReader", "ParamSpec", "json_scalar", "saved_params", "labels_meta",
           "KINDS", "save_recogniser", "load_recogniser", "library_versions"]

# kind -> (module, the classes it saves); the module defines save_recogniser, load_recogniser
KINDS: dict[str, tuple[str, tuple[str, ...]]] = {
    "leap-recogniser": ("gestures.leap.persistence",
                        ("SVMPostureRecogniser", "KNNPostureRecogniser", "ANBCRecogniser", "NDDTWRecogniser")),
    "discrete-hmm": ("gestures.discrete_hmm_files", ("DiscreteHMMRecogniser",)),
    "laban-hmm": ("gestures.skeleton.persistence", ("LabanHMMRecogniser",)),
    "minirocket": ("gestures.modern.persistence", ("MiniRocketRecogniser",)),
    "imu-lower-hmm": ("gestures.imu.lower_files", ("LowerHMMClassifier", "IsolatedImuRecogniser")),
}


class RecogniserFileError(ModelFileError):
    """A sequence recogniser's model file is missing, damaged, foreign, of a newer version or
    holds values the recogniser cannot use (each kind raises its own subclass)."""


# -- saving ---------------------------------------------------------------------------------
def json_scalar(value, what: str, error: type[ModelFileError]):
    """``value`` as a JSON scalar, or ``error`` (a label or setting that a file cannot hold)."""
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, (str, bool, int)):
        return value
    if isinstance(value, float) and np.isfinite(value):
        return value
    raise error(f"cannot save {what} {value!r}: only strings, finite numbers, booleans and None are stored"[:300])


def saved_params(model, error: type[ModelFileError], spec: "ParamSpec") -> dict:
    """The constructor arguments of ``model`` as JSON scalars, each one that the loader's
    ``spec`` accepts (so that a file written always loads; a list or array is refused)."""
    out = {}
    for k, v in model.get_params(deep=False).items():
        out[k] = json_scalar(v, f"parameter {k}", error)
        try:
            spec[k](out[k], f"parameter {k}", error)
        except error as exc:
            raise error(f"cannot save {type(model).__name__}: {exc}"[:400]) from None
    return out


def labels_meta(model, error: type[ModelFileError]) -> list:
    if not hasattr(model, "classes_"):
        raise NotFittedError(f"{type(model).__name__} is not fitted: nothing to save")
    return [json_scalar(c, "label", error) for c in model.classes_.tolist()]


def library_versions(*names: str) -> dict:
    """The versions of the packages whose fitted state a file holds (told in refusals)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in names:
        try:
            out[name] = version(name)
        except PackageNotFoundError:  # pragma: no cover
            out[name] = "unknown"
    return out


# -- loading --------------------------------------------------------------------------------
ParamSpec = dict[str, Callable[[Any, str, type], Any]]   # constructor argument -> its check


def integer(low=None, high=None):
    return lambda v, f, e: schema.integer(v, f, e, low, high)


def real(low=None, high=None, low_open=False, high_open=False):
    return lambda v, f, e: schema.real(v, f, e, low, high, low_open, high_open)


def choice(*values):
    return lambda v, f, e: schema.text(v, f, e, values)


def boolean():
    return lambda v, f, e: schema.boolean(v, f, e)


def optional(check):
    return lambda v, f, e: None if v is None else check(v, f, e)


def either(*checks):
    """The first of ``checks`` that accepts the value (the refusal names the last one's rule)."""
    def check(v, f, e):
        for c in checks[:-1]:
            try:
                return c(v, f, e)
            except e:
                pass
        return checks[-1](v, f, e)
    return check


def null_only(why: str):
    """A setting that a file stores only as null (its value lives elsewhere: ``why``)."""
    def check(v, f, e):
        if v is not None:
            raise e(f"{f} must be null ({why})")
        return None
    return check


def scalar():
    """Any JSON scalar (a null label, for example)."""
    def check(v, f, e):
        if v is None or isinstance(v, (str, bool, int, float)):
            return v
        raise e(f"{f} must be a string, number, boolean or null, got {type(v).__name__}")
    return check


class FileReader:
    """Checked access to a loaded :class:`~gestures.persistence.ModelFile`: every accessor
    checks one field and raises ``error`` naming the file and the field."""

    def __init__(self, model_file: ModelFile, path, error: type[ModelFileError]):
        self.file, self.path, self.error = model_file, path, error
        self.meta, self.where = model_file.meta, "meta"

    def section(self, *keys) -> "FileReader":
        """A reader of the JSON object at ``meta.<keys>`` (same file, arrays and error)."""
        node = self.value(*keys)
        if not isinstance(node, dict):
            self.fail(f"{self.where}.{'.'.join(keys)} must be a JSON object")
        sub = FileReader(self.file, self.path, self.error)
        sub.meta, sub.where = node, f"{self.where}.{'.'.join(keys)}"
        return sub

    def fail(self, message: str):
        raise self.error(f"{self.path}: {message}"[:500])

    def _checked(self, check, *args, **kwargs):
        """``check(*args, error, **kwargs)`` with the file's name before its refusal."""
        try:
            return check(*args, self.error, **kwargs)
        except self.error as exc:
            self.fail(str(exc))

    def value(self, *keys):
        node, where = self.meta, self.where
        for key in keys:
            if not isinstance(node, dict) or key not in node:
                self.fail(f"{where}.{key} is missing")
            node, where = node[key], f"{where}.{key}"
        return node

    def integer(self, *keys, low=None, high=None) -> int:
        return self._checked(schema.integer, self.value(*keys), ".".join((self.where,) + keys), low=low, high=high)

    def real(self, *keys, **bounds) -> float:
        return self._checked(schema.real, self.value(*keys), ".".join((self.where,) + keys), **bounds)

    def text(self, *keys, choices=None) -> str:
        return self._checked(schema.text, self.value(*keys), ".".join((self.where,) + keys), choices=choices)

    def params(self, cls: type, spec: ParamSpec) -> dict:
        """The constructor arguments of ``cls`` in ``meta.params``: exactly its parameters,
        each accepted by its check in ``spec``."""
        params = self.value("params")
        if not isinstance(params, dict):
            self.fail(f"{self.where}.params must be a JSON object")
        names = [p for p in inspect.signature(cls.__init__).parameters if p != "self"]
        missing = [n for n in names if n not in params]
        unknown = [k for k in params if k not in names]
        if missing or unknown:
            self.fail(f"{self.where}.params does not match {cls.__name__}'s parameters "
                      f"(missing: {', '.join(missing) or 'none'}; unknown: {', '.join(map(str, unknown)) or 'none'})")
        return {n: self._checked(spec[n], params[n], f"{self.where}.params.{n}") for n in names}

    def labels(self, key: str = "classes") -> np.ndarray:
        """The class labels as ``fit`` gave them: at least two distinct JSON scalars."""
        classes = self.value(key)
        if not isinstance(classes, list) or len(classes) < 2:
            self.fail(f"{self.where}.{key} must be a list of at least two labels")
        for c in classes:
            if not (c is None or isinstance(c, (str, bool, int, float))):
                self.fail(f"{self.where}.{key} holds {type(c).__name__} {c!r}; labels are strings, numbers, booleans or null"[:300])
        if len(set(classes)) != len(classes):          # as fit counts them (1 == 1.0 == True)
            self.fail(f"{self.where}.{key} holds a label twice")
        return np.array(classes, dtype=object) if len({type(c) for c in classes}) > 1 else np.array(classes)

    def array(self, name: str, shape: tuple | None = None, kind: str = "f", low=None, high=None,
              low_open: bool = False, dtype=None) -> np.ndarray:
        """Array ``name``: its dtype kind (``"f"`` real, ``"i"`` integer), exact ``dtype`` if
        given, ``shape`` (``None`` matches any length), finite and within ``[low, high]``."""
        a = self.file.arrays.get(name)
        if a is None:
            self.fail(f"array {name!r} is missing")
        if dtype is not None and a.dtype != np.dtype(dtype):
            self.fail(f"array {name!r} has dtype {a.dtype}, expected {np.dtype(dtype)}")
        if kind == "i" and a.dtype.kind not in "iu":
            self.fail(f"array {name!r} must hold integers, got dtype {a.dtype}")
        if kind == "f" and a.dtype.kind != "f":
            self.fail(f"array {name!r} must hold real numbers, got dtype {a.dtype}")
        return self._checked(schema.finite_array, a, f"array {name!r}", shape=shape, low=low, high=high,
                             low_open=low_open)

    def stochastic(self, name: str, shape: tuple) -> np.ndarray:
        """Array ``name`` of probabilities whose last axis sums to 1."""
        self.array(name, shape, "f", 0.0, 1.0 + 1e-6)
        return self._checked(schema.stochastic, self.file.arrays[name], f"array {name!r}", shape=shape)


# -- one entry point for every kind ------------------------------------------------------------
def _module_for(model) -> Any:
    name = type(model).__name__
    for module, classes in KINDS.values():
        if name in classes:
            return importlib.import_module(module)
    saved = ", ".join(c for _, classes in KINDS.values() for c in classes)
    raise RecogniserFileError(f"no model file for {name}; saved here are: {saved}")


def save_recogniser(model, path: str | os.PathLike):
    """Save any fitted sequence recogniser of ``gestures/`` in its kind's file (atomically)."""
    return _module_for(model).save_recogniser(model, path)


def load_recogniser(path: str | os.PathLike):
    """The recogniser saved at ``path``, whatever its kind (see :data:`KINDS`), ready to predict.

    The kind is read from the file's manifest; the kind's own loader then checks everything
    and raises its error class (a :class:`RecogniserFileError`)."""
    from gestures.persistence import model_kind

    kind = model_kind(path, RecogniserFileError)
    if kind not in KINDS:
        raise RecogniserFileError(f"{path}: holds a {kind!r} model, not a sequence recogniser "
                                  f"({', '.join(KINDS)})"[:400])
    return importlib.import_module(KINDS[kind][0]).load_recogniser(path)
