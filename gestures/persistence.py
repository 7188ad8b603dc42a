"""The one file format of trained gesture models: a versioned JSON manifest, NPZ arrays and
torch state dicts in one archive, checksummed, written atomically, read without pickle.

A model file is a NumPy ``.npz`` archive (a zip) that holds

* ``manifest``: UTF-8 JSON as a uint8 array::

      {"format": "therblig-model", "version": 1,
       "kind": "gesture-library" | "imu-recogniser" | "hand-images" | ...,
       "kind_version": n,            # version of that kind's own layout
       "meta": {...},                 # settings and small facts of the model (strict JSON)
       "arrays":  {name: {"sha256": hex, "dtype": "<f8", "shape": [...]}},
       "weights": {name: {"sha256": hex}}}

* ``array.<name>``: every NumPy array of the model, stored as it is (bit-exact floats);
* ``weights.<name>``: every torch ``state_dict`` as the bytes of ``torch.save``, a uint8
  array, read back with ``torch.load(..., weights_only=True)``.

The SHA-256 of an array covers its dtype, shape and bytes; that of a weight, its bytes.  The
archive's comment (the last 80 bytes of the file) seals the whole file: ``therblig-sha256:``
and the SHA-256 of every byte before the digest, so that any damage, also to the manifest or to
the zip headers, is refused (a single flipped bit anywhere).  Files written before the seal
(no archive comment) still load on the arrays' and weights' checksums; a file whose comment is
not a valid seal is refused.  A
file is written through :func:`common.files.atomic_write_bytes` (an interrupted save leaves
the previous file intact) and read through :func:`common.files.read_npz` (never unpickling).
A file larger than ``max_bytes`` (1 GiB unless the kind says less) is not opened; the manifest
is strict JSON (no NaN, nesting at most 64 deep); every floating-point array and every tensor of
a state dict must be finite (a NaN weight would make every prediction the same class), unless
the kind names the arrays that may hold NaN or infinity.  The kind's own loader then checks
shapes, ranges and its settings (``common.schema``).  Anything that is not this format,
another version or kind, fails a checksum or lacks an entry raises the error class the caller
names (each kind of file has its own, all deriving
from :class:`~gestures.errors.ModelFileError`), and nothing is half-loaded.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common.files import MAX_FILE_BYTES, atomic_write_bytes, check_file_size, parse_json, read_npz
from gestures.errors import ModelFileError

__all__ = ["FORMAT", "VERSION", "ModelFile", "save_model", "load_model", "model_kind", "model_manifest",
           "array_digest"]

FORMAT = "therblig-model"
VERSION = 1
_ARRAY, _WEIGHTS, _MANIFEST = "array.", "weights.", "manifest"


@dataclass
class ModelFile:
    """What a model file holds: its kind, the kind's layout version, metadata, arrays, weights."""

    kind: str
    kind_version: int
    meta: dict
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    weights: dict[str, dict] = field(default_factory=dict)   # name -> torch state dict


def array_digest(a: np.ndarray) -> str:
    """SHA-256 of an array's dtype, shape and C-order bytes."""
    a = np.ascontiguousarray(a)
    h = hashlib.sha256()
    h.update(a.dtype.str.encode())
    h.update(json.dumps(list(a.shape)).encode())
    h.update(a.tobytes())
    return h.hexdigest()


def _torch_bytes(state: dict) -> bytes:
    import torch

    buf = io.BytesIO()
    torch.save(state, buf)
    return buf.getvalue()


