"""Readers of the former hand-model files (read only), for ``therblig models convert``.

Before :mod:`gestures.persistence`, the shipped models were a folder: ``manifest_v1.json``
(``therblig-hand-models`` version 1: settings and the two file names), ``skin_gmm_v1.npz`` (NPZ
with a JSON ``metadata_json``) and ``cnn_v1.pt`` (a torch file: format tag, classes, settings and
the state dict(s), read with ``weights_only=True``).  :func:`load_legacy_models` reads such a
folder into the recogniser with exactly the arithmetic the former readers used, so a re-saved
model predicts bit for bit as before.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import torch

from gestures.errors import HandModelFileError
from gestures.hand_images.classes import HAND_SHAPES
from gestures.hand_images.cnn import _SETTINGS, CNNClassifier
from gestures.hand_images.files import decode_json, load_npz
from gestures.hand_images.skin import GMMSkinModel

__all__ = ["load_legacy_models", "load_legacy_skin", "load_legacy_cnn"]


def load_legacy_skin(path: str | os.PathLike) -> GMMSkinModel:
    arrays = load_npz(path, required=("metadata_json", "skin_weights", "skin_means", "skin_covariances",
                                      "background_weights", "background_means", "background_covariances"))
    meta = decode_json(arrays.pop("metadata_json"), path)
    if meta.get("format") != "therblig-skin-gmm" or meta.get("version") != 1:
        raise HandModelFileError(f"{path}: not a therblig-skin-gmm v1 file")
    return GMMSkinModel.from_file(meta, arrays, path)


def load_legacy_cnn(path: str | os.PathLike) -> CNNClassifier:
    try:
        blob = torch.load(os.fspath(path), map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise HandModelFileError(f"{path}: no such file") from None
    except Exception as exc:  # noqa: BLE001 - truncated zip, unpickling refused, ...
        raise HandModelFileError(f"{path}: not a readable CNN weights file: {exc}") from None
    if not isinstance(blob, dict) or blob.get("format") != "therblig-hand-cnn" or blob.get("version") not in (1, 2):
        raise HandModelFileError(f"{path}: not a therblig-hand-cnn v1 or v2 file")
    if list(blob.get("classes", [])) != list(HAND_SHAPES):
        raise HandModelFileError(f"{path}: trained for classes {blob.get('classes')}, not {list(HAND_SHAPES)}")
    settings = dict(blob.get("settings", {}))
    kwargs = {k: settings[k] for k in _SETTINGS if k in settings}
    if blob["version"] == 1:
        kwargs["test_views"] = ()   # v1 predicted from the crop alone; its thresholds were set so
    model = CNNClassifier(**kwargs)
    states = [blob.get("state_dict")] if blob["version"] == 1 else blob.get("members")
    if not isinstance(states, list) or not states:
        raise HandModelFileError(f"{path}: holds no network weights")
    model._restore(states, path)
    return model


def load_legacy_models(manifest: str | os.PathLike):
    """The recogniser of a former ``manifest_v1.json`` and the files it names."""
    from gestures.hand_images.recogniser import HandImageRecogniser

    manifest = Path(manifest)
    try:
        spec = json.loads(manifest.read_text())
    except FileNotFoundError:
        raise HandModelFileError(f"{manifest}: no such manifest") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise HandModelFileError(f"{manifest}: not valid JSON: {exc}") from None
    if spec.get("format") != "therblig-hand-models" or spec.get("version") != 1:
        raise HandModelFileError(f"{manifest}: not a therblig-hand-models v1 manifest")
    try:
        settings = dict(crop_m=float(spec["crop_m"]), confident=float(spec["confident"]),
                        floor=float(spec["floor"]), max_distance=int(spec["max_distance"]),
                        size_normalise=spec.get("size_normalise"), teacher_weight=spec.get("teacher_weight"))
        skin = load_legacy_skin(manifest.parent / spec["skin"])
        cnn = load_legacy_cnn(manifest.parent / spec["cnn"])
    except (KeyError, TypeError, ValueError) as exc:
        raise HandModelFileError(f"{manifest}: missing or malformed entry: {exc}") from None
    return HandImageRecogniser.from_stages(skin, cnn, **settings), str(spec.get("note", ""))
