import json
import os

import numpy as np
import pytest

from gestures.errors import ModelFileError
from gestures.imu.persistence import VERSION, load_recognizer, save_recognizer
from gestures.imu.streaming import StreamingRecognizer
from tests.imu_helpers import session, small_model


def test_a_saved_recogniser_loads_and_recognises_the_same(tmp_path):
    model = small_model()
    path = save_recognizer(model, tmp_path / "imu")
    assert path.name == "imu.npz"
    assert sorted(os.listdir(tmp_path)) == ["imu.npz"]  # one file, no temporary files left
    loaded = load_recognizer(path)
    assert loaded.frame == model.frame == "gravity"
    s = session(1, 4)
    a = StreamingRecognizer(model).run(s.timestamps[:4000], s.samples[:4000])
    b = StreamingRecognizer(loaded).run(s.timestamps[:4000], s.samples[:4000])
    assert [e.command for e in a] == [e.command for e in b] and len(a) > 2
    for x, y in zip(a, b):
        np.testing.assert_allclose(x.posterior, y.posterior, atol=1e-9)


def _rewrite(src, dst, **changes):
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    arrays.update(changes)
    np.savez(dst, **arrays)


def test_a_damaged_network_is_detected(tmp_path):
    path = save_recognizer(small_model(), tmp_path / "imu.npz")
    with np.load(path) as z:
        state = z["spotter_state"].copy()
    state[len(state) // 2] ^= 0xFF
    _rewrite(path, tmp_path / "bad.npz", spotter_state=state)
    with pytest.raises(ModelFileError, match="digest"):
        load_recognizer(tmp_path / "bad.npz")


def test_other_versions_and_foreign_files_are_refused(tmp_path):
    path = save_recognizer(small_model(), tmp_path / "imu.npz")
    with np.load(path) as z:
        meta = json.loads(str(z["meta"]))
    meta["version"] = VERSION + 1
    _rewrite(path, tmp_path / "future.npz", meta=np.array(json.dumps(meta)))
    with pytest.raises(ModelFileError, match="version"):
        load_recognizer(tmp_path / "future.npz")
    meta["version"], meta["frame"] = VERSION, "world"
    _rewrite(path, tmp_path / "frame.npz", meta=np.array(json.dumps(meta)))
    with pytest.raises(ModelFileError, match="frame"):
        load_recognizer(tmp_path / "frame.npz")
    # a network made for other spotting inputs (the 22 of format 2) would fail mid-stream
    with np.load(path) as z:
        spot_mean = z["spot_mean"]
    _rewrite(path, tmp_path / "inputs.npz", spot_mean=spot_mean[:22])
    with pytest.raises(ModelFileError, match="spotting network takes"):
        load_recognizer(tmp_path / "inputs.npz")
    (tmp_path / "junk.npz").write_bytes(b"junk")
    with pytest.raises(ModelFileError, match="not a readable"):
        load_recognizer(tmp_path / "junk.npz")
    with pytest.raises(ModelFileError, match="no recogniser"):
        load_recognizer(tmp_path / "missing.npz")
