"""Fuzzing every loader and the command line: the cases ``tests/test_fuzz.py`` (hypothesis,
bounded) and ``therblig bench fuzz`` (minutes, random) both play.

A *loader* here is one kind of file therblig reads, with a valid example it writes itself, the
function that reads it and the one error class that function documents.  A *case* damages the
valid file (flipped bits, a cut, inserted bytes) or, keeping the checksums right, puts an
arbitrary JSON value into one field of its metadata; the loader then either loads it
(``"loaded"``), refuses it with its documented error (``"refused"``) or fails in any other way
(``"crash"``: a bug).  For the sealed model files a damaged file that loads is counted as well
(``"accepted_damage"``): the whole-file seal should refuse every damaged byte.

The command-line case runs ``therblig.cli.main`` on an argv made of real command names, option
names and hostile values, with every command's own ``main`` replaced by a stub, so that the
parser and every argparse-level check run but no simulation does; its outcome is its exit code,
and anything but 0, 1 or 2, or a traceback on stderr, is a crash.
"""

from __future__ import annotations

import contextlib
import functools
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

__all__ = ["Loader", "loaders", "LOADER_NAMES", "flip_bits", "cut", "splice", "with_field", "run_case",
           "meta_fields", "run_argv", "argv_words", "HOSTILE_VALUES"]


@dataclass(frozen=True)
class Loader:
    """One kind of file: how to write a valid one, how to read it, what it may raise."""

    name: str
    make: Callable[[Path], Path]
    load: Callable[[Path], Any]
    error: type[BaseException]
    sealed: bool                          # every damaged byte must be refused
    meta: Callable[[Path], dict] | None = None         # the file's editable JSON metadata
    rewrite: Callable[[Path, dict, Path], Path] | None = None   # that metadata written back, consistent


# -- valid example files --------------------------------------------------------------------
#: layout versions the harness opens a file of any kind in: it edits what the file holds, at the
#: layout the file was written in (a kind's loader decides which layouts it reads)
_LAYOUTS = tuple(range(1, 33))


def _model_meta(kind):
    def meta(path):
        from gestures.persistence import load_model

        return load_model(path, kind, _LAYOUTS).meta
    return meta


def _model_rewrite(kind):
    def rewrite(path, meta, out):
        from gestures.persistence import ModelFile, load_model, save_model

        f = load_model(path, kind, _LAYOUTS)
        return save_model(out, ModelFile(f.kind, f.kind_version, meta, f.arrays, f.weights))
    return rewrite


def _imu(folder: Path) -> Path:
    from gestures.imu.persistence import load_recogniser, save_recogniser
    from gestures.imu.pretrained import PRETRAINED_PATH

    return save_recogniser(load_recogniser(PRETRAINED_PATH), folder / "imu.npz")   # sealed on saving


def _cnn(folder: Path) -> Path:
    import torch

    from gestures.hand_images.cnn import CNNClassifier, HandShapeNet

    torch.manual_seed(0)
    cnn = CNNClassifier()
    cnn.members_, cnn.classes_ = [HandShapeNet().eval()], np.arange(7)
    cnn.save(folder / "cnn.npz")
    return folder / "cnn.npz"


def _skin(folder: Path) -> Path:
    from gestures.hand_images.skin import GMMSkinModel

    rng = np.random.default_rng(0)
    skin = np.clip(rng.normal((224, 172, 140), 6, (200, 3)), 0, 255).astype(np.uint8)
    desk = np.clip(rng.normal((200, 200, 196), 6, (200, 3)), 0, 255).astype(np.uint8)
    GMMSkinModel(n_components=2, n_background_components=2).fit(skin, desk).save(folder / "skin.npz")
    return folder / "skin.npz"


