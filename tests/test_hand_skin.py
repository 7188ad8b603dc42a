"""Skin segmentation: eq. (1)'s fixed YCbCr box and the GMM skin model, saved safely."""

import numpy as np
import pytest

from gestures.errors import ImageFormatError, ModelFileError, NotFittedError
from gestures.hand_images.skin import GMMSkinModel, ThresholdSkin, cell_samples, rgb_to_ycbcr, session_samples

SKIN = np.array([224, 172, 140])
DARK_SKIN = np.array([110, 70, 50])
PALE_SKIN = np.array([250, 225, 210])
DESK = np.array([200, 200, 196])
RED_CUBE = np.array([200, 25, 25])


def image_of(colour, n=32):
    return np.tile(np.asarray(colour, np.uint8), (n, n, 1))


def noisy(colour, n, rng, std=6.0):
    return np.clip(np.asarray(colour) + rng.normal(0, std, (n, 3)), 0, 255).astype(np.uint8)


def test_ycbcr_of_grey_is_neutral_and_of_red_has_high_cr():
    ycc = rgb_to_ycbcr(np.array([[[128, 128, 128], [255, 0, 0]]], np.uint8))[0]
    assert ycc[0] == pytest.approx([128, 128, 128], abs=0.5)
    assert ycc[1, 2] > 200


def test_threshold_accepts_light_skin_and_rejects_desk_and_red_cube():
    thr = ThresholdSkin()
    assert thr.predict_mask(image_of(SKIN)).all()
    assert not thr.predict_mask(image_of(DESK)).any()
    assert not thr.predict_mask(image_of(RED_CUBE)).any()


def test_gmm_learns_skin_against_the_background_it_was_shown():
    rng = np.random.default_rng(0)
    skin = np.concatenate([noisy(SKIN, 400, rng), noisy(DARK_SKIN, 400, rng)])
    background = np.concatenate([noisy(DESK, 400, rng), noisy(RED_CUBE, 400, rng), noisy([60, 60, 60], 400, rng)])
    model = GMMSkinModel(n_components=2, n_background_components=3, smoothing=0).fit(skin, background)
    assert model.predict_mask(image_of(SKIN)).mean() > 0.99
    assert model.predict_mask(image_of(DARK_SKIN)).mean() > 0.99
    assert model.predict_mask(image_of(DESK)).mean() < 0.01
    assert model.predict_mask(image_of(RED_CUBE)).mean() < 0.01


def test_gmm_round_trips_through_its_npz_file(tmp_path):
    rng = np.random.default_rng(1)
    model = GMMSkinModel(n_components=2, n_background_components=2).fit(
        noisy(SKIN, 300, rng), noisy(DESK, 300, rng))
    path = tmp_path / "skin.npz"
    model.save(path)
    again = GMMSkinModel.load(path)
    img = np.clip(rng.normal(150, 50, (40, 40, 3)), 0, 255).astype(np.uint8)
    assert np.array_equal(model.predict_mask(img), again.predict_mask(img))
    assert not list(tmp_path.glob(".tmp-*"))  # no temp file left behind


def test_truncated_or_foreign_skin_file_is_refused(tmp_path):
    rng = np.random.default_rng(2)
    path = tmp_path / "skin.npz"
    GMMSkinModel(n_components=1, n_background_components=1).fit(noisy(SKIN, 50, rng), noisy(DESK, 50, rng)).save(path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelFileError, match="truncated or corrupt"):
        GMMSkinModel.load(path)
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ModelFileError, match="no manifest"):
        GMMSkinModel.load(tmp_path / "other.npz")


def test_bad_images_get_clear_errors():
    model = ThresholdSkin()
    with pytest.raises(ImageFormatError, match=r"\(H, W, 3\)"):
        model.predict_mask(np.zeros((32, 32), np.uint8))
    with pytest.raises(ImageFormatError, match="uint8"):
        model.predict_mask(np.zeros((32, 32, 3), np.float32))
    with pytest.raises(ImageFormatError, match=r"\(H, W, 3\)"):
        model.predict_mask(np.zeros((32, 32, 4), np.uint8))
    with pytest.raises(NotFittedError):
        GMMSkinModel().predict_mask(image_of(SKIN))


def test_cell_samples_take_the_disk_round_the_hand_centre():
    img = image_of(DESK, 40)
    img[15:25, 15:25] = SKIN
    pix = cell_samples(img, (20, 20), 4)
    assert len(pix) > 40 and (pix == SKIN).all()


def test_shading_floor_covers_the_same_skin_turned_away_from_the_light():
    # sampled only where the hand faces the light (a pale, nearly white palm) the mixture
    # misses the shaded fingers; adding the samples at lower intensity finds them
    rng = np.random.default_rng(4)
    lit, shaded = np.array([250, 215, 190]), np.array([200, 172, 152])   # the same skin x0.8
    background = np.concatenate([noisy(DESK, 400, rng), noisy([90, 90, 92], 400, rng)])
    sample = noisy(lit, 600, rng, std=3.0)
    plain = GMMSkinModel(n_components=2, n_background_components=2, smoothing=0, shading_floor=None)
    shading = GMMSkinModel(n_components=2, n_background_components=2, smoothing=0, shading_floor=0.75)
    assert plain.fit(sample, background).predict_mask(image_of(shaded)).mean() < 0.05
    assert shading.fit(sample, background).predict_mask(image_of(shaded)).mean() > 0.95
    assert shading.predict_mask(image_of(DESK)).mean() < 0.01


