import os

import numpy as np
import pytest

from gestures.errors import ImuModelFileError, ModelFileError
from gestures.imu.persistence import load_recogniser, save_recogniser
from gestures.imu.streaming import StreamingRecogniser
from tests.imu_helpers import session, small_model


def test_a_saved_recogniser_loads_and_recognises_the_same(tmp_path):
    model = small_model()
    path = save_recogniser(model, tmp_path / "imu")
    assert path.name == "imu.npz"
    assert sorted(os.listdir(tmp_path)) == ["imu.npz"]  # one file, no temporary files left
    loaded = load_recogniser(path)
    assert loaded.frame == model.frame == "gravity"
    s = session(1, 4)
    a = StreamingRecogniser(model).run(s.timestamps[:4000], s.samples[:4000])
    b = StreamingRecogniser(loaded).run(s.timestamps[:4000], s.samples[:4000])
    assert [e.label for e in a] == [e.label for e in b] and len(a) > 2
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.details["posterior"], y.details["posterior"])


def _rewrite(src, dst, meta_changes=None, **arrays):
    """A copy of a model file with some arrays or metadata replaced and the checksums redone
    (a consistent file whose content is wrong, not a damaged one)."""
    from gestures.persistence import ModelFile, load_model, save_model

    f = load_model(src, "imu-recogniser", (1,))
    f.arrays.update(arrays)
    f.meta.update(meta_changes or {})
    save_model(dst, ModelFile(f.kind, f.kind_version, f.meta, f.arrays, f.weights))


def test_a_damaged_network_is_detected(tmp_path):
    path = save_recogniser(small_model(), tmp_path / "imu.npz")
    with np.load(path) as z:
        entries = {k: z[k] for k in z.files}
    state = entries["weights.spotter"].copy()
    state[len(state) // 2] ^= 0xFF
    entries["weights.spotter"] = state
    np.savez(tmp_path / "bad.npz", **entries)
    with pytest.raises(ImuModelFileError, match="SHA-256"):
        load_recogniser(tmp_path / "bad.npz")


def test_a_recogniser_of_isolated_recordings_saves_too(tmp_path):
    from gestures.imu.recogniser import ImuRecogniser

    model = small_model()
    lower_only = ImuRecogniser()
    lower_only.spotter_, lower_only.lower_, lower_only.upper_, lower_only.info_ = None, model.lower_, None, {}
    lower_only.classes_, lower_only.n_channels_ = model.classes_, 6
    loaded = load_recogniser(save_recogniser(lower_only, tmp_path / "lower.npz"))
    assert loaded.spotter_ is None and loaded.upper_ is None
    np.testing.assert_array_equal(loaded.lower_.emissionprob_, model.lower_.emissionprob_)


def test_inconsistent_and_foreign_files_are_refused(tmp_path):
    path = save_recogniser(small_model(), tmp_path / "imu.npz")
    _rewrite(path, tmp_path / "frame.npz", {"frame": "world"})
    with pytest.raises(ImuModelFileError, match="frame"):
        load_recogniser(tmp_path / "frame.npz")
    # a network made for other spotting inputs (the 22 of format 2) would fail mid-stream
    with np.load(path) as z:
        spot_mean = z["array.spot_mean"]
    _rewrite(path, tmp_path / "inputs.npz", spot_mean=spot_mean[:22])
    with pytest.raises(ImuModelFileError, match="spotting network takes"):
        load_recogniser(tmp_path / "inputs.npz")
    (tmp_path / "junk.npz").write_bytes(b"junk")
    with pytest.raises(ImuModelFileError, match="not a readable"):
        load_recogniser(tmp_path / "junk.npz")
    with pytest.raises(ImuModelFileError, match="no IMU recogniser"):
        load_recogniser(tmp_path / "missing.npz")
    assert issubclass(ImuModelFileError, ModelFileError)


def test_the_shipped_model_is_in_the_current_format():
    from gestures.imu.pretrained import PRETRAINED_PATH, load_pretrained

    model = load_pretrained()
    assert PRETRAINED_PATH.name == "recogniser.npz" and model.upper_ is not None and model.spotter_ is not None
