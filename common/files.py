"""Atomic writes, strict JSON and the safe NPZ reader: the one place every save goes through.

An interrupted save leaves the previous file intact: the data goes to a temporary file
``.NAME.PID.XXXX.tmp`` in the target's folder, is flushed to disk, given the usual file mode and
renamed over the target (atomic on POSIX file systems); the folder is synced so the rename
itself survives a crash.  A save killed before its rename leaves its temporary file behind; the
next save to the same place removes it (the writer's process id is in the name, so the file of
a save still running in another process is left alone).  Strict JSON writes undefined figures (NaN, infinity) as ``null`` and
numpy values as plain numbers.  NPZ files are read without ever unpickling.
"""

from __future__ import annotations

import glob
import io
import json
import math
import os
import re
import stat as _stat
import tempfile
import time
import zipfile
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, Callable, Iterator

import numpy as np


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _sync_folder(folder: str) -> None:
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


STALE_AFTER_S = 600.0  # a temporary file without a process id is stale after this long


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):  # another user's process, or a platform without signals
        return True
    return True


def remove_stale_temporaries(path: str | os.PathLike, suffix: str = ".tmp") -> list[Path]:
    """Remove the temporary files that interrupted saves to ``path`` left behind; return them.

    A temporary file ``.NAME.PID.XXXX.tmp`` is stale when process PID no longer runs; one of an
    older naming without a process id when it is older than :data:`STALE_AFTER_S`.
    """
    target = Path(path)
    removed: list[Path] = []
    try:
        candidates = list(target.parent.glob(f".{glob.escape(target.name)}.*{suffix}"))
    except OSError:
        return removed
    now = time.time()
    for tmp in candidates:
        middle = tmp.name[len(target.name) + 2:-len(suffix)]
        pid_text = middle.split(".", 1)[0]
        try:
            if pid_text.isdigit() and "." in middle:
                stale = not _pid_alive(int(pid_text))
            else:
                stale = now - tmp.stat().st_mtime > STALE_AFTER_S
            if stale and tmp.is_file():
                tmp.unlink()
                removed.append(tmp)
        except OSError:  # vanished meanwhile, or not ours to remove: leave it
            continue
    return removed


@contextmanager
def atomic_output(path: str | os.PathLike, suffix: str = ".tmp") -> Iterator[str]:
    """Yield a temporary path beside ``path``; on success it replaces ``path``, else it is removed.

    For writers that want a file name rather than a file object (PIL, pydot, matplotlib).
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(target, suffix)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}.", suffix=suffix, dir=target.parent)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; saved files get the usual mode
    try:
        yield tmp
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, target)
        _sync_folder(str(target.parent))
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def atomic_replace(path: str | os.PathLike, write: Callable[[IO[bytes]], object]) -> Path:
    """Call ``write(fh)`` on a temporary file beside ``path``, then make it ``path`` atomically."""
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
    return Path(path)


def atomic_write(path: str | os.PathLike, data: bytes | str, encoding: str = "utf-8") -> Path:
    """Write ``data`` (bytes, or text in ``encoding``) to ``path`` atomically; return the path."""
    payload = data.encode(encoding) if isinstance(data, str) else bytes(data)
    return atomic_replace(path, lambda fh: fh.write(payload))


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` so that readers see the old or the new file, never a part."""
    return atomic_write(path, data)


