"""The demonstration file: frames + timestamps + JSON metadata in one NPZ, refused when damaged."""

import numpy as np
import pytest

from gestures.errors import ModelFileError
from gestures.hand_images.demo_file import DEMO_VERSION, Demonstration, SkinSession, load_demonstration, save_demonstration
from gestures.hand_images.files import atomic_save_npz, encode_json


def small_demo(n=5):
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (n, 20, 24, 3), dtype=np.uint8)
    meta = dict(camera=dict(intrinsics=dict(width=24, height=20, fx=30, fy=30, cx=11.5, cy=9.5),
                            world_from_camera=np.eye(4).tolist(), metres_per_pixel=0.003),
                colours={"red": [0.8, 0.1, 0.1], "blue": [0.1, 0.2, 0.8]},
                truth=dict(order=["blue", "red"]))
    return Demonstration(frames, np.arange(n) / 15.0, meta)


def test_a_saved_demonstration_loads_back_identically(tmp_path):
    demo = small_demo()
    path = tmp_path / "demo.npz"
    save_demonstration(path, demo)
    again = load_demonstration(path)
    assert np.array_equal(again.frames, demo.frames)
    assert np.array_equal(again.timestamps, demo.timestamps)
    assert again.metadata["version"] == DEMO_VERSION
    assert again.metadata["truth"]["order"] == ["blue", "red"]
    assert again.colours["red"] == (0.8, 0.1, 0.1)
    # plain NPZ: readable without pickle by anyone
    with np.load(path, allow_pickle=False) as data:
        assert set(data.files) == {"frames", "timestamps", "metadata_json"}


def test_truncated_and_corrupt_files_are_refused(tmp_path):
    path = tmp_path / "demo.npz"
    save_demonstration(path, small_demo())
    data = path.read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) - 200])
    with pytest.raises(ModelFileError, match="truncated or corrupt"):
        load_demonstration(tmp_path / "cut.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip at all" * 10)
    with pytest.raises(ModelFileError):
        load_demonstration(tmp_path / "junk.npz")
    with pytest.raises(ModelFileError, match="no such file"):
        load_demonstration(tmp_path / "absent.npz")


def write_raw(path, frames, timestamps, meta):
    atomic_save_npz(path, {"frames": frames, "timestamps": timestamps, "metadata_json": encode_json(meta)})


def test_files_of_another_format_or_version_or_with_bad_contents_are_refused(tmp_path):
    d = small_demo()
    good = dict(d.metadata, format="therblig-demonstration", version=DEMO_VERSION)
    cases = {
        "foreign": (d.frames, d.timestamps, dict(good, format="video"), "not a demonstration file"),
        "future": (d.frames, d.timestamps, dict(good, version=99), "version 99"),
        "time": (d.frames, d.timestamps[::-1].copy(), good, "strictly increasing"),
        "grey": (d.frames[..., 0], d.timestamps, good, r"uint8 \(N, H, W, 3\)"),
        "count": (d.frames, d.timestamps[:3], good, "5 frames but timestamps"),
        "nocam": (d.frames, d.timestamps, {k: v for k, v in good.items() if k != "camera"}, "camera"),
    }
    for name, (frames, times, meta, message) in cases.items():
        path = tmp_path / f"{name}.npz"
        write_raw(path, frames, times, meta)
        with pytest.raises(ModelFileError, match=message):
            load_demonstration(path)


def test_metadata_that_is_not_json_is_refused(tmp_path):
    d = small_demo()
    path = tmp_path / "bad.npz"
    atomic_save_npz(path, {"frames": d.frames, "timestamps": d.timestamps,
                           "metadata_json": np.frombuffer(b"{not json", np.uint8)})
    with pytest.raises(ModelFileError, match="not valid JSON"):
        load_demonstration(path)


def with_session(demo, k=3):
    rng = np.random.default_rng(1)
    frames = rng.integers(0, 256, (k,) + demo.frames.shape[1:], dtype=np.uint8)
    return Demonstration(demo.frames, demo.timestamps, demo.metadata,
                         SkinSession(frames, rng.uniform(5, 15, (k, 2)), np.full(k, 3.0)))


def test_the_teachers_skin_session_is_saved_and_loaded_with_the_demonstration(tmp_path):
    demo = with_session(small_demo())
    save_demonstration(tmp_path / "demo.npz", demo)
    again = load_demonstration(tmp_path / "demo.npz")
    assert np.array_equal(again.calibration.frames, demo.calibration.frames)
    assert np.array_equal(again.calibration.palm_px, demo.calibration.palm_px)
    assert np.array_equal(again.calibration.radius_px, demo.calibration.radius_px)
    assert load_demonstration_without_session(tmp_path).calibration is None


def load_demonstration_without_session(tmp_path):
    save_demonstration(tmp_path / "plain.npz", small_demo())
    return load_demonstration(tmp_path / "plain.npz")


def test_a_damaged_skin_session_is_refused(tmp_path):
    d = with_session(small_demo())
    good = dict(d.metadata, format="therblig-demonstration", version=DEMO_VERSION)
    base = {"frames": d.frames, "timestamps": d.timestamps, "metadata_json": encode_json(good)}
    s = d.calibration
    cases = {
        "partial": ({"calibration_frames": s.frames}, "needs all of"),
        "count": ({"calibration_frames": s.frames, "calibration_palm_px": s.palm_px[:2],
                   "calibration_radius_px": s.radius_px}, "3 frames but hand centres"),
        "size": ({"calibration_frames": s.frames[:, :10], "calibration_palm_px": s.palm_px,
                  "calibration_radius_px": s.radius_px}, "differ from the frames"),
        "radius": ({"calibration_frames": s.frames, "calibration_palm_px": s.palm_px,
                    "calibration_radius_px": -s.radius_px}, "radii positive"),
    }
    for name, (extra, message) in cases.items():
        atomic_save_npz(tmp_path / f"{name}.npz", dict(base, **extra))
        with pytest.raises(ModelFileError, match=message):
            load_demonstration(tmp_path / f"{name}.npz")
