"""Pre-flight checks of command-line values: argparse ``type=`` functions and output-folder probes.

Every command and benchmark reads its numbers, names, files and output folder through these, so
that everything it was given is checked before it renders, trains or moves anything: NaN and
infinity are refused wherever a number is read, an empty option is refused rather than replaced
by its default, and an output folder is proven writable by creating and removing a probe file.
A refusal raises :class:`argparse.ArgumentTypeError` (inside argparse: one line, exit 2) or,
from :func:`check_out_dir`, :class:`OutputError`.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path
from typing import Iterable

from common.errors import TherbligError

__all__ = ["finite_float", "positive_float", "nonnegative_float", "positive_int", "nonnegative_int",
           "nonempty", "existing_file", "writable_out_dir", "check_out_dir", "OutputError"]


class OutputError(TherbligError):
    """An output folder that cannot take a run's files."""


def _number(text, kind, what: str):
    text = str(text).strip()
    if not text:
        raise argparse.ArgumentTypeError(f"an empty value is not {what}")
    try:
        value = kind(text)
    except (ValueError, OverflowError):
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
    if kind is float and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not {what} (NaN and infinity are refused)")
    return value


def finite_float(text) -> float:
    """Any finite number."""
    return _number(text, float, "a finite number")


def positive_float(text) -> float:
    """A finite number > 0."""
    value = _number(text, float, "a positive finite number")
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive finite number")
    return value


def nonnegative_float(text) -> float:
    """A finite number >= 0."""
    value = _number(text, float, "a finite number >= 0")
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number >= 0")
    return value


def positive_int(text) -> int:
    """A whole number >= 1."""
    value = _number(text, int, "a whole number >= 1")
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number >= 1")
    return value


def nonnegative_int(text) -> int:
    """A whole number >= 0 (a seed)."""
    value = _number(text, int, "a whole number >= 0")
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number >= 0")
    return value


def nonempty(text) -> str:
    """A string with something in it (an empty option is refused, never replaced by a default)."""
    if not str(text).strip():
        raise argparse.ArgumentTypeError("an empty value was given; leave the option out for its default")
    return str(text)


def existing_file(text) -> str:
    """The path of a regular file that exists (not a folder, FIFO or device)."""
    text = nonempty(text)
    path = Path(text)
    if not path.exists():
        raise argparse.ArgumentTypeError(f"{text}: no such file")
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{text}: not a regular file")
    return text


def _probe(folder: Path) -> str:
    """Why ``folder`` cannot take a new file ("" when a probe file could be created and removed)."""
    try:
        fd, name = tempfile.mkstemp(prefix=".therblig-probe-", dir=folder)
    except OSError as exc:
        return f"cannot create a file in {folder} ({exc.strerror or exc})"
    os.close(fd)
    os.unlink(name)
    return ""


def _why_not_writable(path: Path, files: Iterable[str] = ()) -> str:
    if path.exists():
        if not path.is_dir():
            return f"{path} exists and is not a folder"
        in_the_way = [name for name in files if (path / name).is_dir()]
        if in_the_way:
            return f"{path / in_the_way[0]} is a folder; the run would write a file there"
        return _probe(path)
    parent = path.parent
    while not parent.exists():  # the folder will be made: its nearest existing ancestor must take it
        parent = parent.parent
    if not parent.is_dir():
        return f"{parent} is not a folder, so {path} cannot be made"
    return _probe(parent)


def writable_out_dir(text) -> Path:
    """An output folder that exists and takes a probe file, or that can be made (nothing is created)."""
    path = Path(nonempty(text))
    why = _why_not_writable(path)
    if why:
        raise argparse.ArgumentTypeError(why)
    return path


def check_out_dir(path, files: Iterable[str] = ()) -> Path:
    """Like :func:`writable_out_dir`, and none of ``files`` (the names a run writes) is a folder.

    For a command's ``main`` once it knows which files it will write; raises :class:`OutputError`.
    """
    path = Path(path)
    why = _why_not_writable(path, files)
    if why:
        raise OutputError(f"--out: {why}")
    return path