def _library(folder: Path) -> Path:
    from gestures.hals import EnergySegmenter, GestureLibrary, SarsaWeight, save_library

    rng = np.random.default_rng(0)
    X, y = [], []
    for _ in range(6):
        for k, label in enumerate(("lift", "wave", "pinch")):
            n = int(rng.integers(50, 90))
            t = np.linspace(0, 1, n)
            x = np.zeros((n, 3))
            x[:, k] = rng.uniform(0.8, 1.2) * np.sin(np.pi * t) ** 2
            X.append(x + rng.normal(0, 0.05, x.shape))
            y.append(label)
    lib = GestureLibrary(relevance=np.full(3, 0.3), feature_names=["a", "b", "c"]).fit(X, y)
    seg = EnergySegmenter(rate_hz=50).fit(rng.normal(0, 0.05, (200, 3)))
    save_library(folder / "library.npz", lib, seg, SarsaWeight(random_state=0))
    return folder / "library.npz"


def _load_library(path):
    from gestures.hals import load_library

    return load_library(path)


def _demo(folder: Path) -> Path:
    from gestures.hand_images.demo_file import Demonstration, save_demonstration

    rng = np.random.default_rng(0)
    meta = {"camera": {"intrinsics": [16, 12, 20.0, 20.0, 8.0, 6.0], "metres_per_pixel": 0.002,
                       "world_from_camera": np.eye(4).tolist()},
            "colours": {"red": [0.8, 0.1, 0.1], "blue": [0.1, 0.1, 0.8]}}
    demo = Demonstration(rng.integers(0, 255, (3, 12, 16, 3), dtype=np.uint8), np.array([0.0, 0.1, 0.2]), meta)
    save_demonstration(folder / "demo.npz", demo)
    return folder / "demo.npz"


def _load_demo(path):
    from gestures.hand_images.demo_file import load_demonstration

    return load_demonstration(path)


def _demo_meta(path) -> dict:
    return _load_demo(path).metadata


def _demo_rewrite(path, meta, out):
    from gestures.hand_images.files import atomic_save_npz, encode_json
    from common.files import read_npz

    arrays = read_npz(path)
    try:
        arrays["metadata_json"] = encode_json(meta)
    except (TypeError, ValueError):
        arrays["metadata_json"] = np.frombuffer(repr(meta).encode(), np.uint8)
    atomic_save_npz(out, arrays)
    return out


def _run_log(folder: Path) -> Path:
    from behaviours.bt.recorder import LOG_FORMAT, LOG_VERSION

    header = {"format": LOG_FORMAT, "version": LOG_VERSION, "time_unit": "s", "t0": 0.0, "blackboard": {"/held": None},
              "nodes": [{"uid": 0, "name": "root", "tag": "Sequence", "parent": None},
                        {"uid": 1, "name": "wait", "tag": "Sleep", "parent": 0}],
              "statuses": ["IDLE", "IDLE"]}
    ticks = [{"t": 0.1, "changes": [[0, "IDLE", "RUNNING"], [1, "IDLE", "RUNNING"]], "blackboard": {}, "removed": []},
             {"t": 0.2, "changes": [[1, "RUNNING", "SUCCESS"], [0, "RUNNING", "SUCCESS"]], "blackboard": {"/held": "red"}}]
    path = folder / "run.jsonl"
    path.write_text("\n".join(json.dumps(x) for x in [header, *ticks]) + "\n")
    return path


def _load_log(path):
    from behaviours.bt.recorder import read_log

    return read_log(path)


def _log_meta(path) -> dict:
    return json.loads(Path(path).read_text().splitlines()[0])


def _log_rewrite(path, meta, out):
    lines = Path(path).read_text().splitlines()
    try:
        lines[0] = json.dumps(meta)
    except (TypeError, ValueError):
        lines[0] = repr(meta)
    Path(out).write_text("\n".join(lines) + "\n")
    return out


PROGRAM = ('<root BTCPP_format="4" main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree">'
           '<Sequence name="main"><Sleep msec="10"/><Sleep msec="20"/></Sequence></BehaviorTree></root>\n')


def _program(folder: Path) -> Path:
    path = folder / "program.xml"
    path.write_text(PROGRAM)
    return path


def _load_program(path):
    from planners.xml_io import from_xml

    return from_xml(path)


