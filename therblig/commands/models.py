"""Rebuild or convert the trained models that ship with therblig.

``rebuild`` retrains every shipped model from the simulators with the settings it was made
with, and writes it in the one model-file format of gestures/persistence.py:

* imu (gestures/imu/data/recogniser.npz): the multilayer recogniser of seed 001 trained on the
  simulated users 0-2 of population 0, sessions 0-4 for training and 5-6 for validation
  (gestures/imu/pretrained.py); one to two minutes;
* hand-images (gestures/hand_images/models/hand_images.npz): the skin GMM and the CNN of seed 004
  trained on 8 rendered subjects, 100 images per shape and subject, 200 epochs, one network,
  seed 0 (scenes/hand/training.py SHIPPED); about 15 minutes on two cores.

Without --out the shipped files are replaced (atomically); --out DIR writes them there instead.

``info FILE`` loads any model file of therblig with its own checked loader and tells what it
holds: its kind and layout version, the recogniser's class, labels and channel count, its
arrays and whether it is sealed.  The kinds: imu-recogniser, hand-images, hand-cnn, skin-gmm,
gesture-library, and the sequence recognisers' leap-recogniser (posture SVM, k-NN, ANBC,
N-D DTW), discrete-hmm, laban-hmm (skeleton commands), minirocket and
imu-lower-hmm (the IMU lower HMMs alone or on raw recordings at any rate)
(gestures/recogniser_files.py).

``convert FILE`` re-saves a model file of a former format (the IMU model .npz of the former format
version 3, a hand-model manifest_v1.json with its skin and CNN files, a glove gesture library
of the JSON format) in the current format, with the same weights: its predictions are bit for
bit those of the old file.

examples:
  therblig models rebuild --only imu --out /tmp/models
  therblig models rebuild                      (everything, in place; about 17 minutes)
  therblig models convert old/manifest_v1.json --out gestures/hand_images/models/hand_images.npz
  therblig models info postures.npz --json
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from common.errors import TherbligError

MODELS = ("imu", "hand-images")


class ModelsCommandError(TherbligError, ValueError):
    """A models command that cannot be carried out as asked."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    rebuild = sub.add_parser("rebuild", help="retrain the shipped models from the simulators",
                             description="Retrain the shipped models with the settings they were made with.")
    rebuild.add_argument("--only", choices=MODELS, help="rebuild one model (default: all)")
    rebuild.add_argument("--out", metavar="DIR", help="write the files into DIR instead of replacing the shipped ones")
    rebuild.add_argument("--per-class", type=int, default=None,
                         help="hand-images: rendered images per shape and subject (shipped: 100; smaller for a try)")
    rebuild.add_argument("--epochs", type=int, default=None, help="hand-images: CNN epochs (shipped: 200)")
    rebuild.add_argument("--json", action="store_true", help="print one JSON object")
    convert = sub.add_parser("convert", help="re-save a model file of a former format",
                             description="Re-save a former model file in the current format (same weights).")
    convert.add_argument("source", metavar="FILE",
                         help="former IMU model .npz (format 3), manifest_v1.json (hand images) or a JSON glove library")
    convert.add_argument("--out", metavar="FILE", required=True, help="the new model file (.npz)")
    convert.add_argument("--json", action="store_true", help="print one JSON object")
    info = sub.add_parser("info", help="check a model file and tell what it holds",
                          description="Load a model file of any kind with its checked loader and tell what it "
                                      "holds (kind, class, labels, channels, arrays, seal).")
    info.add_argument("file", metavar="FILE", help="a therblig model file (.npz)")
    info.add_argument("--json", action="store_true", help="print one JSON object")


def _loaders() -> dict:
    """Every kind of model file -> the loader that checks it."""
    from gestures.hals import load_library
    from gestures.hand_images.cnn import CNNClassifier
    from gestures.hand_images.recogniser import HandImageRecogniser
    from gestures.hand_images.skin import GMMSkinModel
    from gestures.imu.persistence import load_recogniser as load_imu
    from gestures.recogniser_files import KINDS, load_recogniser

    table = {"imu-recogniser": load_imu, "gesture-library": load_library, "hand-images": HandImageRecogniser.load,
             "hand-cnn": CNNClassifier.load, "skin-gmm": GMMSkinModel.load}
    table.update({kind: load_recogniser for kind in KINDS})
    return table


