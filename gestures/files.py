"""Atomic saves for the gesture side: an interrupted save leaves the previous file intact.

Gesture libraries, recogniser models and demonstrations are written to a temporary file in the
target's folder, flushed to disk, given the usual file mode and renamed over the target (atomic
on POSIX file systems); the folder is synced too so the rename itself survives a crash.
(``gestures`` imports nothing of the robot side, so it keeps its own copy of this small idea;
the robot side's is :mod:`skills.files`.)
"""

from __future__ import annotations

import os
import tempfile
import zipfile
from typing import Callable, IO

import numpy as np


def atomic_replace(path: str | os.PathLike, write: Callable[[IO[bytes]], object]) -> None:
    """Call ``write(fh)`` on a temporary file beside ``path``, then make it ``path`` atomically."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{os.path.basename(path)}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a saved model is an ordinary file
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    try:
        dir_fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory descriptors
        return
    try:
        os.fsync(dir_fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(dir_fd)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old or the new file, never a part."""
    atomic_replace(path, lambda fh: fh.write(data))


def read_npz(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Every array of an NPZ file, never unpickling anything.

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` with a message a user can
    act on for anything else that is not a plain NPZ archive (another kind of file, a truncated
    or damaged archive, object arrays that only pickle could read); callers wrap it in their
    own error class.
    """
    path = os.fspath(path)
    if os.path.isdir(path):
        raise ValueError("is a folder, not an NPZ file")
    if not os.path.isfile(path):
        raise FileNotFoundError(path)
    if not zipfile.is_zipfile(path):
        raise ValueError("not a readable NPZ archive (truncated or corrupt, or another kind of file)")
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except ValueError as exc:
        if "pickle" in str(exc):
            raise ValueError("holds object arrays, which would need pickle; therblig never unpickles") from None
        raise ValueError(f"truncated or corrupt NPZ archive ({exc})") from None
    except Exception as exc:  # BadZipFile, zlib.error, EOFError ... from a damaged member
        raise ValueError(f"truncated or corrupt NPZ archive ({type(exc).__name__}: {exc})") from None
