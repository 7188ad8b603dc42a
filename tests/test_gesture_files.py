"""The gesture side's NPZ reader: a plain archive reads back; anything else is refused by name."""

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