def save_model(path: str | os.PathLike, model: ModelFile) -> Path:
    """Write ``model`` to ``path`` atomically (the name is kept as given); returns the path."""
    entries: dict[str, np.ndarray] = {}
    arrays, weights = {}, {}
    for name, value in model.arrays.items():
        a = np.asarray(value)
        if a.dtype == object:
            raise ModelFileError(f"array {name!r} holds Python objects; model files store plain arrays")
        entries[_ARRAY + name] = a
        arrays[name] = {"sha256": array_digest(a), "dtype": a.dtype.str, "shape": list(a.shape)}
    for name, state in model.weights.items():
        data = _torch_bytes(state)
        entries[_WEIGHTS + name] = np.frombuffer(data, dtype=np.uint8)
        weights[name] = {"sha256": hashlib.sha256(data).hexdigest()}
    manifest = {"format": FORMAT, "version": VERSION, "kind": model.kind,
                "kind_version": int(model.kind_version), "meta": model.meta,
                "arrays": arrays, "weights": weights}
    try:
        text = json.dumps(manifest, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ModelFileError(f"model metadata is not strict JSON: {exc}") from None
    entries[_MANIFEST] = np.frombuffer(text.encode("utf-8"), dtype=np.uint8)
    out = io.BytesIO()
    np.savez(out, **entries)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, _sealed(out))
    return path


_SEAL = b"therblig-sha256:"
_SEAL_BYTES = len(_SEAL) + 64


def _sealed(archive: io.BytesIO) -> bytes:
    """The archive with the whole-file seal as its zip comment."""
    with zipfile.ZipFile(archive, "a") as zf:
        zf.comment = _SEAL + b"0" * 64
    data = archive.getvalue()
    return data[:-64] + hashlib.sha256(data[:-64]).hexdigest().encode("ascii")


def _check_seal(data: bytes) -> str | None:
    """Why the whole-file seal of ``data`` is broken, or None (also for an unsealed older file)."""
    if data[-_SEAL_BYTES:-64] == _SEAL:
        if hashlib.sha256(data[:-64]).hexdigest().encode("ascii") != data[-64:]:
            return "the file is damaged (whole-file SHA-256 mismatch)"
        return None
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            comment = zf.comment
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        return f"not a readable archive ({exc})"
    return "the file is damaged (its seal is not a SHA-256 digest)" if comment else None


def _read_manifest(path, error: type[ModelFileError], what: str, max_bytes: int) -> tuple[dict, dict]:
    """The manifest and the raw entries of a sealed, readable model archive (or ``error``)."""
    try:
        check_file_size(path, max_bytes)
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
        if not zipfile.is_zipfile(io.BytesIO(data)):
            raise ValueError("not a readable NPZ archive (truncated or corrupt, or another kind of file)")
        broken = _check_seal(data)
        if broken:
            raise error(f"{path}: {broken}")
        entries = read_npz(data, max_bytes)
    except FileNotFoundError:
        raise error(f"{path}: no {what} file there") from None
    except (ValueError, OSError) as exc:
        if isinstance(exc, error):
            raise
        raise error(f"{path}: not a readable {what} file: {exc}") from None
    if _MANIFEST not in entries:
        raise error(f"{path}: not a therblig {what} file (no manifest; an older format?)")
    try:
        manifest = parse_json(entries.pop(_MANIFEST).astype(np.uint8).tobytes())
    except (ValueError, TypeError) as exc:
        raise error(f"{path}: the manifest is not valid: {exc}") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise error(f"{path}: not a {FORMAT} file")
    return manifest, entries


def model_manifest(path: str | os.PathLike, error: type[ModelFileError] = ModelFileError,
                   max_bytes: int = MAX_FILE_BYTES) -> dict:
    """The manifest of a model file whose seal holds, unchecked beyond its format name and a
    kind named (for telling which loader to use; that loader checks the rest)."""
    manifest, _ = _read_manifest(path, error, "model", max_bytes)
    if not isinstance(manifest.get("kind"), str):
        raise error(f"{path}: the manifest names no kind of model")
    return manifest


def model_kind(path: str | os.PathLike, error: type[ModelFileError] = ModelFileError,
               max_bytes: int = MAX_FILE_BYTES) -> str:
    """The kind a model file says it holds (after its seal and manifest are checked)."""
    return model_manifest(path, error, max_bytes)["kind"]