def _protocol(folder: Path) -> Path:
    from planners.protocol_file import PROTOCOLS_DIR

    path = folder / "protocol.json"
    path.write_bytes((PROTOCOLS_DIR / "kidney_resection.json").read_bytes())
    return path


def _load_protocol(path):
    from planners.protocol_file import load_semantic_memory

    return load_semantic_memory(path)


def _json_meta(path) -> dict:
    return json.loads(Path(path).read_text())


def _json_rewrite(path, meta, out):
    Path(out).write_text(json.dumps(meta))
    return out


# -- sequence recognisers (gestures/recogniser_files.py): small fits on generated waves ---------
def _waves(n_channels: int = 3, per_class: int = 4, seed: int = 0):
    rng = np.random.default_rng(seed)
    X, y = [], []
    for label, freq in (("slow", 1.0), ("mid", 2.0), ("fast", 3.5)):
        for _ in range(per_class):
            t = np.linspace(0, 1, int(rng.integers(20, 30)))
            x = np.stack([np.sin(2 * np.pi * freq * t + k) for k in range(n_channels)], axis=1)
            X.append(x + rng.normal(0, 0.1, x.shape))
            y.append(label)
    return X, y


def _recogniser_file(make, name: str, n_channels: int = 3):
    def write(folder: Path) -> Path:
        from gestures.recogniser_files import save_recogniser

        X, y = _waves(n_channels)
        return save_recogniser(make().fit(X, y), folder / f"{name}.npz")
    return write


def _svm():
    from gestures.leap import SVMPostureRecogniser
    return SVMPostureRecogniser()


def _knn():
    from gestures.leap import KNNPostureRecogniser
    return KNNPostureRecogniser(n_neighbors=3)


def _anbc():
    from gestures.leap import ANBCRecogniser
    return ANBCRecogniser()


def _dtw():
    from gestures.leap import NDDTWRecogniser
    return NDDTWRecogniser(window=0.2)


def _hmm():
    from gestures.discrete_hmm import DiscreteHMMRecogniser
    return DiscreteHMMRecogniser(n_states=4, n_symbols=6, n_iter=3, resample_to=20)


def _imu_lower():
    from gestures.imu.lower_hmm import LowerHMMClassifier
    return LowerHMMClassifier(n_symbols=6, n_states=4, n_iter=3, n_restarts=1, window=20, step=5)


def _imu_isolated():
    from gestures.imu.isolated import IsolatedImuRecogniser
    return IsolatedImuRecogniser(rate_hz=30.0, frame="sensor", lower=_imu_lower())


def _minirocket():
    from gestures.modern import MiniRocketRecogniser
    return MiniRocketRecogniser(n_kernels=84)


def _laban(folder: Path) -> Path:
    """A Laban HMM fitted on Laban-feature-shaped waves (its features are computed from
    skeletons; the file holds only what is learnt after them)."""
    from gestures.skeleton import LabanHMMRecogniser
    from gestures.skeleton.features import N_FEATURES
    from gestures.skeleton.persistence import save_recogniser

    X, y = _waves(N_FEATURES)
    model = LabanHMMRecogniser(T=20, n_symbols=6, n_states=4, n_iter=3).fit_features(X, y)
    return save_recogniser(model, folder / "laban.npz")


def _load_any_recogniser(path):
    from gestures.recogniser_files import load_recogniser

    return load_recogniser(path)