def info(path: str) -> dict:
    """What the model file at ``path`` holds, after its kind's loader has checked all of it."""
    from gestures.persistence import model_manifest

    manifest = model_manifest(path)
    kind, loaders = manifest["kind"], _loaders()
    if kind not in loaders:
        raise ModelsCommandError(f"{path}: a model of kind {kind!r}, which this therblig does not know "
                                 f"(known: {', '.join(sorted(loaders))})"[:400])
    loaders[kind](path)                      # every check of the kind, or its one-line error
    meta = manifest["meta"]
    with open(path, "rb") as fh:
        fh.seek(-80, os.SEEK_END)
        tail = fh.read()
    return {"file": str(path), "kind": kind, "kind_version": manifest["kind_version"],
            "class": meta.get("class") if isinstance(meta.get("class"), str) else None,
            "classes": meta.get("classes", meta.get("commands")), "n_channels": meta.get("n_channels"),
            "arrays": len(manifest["arrays"]), "weights": len(manifest["weights"]),
            "bytes": os.path.getsize(path), "sealed": tail[:16] == b"therblig-sha256:"}


def shipped_paths(out: str | None) -> dict[str, Path]:
    from gestures.hand_images.recogniser import MODEL_FILE
    from gestures.imu.pretrained import PRETRAINED_PATH

    if out is None:
        return {"imu": PRETRAINED_PATH, "hand-images": MODEL_FILE}
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise ModelsCommandError(f"--out {out} is a file; give a folder")
    return {"imu": folder / PRETRAINED_PATH.name, "hand-images": folder / MODEL_FILE.name}


def rebuild(only: str | None, out: str | None, per_class: int | None = None, epochs: int | None = None,
            verbose: bool = True) -> dict[str, str]:
    """Retrain the chosen models; returns model name -> path written."""
    for name, value in (("--per-class", per_class), ("--epochs", epochs)):
        if value is not None and value < 1:
            raise ModelsCommandError(f"{name} must be at least 1, got {value}")
    if only == "imu" and (per_class is not None or epochs is not None):
        raise ModelsCommandError("--per-class and --epochs are settings of the hand-image models")
    paths = shipped_paths(out)
    written = {}
    for name in (only,) if only else MODELS:
        if name == "imu":
            from gestures.imu.pretrained import build

            written[name] = str(build(paths[name], verbose=verbose))
        else:
            from scenes.hand.training import SHIPPED, train_shipped_models

            settings = dict(SHIPPED, **{k: v for k, v in (("per_class", per_class), ("epochs", epochs)) if v is not None})
            note = ("therblig models rebuild: " + ", ".join(f"{k} {v}" for k, v in settings.items()))
            model = train_shipped_models(verbose=verbose, **settings)
            written[name] = str(model.save(paths[name], note=note))
    return written


def convert(source: str, out: str) -> tuple[str, str]:
    """Re-save a former model file; returns (kind, path written)."""
    src = Path(source)
    if not src.is_file():
        raise ModelsCommandError(f"{source}: no such file")
    head = src.read_bytes()[:1]
    if src.suffix == ".npz":
        from gestures.errors import ModelFileError
        from gestures.persistence import model_kind

        try:
            kind = model_kind(src)
        except ModelFileError:
            kind = None                      # not the current format: a former one, read below
        if kind is not None:
            raise ModelsCommandError(f"{source} is already in the current format (a {kind!r} model); "
                                     "nothing to convert"[:400])
    if src.suffix == ".json" and head == b"{":
        spec = json.loads(src.read_text())
        if spec.get("format") == "therblig-hand-models":
            from gestures.hand_images.legacy import load_legacy_models

            model, note = load_legacy_models(src)
            return "hand-images", str(model.save(out, note=note))
        from gestures.hals.persistence import load_library, save_library

        library, segmenter, policy = load_library(src)
        save_library(out, library, segmenter, policy)
        return "gesture-library", str(out)
    from gestures.imu.persistence import load_legacy_v3, save_recogniser

    return "imu-recogniser", str(save_recogniser(load_legacy_v3(src), out))


def main(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    if args.action == "info":
        result = info(args.file)
        if args.json:
            print(json.dumps(result))
            return 0
        labels = result["classes"]
        what = f"{result['kind']} (layout {result['kind_version']})" + (f", {result['class']}" if result["class"] else "")
        print(f"{result['file']}: {what}; every check passed")
        if isinstance(labels, list):
            print(f"labels ({len(labels)}): {', '.join(map(str, labels))}"[:300])
        if result["n_channels"] is not None:
            print(f"channels: {result['n_channels']}")
        print(f"arrays {result['arrays']}, state dicts {result['weights']}, {result['bytes']} bytes, "
              f"{'sealed' if result['sealed'] else 'not sealed (written before the seal)'}")
        return 0
    if args.action == "rebuild":
        result = dict(written=rebuild(args.only, args.out, args.per_class, args.epochs, verbose=True))
    else:
        kind, path = convert(args.source, args.out)
        result = dict(kind=kind, written=path)
    result["wall_s"] = round(time.perf_counter() - t0, 1)
    if args.json:
        print(json.dumps(result))
    elif args.action == "rebuild":
        for name, path in result["written"].items():
            print(f"{name}: {path}")
    else:
        print(f"{result['kind']}: {result['written']}")
    return 0
