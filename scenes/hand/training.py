"""Training the hand-image recogniser on rendered data (used by the benchmark and the CLI).

``train_skin_model`` runs the §3.1.2 sampling session (an open hand over each of the 15
workspace cells, under both lights) and fits the GMM; ``calibrate_images`` turns rendered
images into 28 x 28 crops with the trained skin model; ``train_recogniser`` does both and
fits the CNN.  Nothing here is tuned per test set: the same settings serve every split.
"""

from __future__ import annotations

import sys

import numpy as np

from gestures.errors import GestureError
from gestures.hand_images.cnn import CNNClassifier
from gestures.hand_images.recogniser import DEFAULT_CROP_M, DEFAULT_SIZE_NORMALISE, HandImageRecogniser
from gestures.hand_images.skin import GMMSkinModel, session_samples
from scenes.hand.dataset import Subject, render_dataset, skin_calibration_images
from scenes.hand.desk import TopCamera


def train_skin_model(subjects: list[Subject], seed: int, lights=("on", "off"), smoothing: float = 1.0) -> GMMSkinModel:
    skin, background = [], []
    rng = np.random.default_rng(seed)
    for li, light in enumerate(lights):
        session = list(skin_calibration_images(subjects, light, seed + li))
        s, b = session_samples([x[0] for x in session], [x[1] for x in session], [x[2] for x in session],
                               smoothing, rng=rng)
        skin.append(s)
        background.append(b)
    return GMMSkinModel(smoothing=smoothing, random_state=seed).fit(np.concatenate(skin), np.concatenate(background))


def calibrate_images(skin, rgbs: np.ndarray, crop_m: float = DEFAULT_CROP_M,
                     metres_per_pixel: float | None = None, size_normalise: float | None = DEFAULT_SIZE_NORMALISE):
    """Crops (N, 28, 28), masks (N, 56, 56) and a flag per image (False: no usable hand).

    ``size_normalise=None`` crops the paper's fixed square of ``crop_m``."""
    from gestures.hand_images.calibration import HandCalibrator

    mpp = metres_per_pixel or TopCamera().metres_per_pixel()
    calib = HandCalibrator(crop_px=crop_m / mpp, size_normalise=size_normalise)
    n = len(rgbs)
    grey = np.zeros((n, 28, 28), np.float32)
    masks = np.zeros((n, 56, 56), bool)
    ok = np.zeros(n, bool)
    for i, rgb in enumerate(rgbs):
        try:
            hand = calib.transform(rgb, skin.predict_mask(rgb))
        except GestureError:
            continue
        grey[i], masks[i], ok[i] = hand.grey, hand.mask, True
    return grey, masks, ok


def train_recogniser(subjects: list[Subject], n_per_class: int, seed: int, epochs: int = 200,
                     verbose: bool = False) -> HandImageRecogniser:
    log = (lambda m: print(m, file=sys.stderr, flush=True)) if verbose else (lambda m: None)
    log(f"skin model: sampling 15 cells x {len(subjects)} subjects x 2 lights")
    skin = train_skin_model(subjects, seed)
    log(f"rendering {n_per_class} images x 7 shapes x {len(subjects)} subjects")
    data = render_dataset(subjects, n_per_class, seed + 1)
    grey, _, ok = calibrate_images(skin, data["rgb"])
    log(f"training the CNN on {ok.sum()} crops ({(~ok).sum()} images without a usable hand left out)")
    cnn = CNNClassifier(epochs=epochs, random_state=seed).fit(grey[ok], data["label"][ok])
    return HandImageRecogniser.from_stages(skin, cnn)


#: The settings the shipped hand-image models were made with (``therblig models rebuild``); the
#: same as ``therblig bench hand-images --seed 0 --per-class 100 --epochs 200 --members 1``, the
#: CNN's own defaults (200 epochs since stop 14; the shipped models were rebuilt with it at stop 15).
SHIPPED = dict(seed=0, per_class=100, epochs=200, members=1)
N_SUBJECTS = 8


def train_shipped_models(seed: int = SHIPPED["seed"], per_class: int = SHIPPED["per_class"],
                         epochs: int = SHIPPED["epochs"], members: int = SHIPPED["members"],
                         verbose: bool = False) -> HandImageRecogniser:
    """The recogniser of the demonstrations, trained as the benchmark trains it on all 8
    subjects: the skin GMM from every subject's 15-cell session (seed + 99), the CNN on the
    calibrated crops of ``per_class`` rendered images per shape and subject (seed + 1)."""
    from scenes.hand.dataset import make_subjects

    log = (lambda m: print(m, file=sys.stderr, flush=True)) if verbose else (lambda m: None)
    subjects = make_subjects(N_SUBJECTS, seed=seed)
    log(f"rendering {per_class} images x 7 shapes x {N_SUBJECTS} subjects")
    data = render_dataset(subjects, per_class, seed=seed + 1)
    log("skin GMM from the 15-cell calibration session of all subjects")
    skin = train_skin_model(subjects, seed=seed + 99)
    grey, _, ok = calibrate_images(skin, data["rgb"])
    log(f"training the CNN on {int(ok.sum())} crops ({int((~ok).sum())} images without a usable hand left out)")
    cnn = CNNClassifier(epochs=epochs, n_members=members, random_state=seed).fit(grey[ok], data["label"][ok])
    return HandImageRecogniser.from_stages(skin, cnn)
