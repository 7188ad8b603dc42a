"""Issue 14, defect 3: the hand-shape CNN's weights and the skin GMM are sealed and checked.

Any flipped bit of a model file is refused (the whole-file SHA-256 seal of gestures.persistence,
over the manifest and the zip headers too), and a file whose checksums are right but whose
content is NaN is refused as well.  ``therblig bench fuzz`` flips thirty bits per file; these
tests flip a few.
"""

import numpy as np
import pytest
import torch

from gestures.errors import HandModelFileError
from gestures.hand_images.cnn import CNNClassifier, HandShapeNet
from gestures.hand_images.skin import GMMSkinModel
from gestures.persistence import ModelFile, load_model, save_model


def _cnn_file(path):
    torch.manual_seed(0)
    cnn = CNNClassifier()
    cnn.members_, cnn.classes_ = [HandShapeNet().eval()], np.arange(7)
    cnn.save(path)
    return path


def _skin_file(path):
    rng = np.random.default_rng(0)
    skin = np.clip(rng.normal((224, 172, 140), 6, (200, 3)), 0, 255).astype(np.uint8)
    desk = np.clip(rng.normal((200, 200, 196), 6, (200, 3)), 0, 255).astype(np.uint8)
    GMMSkinModel(n_components=2, n_background_components=2).fit(skin, desk).save(path)
    return path


def _flipped(path, bit, out):
    data = bytearray(path.read_bytes())
    data[bit // 8] ^= 1 << (bit % 8)
    out.write_bytes(bytes(data))
    return out


def _positions(path, n, seed):
    """``n`` bit positions: the first and last bytes (zip header and seal), the manifest, and random ones."""
    data = path.read_bytes()
    manifest = data.find(b'"kind"')
    fixed = [3, 8 * (len(data) - 1), 8 * (len(data) - 90) + 2, 8 * manifest + 1]
    rng = np.random.default_rng(seed)
    return fixed + [int(b) for b in rng.integers(0, 8 * len(data), n - len(fixed))]


@pytest.mark.parametrize("make, load", [(_cnn_file, CNNClassifier.load), (_skin_file, GMMSkinModel.load)],
                         ids=["cnn", "skin-gmm"])
def test_a_single_flipped_bit_anywhere_in_the_file_is_refused(tmp_path, make, load):
    path = make(tmp_path / "model.npz")
    load(path)  # the intact file loads
    for bit in _positions(path, 6, seed=14):
        with pytest.raises(HandModelFileError, match="damaged|not a readable|corrupt|not a therblig"):
            load(_flipped(path, bit, tmp_path / "flipped.npz"))


def test_nan_weights_of_the_cnn_are_refused_even_with_matching_checksums(tmp_path):
    path = _cnn_file(tmp_path / "cnn.npz")
    f = load_model(path, "hand-cnn", (1,))
    state = dict(f.weights["member0"])
    name = next(k for k, v in state.items() if v.is_floating_point())
    state[name] = torch.full_like(state[name], float("nan"))
    f.weights["member0"] = state
    save_model(tmp_path / "nan.npz", f)
    with pytest.raises(HandModelFileError, match="NaN"):
        CNNClassifier.load(tmp_path / "nan.npz")


@pytest.mark.parametrize("array", ["skin_means", "skin_weights", "background_covariances"])
def test_nan_arrays_of_the_skin_model_are_refused(tmp_path, array):
    f = load_model(_skin_file(tmp_path / "skin.npz"), "skin-gmm", (1,))
    a = f.arrays[array].copy()
    a.flat[0] = np.nan
    f.arrays[array] = a
    save_model(tmp_path / "nan.npz", ModelFile(f.kind, f.kind_version, f.meta, f.arrays))
    with pytest.raises(HandModelFileError, match=f"{array}.*NaN"):
        GMMSkinModel.load(tmp_path / "nan.npz")


def test_skin_mixture_weights_that_do_not_sum_to_one_are_refused(tmp_path):
    f = load_model(_skin_file(tmp_path / "skin.npz"), "skin-gmm", (1,))
    f.arrays["skin_weights"] = f.arrays["skin_weights"] * 3
    save_model(tmp_path / "w.npz", ModelFile(f.kind, f.kind_version, f.meta, f.arrays))
    with pytest.raises(HandModelFileError, match="skin_weights"):
        GMMSkinModel.load(tmp_path / "w.npz")


def test_cnn_settings_of_the_wrong_type_are_refused(tmp_path):
    f = load_model(_cnn_file(tmp_path / "cnn.npz"), "hand-cnn", (1,))
    f.meta["settings"]["epochs"] = "many"
    save_model(tmp_path / "s.npz", f)
    with pytest.raises(HandModelFileError, match="settings.epochs must be a whole number"):
        CNNClassifier.load(tmp_path / "s.npz")