def _recogniser_loaders() -> dict[str, "Loader"]:
    """One loader per kind (and per Leap class) of sequence-recogniser file."""
    import importlib.util

    from gestures.recogniser_files import RecogniserFileError

    kinds = {"leap-svm": ("leap-recogniser", _recogniser_file(_svm, "svm")),
             "leap-knn": ("leap-recogniser", _recogniser_file(_knn, "knn")),
             "leap-anbc": ("leap-recogniser", _recogniser_file(_anbc, "anbc")),
             "leap-nd-dtw": ("leap-recogniser", _recogniser_file(_dtw, "nd_dtw")),
             "discrete-hmm": ("discrete-hmm", _recogniser_file(_hmm, "discrete_hmm")),
             "laban-hmm": ("laban-hmm", _laban),
             "imu-lower-hmm": ("imu-lower-hmm", _recogniser_file(_imu_lower, "imu_lower_hmm")),
             "imu-isolated": ("imu-lower-hmm", _recogniser_file(_imu_isolated, "imu_isolated"))}
    if importlib.util.find_spec("aeon") is not None:
        kinds["minirocket"] = ("minirocket", _recogniser_file(_minirocket, "minirocket"))
    return {name: Loader(name, make, _load_any_recogniser, RecogniserFileError, True, _model_meta(kind),
                         _model_rewrite(kind)) for name, (kind, make) in kinds.items()}


def _errors():
    from behaviours.errors import ProgramError
    from behaviours.bt.recorder import RunLogError
    from gestures.errors import (DemonstrationFileError, HandModelFileError, ImuModelFileError,
                                 LibraryFormatError)

    return ImuModelFileError, HandModelFileError, LibraryFormatError, DemonstrationFileError, RunLogError, ProgramError


def _loaders() -> dict[str, Loader]:
    from gestures.hand_images.cnn import CNNClassifier
    from gestures.hand_images.skin import GMMSkinModel
    from gestures.imu.persistence import load_recogniser

    imu, hand, lib, demo, log, program = _errors()
    return {
        "imu-model": Loader("imu-model", _imu, load_recogniser, imu, True, _model_meta("imu-recogniser"),
                            _model_rewrite("imu-recogniser")),
        "hand-cnn": Loader("hand-cnn", _cnn, CNNClassifier.load, hand, True, _model_meta("hand-cnn"),
                           _model_rewrite("hand-cnn")),
        "skin-gmm": Loader("skin-gmm", _skin, GMMSkinModel.load, hand, True, _model_meta("skin-gmm"),
                           _model_rewrite("skin-gmm")),
        "glove-library": Loader("glove-library", _library, _load_library, lib, True, _model_meta("gesture-library"),
                                _model_rewrite("gesture-library")),
        "demonstration": Loader("demonstration", _demo, _load_demo, demo, False, _demo_meta, _demo_rewrite),
        "run-log": Loader("run-log", _run_log, _load_log, log, False, _log_meta, _log_rewrite),
        "program": Loader("program", _program, _load_program, program, False),
        "protocol": Loader("protocol", _protocol, _load_protocol, _protocol_error(), False, _json_meta, _json_rewrite),
        **_recogniser_loaders(),
    }


def _protocol_error():
    from planners.protocol_file import ProtocolError

    return ProtocolError


@functools.lru_cache(maxsize=None)
def loaders() -> dict[str, Loader]:
    """Every loader, by name (built on first use: importing this module imports no model code)."""
    return _loaders()


def _loader_names() -> tuple[str, ...]:
    import importlib.util

    names = ("imu-model", "hand-cnn", "skin-gmm", "glove-library", "demonstration", "run-log", "program", "protocol",
             "leap-svm", "leap-knn", "leap-anbc", "leap-nd-dtw", "discrete-hmm", "laban-hmm",
             "imu-lower-hmm", "imu-isolated")
    return names + (("minirocket",) if importlib.util.find_spec("aeon") is not None else ())


LOADER_NAMES = _loader_names()   # the MiniRocket file only where aeon (the bench extra) is installed