# -- strict JSON ---------------------------------------------------------------------------
def json_safe(value: Any) -> Any:
    """``value`` with numpy scalars and arrays made plain and NaN/infinite floats made ``None``."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def to_json(value: Any, **kwargs: Any) -> str:
    """``value`` as strict JSON text (undefined figures as null)."""
    return json.dumps(json_safe(value), allow_nan=False, **kwargs)


def write_json(path: str | os.PathLike, value: Any, indent: int | None = 2) -> Path:
    """Write ``value`` to ``path`` as strict JSON, atomically; return the path."""
    return atomic_write(path, to_json(value, indent=indent) + "\n")


# -- NPZ -----------------------------------------------------------------------------------
#: the largest file (and the largest unpacked NPZ content) a loader reads unless told otherwise
MAX_FILE_BYTES = 1 << 30


def check_file_size(path: str | os.PathLike, max_bytes: int = MAX_FILE_BYTES) -> int:
    """The size of the regular file ``path``; ``ValueError`` if it is larger than ``max_bytes``
    (``FileNotFoundError`` if missing; ``ValueError`` for a folder, FIFO or device, which a
    loader must never open: reading a FIFO would block)."""
    path = os.fspath(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise ValueError(f"cannot be read ({exc.strerror or exc})") from None
    if _stat.S_ISDIR(st.st_mode):
        raise ValueError("is a folder, not a file")
    if not _stat.S_ISREG(st.st_mode):
        raise ValueError("is not a regular file (a FIFO, socket or device)")
    if st.st_size > max_bytes:
        raise ValueError(f"is {st.st_size} bytes, more than the {max_bytes} this reader accepts")
    return st.st_size


def read_npz(source: str | os.PathLike | bytes, max_bytes: int = MAX_FILE_BYTES) -> dict[str, np.ndarray]:
    """Every array of an NPZ file (a path, or the file's bytes), never unpickling anything.

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` with a message a user can
    act on for anything else that is not a plain NPZ archive (another kind of file, a truncated
    or damaged archive, object arrays that only pickle could read, a file or an unpacked content
    larger than ``max_bytes``: a small compressed archive cannot unpack into gigabytes); callers
    wrap it in their own error class.
    """
    if isinstance(source, (bytes, bytearray, memoryview)):
        if len(source) > max_bytes:
            raise ValueError(f"is {len(source)} bytes, more than the {max_bytes} this reader accepts")
        path = io.BytesIO(bytes(source))
    else:
        path = os.fspath(source)
        check_file_size(path, max_bytes)
    if not zipfile.is_zipfile(path):
        raise ValueError("not a readable NPZ archive (truncated or corrupt, or another kind of file)")
    try:
        with zipfile.ZipFile(path) as zf:
            unpacked = sum(info.file_size for info in zf.infolist())
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise ValueError(f"truncated or corrupt NPZ archive ({exc})") from None
    if unpacked > max_bytes:
        raise ValueError(f"unpacks to {unpacked} bytes, more than the {max_bytes} this reader accepts")
    if isinstance(path, io.BytesIO):
        path.seek(0)
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except ValueError as exc:
        if "pickle" in str(exc):
            raise ValueError("holds object arrays, which would need pickle; therblig never unpickles") from None
        raise ValueError(f"truncated or corrupt NPZ archive ({exc})") from None
    except Exception as exc:  # BadZipFile, zlib.error, EOFError ... from a damaged member
        raise ValueError(f"truncated or corrupt NPZ archive ({type(exc).__name__}: {exc})") from None


# -- JSON read back ------------------------------------------------------------------------
#: the deepest nesting of lists and objects a JSON document therblig reads may have
MAX_JSON_DEPTH = 64


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not a JSON number (NaN and infinity are refused)")


_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')


def json_depth(text: str) -> int:
    """How deeply the lists and objects of JSON ``text`` nest (counted without recursion)."""
    skeleton = np.frombuffer(_STRING.sub("", text).encode("utf-8"), dtype=np.uint8)
    if skeleton.size == 0:
        return 0
    step = (np.isin(skeleton, (ord("["), ord("{"))).astype(np.int64)
            - np.isin(skeleton, (ord("]"), ord("}"))))
    return int(max(0, np.cumsum(step).max()))


def parse_json(data: bytes | str, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """Strict JSON from ``data``: ``ValueError`` (a message a user can act on) for text that is not
    UTF-8, not JSON, uses NaN or infinity, or nests deeper than ``max_depth``."""
    if isinstance(data, (bytes, bytearray, memoryview)):
        try:
            data = bytes(data).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ValueError(f"not UTF-8 text ({exc})") from None
    depth = json_depth(data)
    if depth > max_depth:
        raise ValueError(f"JSON nested too deeply ({depth} levels, more than the {max_depth} allowed)")
    try:
        return json.loads(data, parse_constant=_refuse_constant)
    except RecursionError:  # pragma: no cover - the depth check comes first
        raise ValueError(f"JSON nested more than {max_depth} levels deep") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"not valid JSON ({exc})") from None
