"""The CNN of §3.2.1: its layer sizes, that it learns, and its safe weights file."""

import numpy as np
import pytest
import torch

from gestures.errors import HandModelFileError, ImageFormatError, ModelFileError, NotFittedError
from gestures.hand_images.classes import HAND_SHAPES
from gestures.hand_images.cnn import CNNClassifier, HandShapeNet
from gestures.hand_images.legacy import load_legacy_cnn
from gestures.hand_images.skin import GMMSkinModel
from gestures.persistence import load_model, save_model


def test_layers_have_the_sizes_of_fig_9():
    net = HandShapeNet()
    x = torch.zeros(2, 1, 28, 28)
    c2 = net.features[0](x)
    s3 = net.features[2](net.features[1](c2))
    c4 = net.features[3](s3)
    s5 = net.features[5](net.features[4](c4))
    assert tuple(c2.shape[1:]) == (6, 24, 24)
    assert tuple(s3.shape[1:]) == (6, 12, 12)
    assert tuple(c4.shape[1:]) == (12, 8, 8)
    assert tuple(s5.shape[1:]) == (12, 4, 4)
    assert net.classifier[1].in_features == 192 and net.classifier[1].out_features == 192
    assert net(x).shape == (2, 7)


def bars(n, rng):
    """Seven classes of synthetic crops: a bar at one of seven angles, with noise."""
    X = np.zeros((n, 28, 28), np.float32)
    y = rng.integers(0, 7, n)
    v, u = np.mgrid[0:28, 0:28] - 13.5
    for i, k in enumerate(y):
        a = np.pi * k / 7 + rng.normal(0, 0.05)
        d = np.abs(-np.sin(a) * u + np.cos(a) * v)
        X[i] = (d < 2.5) * 0.8 + rng.normal(0, 0.05, (28, 28))
    return X.clip(0, 1), y


def test_the_cnn_learns_a_seven_class_problem_and_generalises_to_new_samples():
    rng = np.random.default_rng(0)
    X, y = bars(700, rng)
    Xt, yt = bars(200, rng)
    cnn = CNNClassifier(epochs=8, random_state=0).fit(X, y)
    assert (cnn.predict(Xt) == yt).mean() > 0.9
    p = cnn.predict_proba(Xt[:5])
    assert p.shape == (5, 7) and np.allclose(p.sum(axis=1), 1, atol=1e-5)


def test_weights_round_trip_as_a_state_dict_loaded_weights_only(tmp_path):
    rng = np.random.default_rng(1)
    X, y = bars(70, rng)
    cnn = CNNClassifier(epochs=1).fit(X, y)
    path = tmp_path / "cnn.npz"
    cnn.save(path)
    weights = load_model(path, "hand-cnn", (1,)).weights   # torch.load(weights_only=True) inside
    assert set(weights["member0"]) >= {"features.0.weight", "classifier.3.bias"}
    again = CNNClassifier.load(path)
    assert np.array_equal(again.predict_proba(X), cnn.predict_proba(X))


def test_an_ensemble_averages_the_scores_of_its_members_and_saves_them_all(tmp_path):
    rng = np.random.default_rng(3)
    X, y = bars(140, rng)
    ens = CNNClassifier(epochs=2, n_members=2, random_state=5).fit(X, y)
    single = CNNClassifier(epochs=2, random_state=5).fit(X, y)
    assert len(ens.members_) == 2
    # member 0 is the single CNN of the same seed; member 1 differs (its own seed)
    p0 = CNNClassifier(epochs=2, random_state=5)
    p0.members_, p0.classes_ = [ens.members_[0]], ens.classes_
    p1 = CNNClassifier(epochs=2)
    p1.members_, p1.classes_ = [ens.members_[1]], ens.classes_
    assert np.allclose(p0.predict_proba(X), single.predict_proba(X), atol=1e-6)
    assert not np.allclose(p0.predict_proba(X), p1.predict_proba(X))
    assert np.allclose(ens.predict_proba(X), (p0.predict_proba(X) + p1.predict_proba(X)) / 2, atol=1e-6)
    ens.save(tmp_path / "ens.npz")
    again = CNNClassifier.load(tmp_path / "ens.npz")
    assert again.n_members == 2 and np.allclose(again.predict_proba(X), ens.predict_proba(X))