def load_model(path: str | os.PathLike, kind: str, versions, error: type[ModelFileError] = ModelFileError,
               what: str = "model", max_bytes: int = MAX_FILE_BYTES, allow_nonfinite=()) -> ModelFile:
    """The checked content of a model file of ``kind`` in one of the layout ``versions``.

    Every failure raises ``error`` (a :class:`ModelFileError` subclass) naming the file;
    ``allow_nonfinite`` names the arrays that may hold NaN or infinity.  A file of a newer
    format or layout version than this library reads is refused with a message that says so."""
    manifest, entries = _read_manifest(path, error, what, max_bytes)
    version = manifest.get("version")
    if type(version) is not int or version != VERSION:
        raise error(f"{path}: {FORMAT} version {version!r} is not supported (this library reads version "
                    f"{VERSION}){_newer(version, (VERSION,))}"[:400])
    if manifest.get("kind") != kind:
        raise error(f"{path}: holds a {manifest.get('kind')!r} model, not a {kind!r} one"[:400])
    versions = tuple(versions)
    kind_version = manifest.get("kind_version")
    if type(kind_version) is not int or kind_version not in versions:
        raise error(f"{path}: {kind} layout version {kind_version!r} is not supported "
                    f"(this library reads {', '.join(map(str, versions))}){_newer(kind_version, versions)}"[:400])
    listed_a, listed_w = manifest.get("arrays"), manifest.get("weights")
    if not isinstance(listed_a, dict) or not isinstance(listed_w, dict) or not isinstance(manifest.get("meta"), dict):
        raise error(f"{path}: the manifest lacks its meta, arrays or weights entries")
    arrays = {}
    for name, info in listed_a.items():
        a = entries.get(_ARRAY + name)
        if a is None:
            raise error(f"{path}: array {name!r} is missing")
        if not isinstance(info, dict) or array_digest(a) != info.get("sha256"):
            raise error(f"{path}: array {name!r} is damaged (SHA-256 mismatch)")
        if a.dtype.kind in "fc" and name not in allow_nonfinite and not np.all(np.isfinite(a)):
            raise error(f"{path}: array {name!r} holds NaN or infinity")
        arrays[name] = a
    weights = {}
    if listed_w:
        import torch

        for name, info in listed_w.items():
            raw = entries.get(_WEIGHTS + name)
            if raw is None:
                raise error(f"{path}: weights {name!r} are missing")
            data = raw.astype(np.uint8).tobytes()
            if not isinstance(info, dict) or hashlib.sha256(data).hexdigest() != info.get("sha256"):
                raise error(f"{path}: weights {name!r} are damaged (SHA-256 mismatch)")
            try:
                weights[name] = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
            except Exception as exc:  # noqa: BLE001 - unpickling refused, truncated archive, ...
                raise error(f"{path}: weights {name!r} are not a plain state dict: {exc}") from None
            _check_state(weights[name], f"{path}: weights {name!r}", error)
    return ModelFile(kind, int(manifest["kind_version"]), manifest["meta"], arrays, weights)


def _newer(version, versions) -> str:
    """The hint for a file written by a newer therblig than this one."""
    if type(version) is int and version > max(versions):
        return ": the file was written by a newer version of therblig; upgrade therblig to read it"
    return ""


def _check_state(state, where: str, error: type[ModelFileError]) -> None:
    """A state dict is a flat mapping of names to finite tensors (a NaN or infinite weight makes
    every prediction the same)."""
    import torch

    if not isinstance(state, dict):
        raise error(f"{where} are not a state dict (a {type(state).__name__})")
    for key, tensor in state.items():
        if not isinstance(key, str) or not isinstance(tensor, torch.Tensor):
            raise error(f"{where}: entry {key!r} is not a named tensor")
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise error(f"{where}: tensor {key!r} holds NaN or infinity")