# -- damage ---------------------------------------------------------------------------------
def flip_bits(data: bytes, bits) -> bytes:
    out = bytearray(data)
    for b in bits:
        b = int(b) % (8 * len(out))
        out[b // 8] ^= 1 << (b % 8)
    return bytes(out)


def cut(data: bytes, keep: int) -> bytes:
    return data[: int(keep) % max(1, len(data))]


def splice(data: bytes, at: int, payload: bytes, replace: int = 0) -> bytes:
    at = int(at) % (len(data) + 1)
    return data[:at] + bytes(payload) + data[at + max(0, int(replace)):]


def meta_fields(meta, prefix=()) -> list[tuple]:
    """Every path (tuple of keys and indices) to a value in a JSON document."""
    paths = [prefix] if prefix else []
    if isinstance(meta, dict):
        for k, v in meta.items():
            paths += meta_fields(v, prefix + (k,))
    elif isinstance(meta, list):
        for i, v in enumerate(meta[:8]):
            paths += meta_fields(v, prefix + (i,))
    return paths


def with_field(meta, path: tuple, value):
    """A deep copy of ``meta`` with the value at ``path`` replaced by ``value``."""
    meta = json.loads(json.dumps(meta))
    node = meta
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return meta


def run_case(loader: Loader, path: Path) -> tuple[str, str]:
    """(outcome, detail) of reading ``path`` with ``loader``: loaded, refused or crash."""
    try:
        loader.load(path)
    except loader.error as exc:
        text = str(exc)
        if "\n" in text.strip() or not text.strip():
            return "crash", f"{type(exc).__name__} not one line: {text[:200]!r}"
        return "refused", text[:200]
    except RecursionError as exc:
        return "crash", f"RecursionError: {str(exc)[:200]}"
    except Exception as exc:  # noqa: BLE001 - anything else is what fuzzing looks for
        return "crash", f"{type(exc).__name__}: {str(exc)[:200]}"
    return "loaded", ""


# -- the command line -----------------------------------------------------------------------
HOSTILE_VALUES = ("", " ", "nan", "NaN", "inf", "-inf", "1e308", "-1", "0", "-0", "1.5", "2**64", "99999999999999999999",
                  "abc", "five", "\x00", "é", "🤖", "--", "-", ",", ",,", "red=", "=", "red=nan,0", "red,red",
                  "/", "/dev/null", "/nonexistent/x.npz", "..", "%s", "{}", "[]", "a" * 300)


def argv_words() -> list[str]:
    """Command names and option names of every command: what an argv fuzz draws words from."""
    from therblig.registry import BENCHMARKS, COMMANDS, DEMOS, SCENARIOS

    words = ["run", "bench", "demo", "--help", "-h", "--json", "--debug", "--seed", "--out", "--order", "--program",
             "--cube-at", "--timeout", "--models", "--minutes", "--user", "--duration", "--target", "--view",
             "--users", "--sessions", "--reps", "--seeds", "--from-demo", "--xml", "--at", "--kinds", "--model"]
    for table in (SCENARIOS, DEMOS, BENCHMARKS, COMMANDS):
        words += list(table)
    return sorted(set(words))


class _StubModule:
    """A command module whose options are real and whose ``main`` does no work."""

    def __init__(self, module):
        self._module = module
        self.__doc__ = module.__doc__

    def add_arguments(self, parser):
        self._module.add_arguments(parser)

    @staticmethod
    def main(args) -> int:
        return 0


def run_argv(argv: list[str]) -> tuple[str, str]:
    """(outcome, detail) of ``therblig.cli.main(argv)`` with every command's work stubbed out."""
    import importlib

    import therblig.cli as cli

    real = importlib.import_module
    stub = type("importlib", (), {"import_module": staticmethod(lambda name: _StubModule(real(name)))})
    out, err = io.StringIO(), io.StringIO()
    saved = cli.importlib
    cli.importlib = stub
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = cli.main(list(argv))
    except BaseException as exc:  # noqa: BLE001 - main must never raise
        return "crash", f"main raised {type(exc).__name__}: {exc}"[:300]
    finally:
        cli.importlib = saved
    text = err.getvalue()
    if code not in (0, 1, 2) or "Traceback" in text or "internal error" in text:
        return "crash", f"exit {code}: {text.strip()[:300]}"
    if code == 2 and text and not text.startswith(("therblig: error:", "usage:")):
        return "crash", f"exit 2 without its one line: {text.strip()[:300]}"
    return ("refused" if code == 2 else "accepted"), text.strip()[:200]
