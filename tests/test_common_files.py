"""The shared files module (common.files): the safe NPZ reader, the atomic writer, strict JSON."""

import numpy as np
import pytest

from common.files import atomic_write_bytes, read_npz


def test_a_plain_archive_reads_back(tmp_path):
    path = tmp_path / "a.npz"
    np.savez(path, x=np.arange(3), y=np.ones((2, 2)))
    arrays = read_npz(path)
    assert sorted(arrays) == ["x", "y"]
    np.testing.assert_array_equal(arrays["x"], [0, 1, 2])


def test_a_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_npz(tmp_path / "nothing.npz")


def test_another_kind_of_file_is_not_an_archive(tmp_path):
    path = tmp_path / "notes.npz"
    atomic_write_bytes(path, b"just some text\n")
    with pytest.raises(ValueError, match="not a readable NPZ archive"):
        read_npz(path)


def test_a_truncated_archive_is_refused(tmp_path):
    path = tmp_path / "cut.npz"
    np.savez_compressed(path, x=np.random.default_rng(0).normal(size=5000))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="truncated or corrupt"):
        read_npz(path)


def test_object_arrays_are_never_unpickled(tmp_path):
    path = tmp_path / "obj.npz"
    np.savez(path, x=np.array([{"payload": 1}], dtype=object))
    with pytest.raises(ValueError, match="never unpickles"):
        read_npz(path)


def test_a_folder_is_named_as_a_folder(tmp_path):
    with pytest.raises(ValueError, match="is a folder"):
        read_npz(tmp_path)


# -- the atomic writer ----------------------------------------------------------------------
def test_an_interrupted_save_keeps_the_previous_file(tmp_path):
    from common.files import atomic_replace

    path = tmp_path / "library.json"
    atomic_write_bytes(path, b"old")

    def dies_half_way(fh):
        fh.write(b"new, but only h")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_replace(path, dies_half_way)
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["library.json"]


def test_a_killed_saves_temporary_file_is_removed_by_the_next_save(tmp_path):
    import subprocess
    import sys

    path = tmp_path / "demo.npz"
    # A save killed between writing and renaming: its process is gone, its file stays.
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    stale = tmp_path / f".demo.npz.{dead.stdout.strip()}.abc123.tmp"
    stale.write_bytes(b"x" * 1000)
    atomic_write_bytes(path, b"fresh")
    assert path.read_bytes() == b"fresh"
    assert not stale.exists()


def test_a_running_saves_temporary_file_is_left_alone(tmp_path):
    import os

    path = tmp_path / "demo.npz"
    live = tmp_path / f".demo.npz.{os.getppid()}.abc123.tmp"  # our parent is alive
    live.write_bytes(b"in progress")
    other = tmp_path / f".other.npz.999999999.abc123.tmp"      # another target's file
    other.write_bytes(b"not ours")
    atomic_write_bytes(path, b"fresh")
    assert live.exists() and other.exists()


def test_an_old_temporary_file_without_a_process_id_is_removed(tmp_path):
    import os
    import time

    from common.files import STALE_AFTER_S

    path = tmp_path / "demo.npz"
    old = tmp_path / ".demo.npz.k3j4h5.tmp"
    old.write_bytes(b"old naming")
    then = time.time() - STALE_AFTER_S - 5
    os.utime(old, (then, then))
    atomic_write_bytes(path, b"fresh")
    assert not old.exists()


def test_strict_json_writes_undefined_figures_as_null(tmp_path):
    import json

    from common.files import to_json, write_json

    assert json.loads(to_json({"rate": float("nan"), "n": np.int64(3), "x": np.array([1.5, np.inf])})) == \
        {"rate": None, "n": 3, "x": [1.5, None]}
    out = write_json(tmp_path / "result.json", {"ok": True})
    assert json.loads(out.read_text()) == {"ok": True}