def test_shading_floor_outside_zero_to_one_is_refused():
    rng = np.random.default_rng(5)
    with pytest.raises(ValueError, match="shading_floor"):
        GMMSkinModel(n_components=1, n_background_components=1, shading_floor=1.5).fit(
            noisy(SKIN, 50, rng), noisy(DESK, 50, rng))


def test_a_model_adapted_to_a_new_users_session_finds_their_skin_and_still_the_trained_skin():
    # trained on one tone only; a new user (a pale one) is missed until their own 15-cell
    # samples extend the skin mixture; the trained tone and the desk are classified as before
    rng = np.random.default_rng(6)
    background = np.concatenate([noisy(DESK, 400, rng), noisy(RED_CUBE, 400, rng), noisy([60, 60, 60], 400, rng)])
    trained = GMMSkinModel(n_components=2, n_background_components=3, smoothing=0).fit(
        noisy(SKIN, 600, rng), background)
    assert trained.predict_mask(image_of(PALE_SKIN)).mean() < 0.05
    adapted = trained.adapted(noisy(PALE_SKIN, 600, rng), weight=0.5)
    assert adapted.predict_mask(image_of(PALE_SKIN)).mean() > 0.95
    assert adapted.predict_mask(image_of(SKIN)).mean() > 0.95
    assert adapted.predict_mask(image_of(DESK)).mean() < 0.01
    assert adapted.predict_mask(image_of(RED_CUBE)).mean() < 0.01
    assert adapted.skin_gmm_.n_components == 4 and np.isclose(adapted.skin_gmm_.weights_.sum(), 1.0)
    assert trained.predict_mask(image_of(PALE_SKIN)).mean() < 0.05       # the original is unchanged
    with pytest.raises(ValueError, match="weight"):
        trained.adapted(noisy(PALE_SKIN, 600, rng), weight=0.0)
    with pytest.raises(NotFittedError):
        GMMSkinModel().adapted(noisy(PALE_SKIN, 600, rng))


def test_a_sampling_session_gives_skin_round_each_hand_centre_and_background_far_from_it():
    frames = []
    for centre in ((10, 10), (30, 30)):
        img = image_of(DESK, 40)
        img[centre[1] - 3:centre[1] + 4, centre[0] - 3:centre[0] + 4] = SKIN
        frames.append(img)
    skin, background = session_samples(frames, [(10, 10), (30, 30)], [3, 3], smoothing=0)
    assert len(skin) == 2 * len(cell_samples(frames[0], (10, 10), 3)) and (skin == SKIN).all()
    assert len(background) > 100 and (background == DESK).all()


def test_the_recogniser_adapts_its_skin_model_to_the_teacher_of_a_demonstration_with_a_session():
    from gestures.hand_images.cnn import CNNClassifier
    from gestures.hand_images.demo_file import Demonstration, SkinSession
    from gestures.hand_images.recogniser import HandImageRecogniser

    rng = np.random.default_rng(7)
    background = np.concatenate([noisy(DESK, 400, rng), noisy(RED_CUBE, 400, rng)])
    skin = GMMSkinModel(n_components=2, n_background_components=2, smoothing=0).fit(noisy(SKIN, 600, rng), background)
    session_frames = np.stack([image_of(DESK, 40) for _ in range(3)])
    session_frames[:, 14:26, 14:26] = PALE_SKIN
    meta = dict(camera=dict(intrinsics={}, metres_per_pixel=0.003), colours={"red": [0.8, 0.1, 0.1]})
    frames = np.stack([image_of(PALE_SKIN, 40)] * 2)
    plain = Demonstration(frames, np.arange(2) / 15.0, meta)
    taught = Demonstration(frames, np.arange(2) / 15.0, meta,
                           SkinSession(session_frames, np.full((3, 2), 20.0), np.full(3, 5.0)))
    rec = HandImageRecogniser.from_stages(skin, CNNClassifier())
    assert rec.skin_for(plain) is skin and rec.skin_for(plain).predict_mask(frames[0]).mean() < 0.05
    assert rec.skin_for(taught).predict_mask(frames[0]).mean() > 0.95
    rec.teacher_weight = None                       # a recogniser told to ignore sessions
    assert rec.skin_for(taught) is skin
    few = Demonstration(frames, np.arange(2) / 15.0, meta,
                        SkinSession(session_frames, np.full((3, 2), 20.0), np.full(3, 0.5)))
    rec.teacher_weight = 0.5                        # a session whose disks hold too little skin
    with pytest.raises(ImageFormatError, match="teacher's skin session"):
        rec.skin_for(few)