def test_a_former_version_1_file_with_one_state_dict_still_loads(tmp_path):
    rng = np.random.default_rng(4)
    X, y = bars(70, rng)
    cnn = CNNClassifier(epochs=1).fit(X, y)
    torch.save({"format": "therblig-hand-cnn", "version": 1, "classes": list(HAND_SHAPES),
                "state_dict": cnn.members_[0].state_dict(), "settings": {"epochs": 1}}, tmp_path / "v1.pt")
    again = load_legacy_cnn(tmp_path / "v1.pt")
    # version 1 predicted from the crop alone, so it is read back without the zoomed test views
    assert again.n_members == 1 and again.test_views == ()
    cnn.test_views = ()
    assert np.allclose(again.predict_proba(X), cnn.predict_proba(X))


def test_broken_weight_files_are_refused(tmp_path):
    rng = np.random.default_rng(2)
    X, y = bars(30, rng)
    path = tmp_path / "cnn.npz"
    CNNClassifier(epochs=1).fit(X, y).save(path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])
    with pytest.raises(HandModelFileError):
        CNNClassifier.load(path)
    GMMSkinModel(n_components=1, n_background_components=1).fit(
        np.full((40, 3), 180, np.uint8) + np.arange(40)[:, None].astype(np.uint8),
        np.full((40, 3), 60, np.uint8) + np.arange(40)[:, None].astype(np.uint8)).save(tmp_path / "skin.npz")
    with pytest.raises(HandModelFileError, match="not a 'hand-cnn'"):
        CNNClassifier.load(tmp_path / "skin.npz")
    with pytest.raises(HandModelFileError, match="no hand-shape CNN file"):
        CNNClassifier.load(tmp_path / "missing.npz")
    torch.save({"format": "something-else"}, tmp_path / "other.pt")
    with pytest.raises(ModelFileError, match="not a therblig-hand-cnn"):
        load_legacy_cnn(tmp_path / "other.pt")


def test_a_weights_file_with_bad_settings_is_refused(tmp_path):
    cnn = CNNClassifier(epochs=1).fit(*bars(30, np.random.default_rng(6)))
    cnn.save(tmp_path / "cnn.npz")
    for name, views, message in (("text", "zoom", "settings"), ("zero", ((0.0, 0.0),), "scale > 0"),
                                 ("short", ((1.0,),), "scale > 0")):
        f = load_model(tmp_path / "cnn.npz", "hand-cnn", (1,))
        f.meta["settings"]["test_views"] = views
        save_model(tmp_path / f"{name}.npz", f)
        with pytest.raises(HandModelFileError, match=message):
            CNNClassifier.load(tmp_path / f"{name}.npz")


def test_wrong_inputs_get_clear_errors():
    with pytest.raises(NotFittedError):
        CNNClassifier().predict(np.zeros((1, 28, 28)))
    with pytest.raises(ImageFormatError, match="28, 28"):
        CNNClassifier(epochs=1).fit(np.zeros((3, 32, 32)), [0, 1, 2])
    with pytest.raises(ImageFormatError, match="labels"):
        CNNClassifier(epochs=1).fit(np.zeros((2, 28, 28)), [0, 9])


def test_test_views_are_the_crop_zoomed_as_grid_sample_would_and_their_scores_are_averaged():
    from gestures.hand_images.cnn import TEST_VIEWS, _warp

    x = torch.rand(3, 1, 28, 28)
    for angle, scale in TEST_VIEWS + ((25.0, 1.2),):
        a = np.radians(angle)
        c, s = np.cos(a) / scale, np.sin(a) / scale
        theta = torch.tensor([[c, -s, 0.0], [s, c, 0.0]], dtype=torch.float32).expand(3, 2, 3)
        grid = torch.nn.functional.affine_grid(theta, [3, 1, 28, 28], align_corners=False)
        ref = torch.nn.functional.grid_sample(x, grid, align_corners=False)
        assert torch.allclose(_warp(x, angle, scale), ref, atol=1e-5)
    rng = np.random.default_rng(5)
    X, y = bars(70, rng)
    cnn = CNNClassifier(epochs=1, test_views=((0.0, 1.1),)).fit(X, y)
    net = cnn.members_[0]
    with torch.no_grad():
        xt = torch.from_numpy(X[:, None])
        expected = (torch.softmax(net(xt), 1) + torch.softmax(net(_warp(xt, 0.0, 1.1)), 1)) / 2
    assert np.allclose(cnn.predict_proba(X), expected.numpy(), atol=1e-5)
