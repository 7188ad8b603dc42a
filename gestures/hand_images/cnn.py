"""The CNN of §3.2.1 in torch (CPU), wrapped as a scikit-learn style classifier.

I1 28x28 -> C2 six 5x5 convolutions (6 @ 24x24) -> S3 2x2 subsampling (6 @ 12x12)
-> C4 twelve 5x5 convolutions (12 @ 8x8) -> S5 2x2 subsampling (12 @ 4x4) -> N6 192
-> H7 192 -> O8 7.  Subsampling is 2x2 averaging (LeNet's); the non-linearity is ReLU and
O8 is a softmax, whose values are the "O8 scores" the post-processing of §3.2.2 thresholds.

Weights are saved through :mod:`gestures.persistence` as torch state dicts (one per ensemble
member) with the class names and the training settings, loaded with ``weights_only=True``.
"""

from __future__ import annotations

import functools
import os

import numpy as np
import torch
from torch import nn

from common import schema
from gestures.errors import HandModelFileError, ImageFormatError, NotFittedError
from gestures.hand_images.calibration import CROP_SIZE
from gestures.hand_images.classes import HAND_SHAPES
from gestures.persistence import ModelFile, load_model, save_model

CNN_KIND = "hand-cnn"
# (degrees, scale) views averaged with each crop at prediction: the crop zoomed in and out by
# about the ±8 % by which the size normalisation (sqrt of the hand's area) varies between the
# shapes of one hand; inside the training augmentation's range.  Chosen on development
# subjects (gestures/hand_images/README.md).
TEST_VIEWS = ((0.0, 1.08), (0.0, 0.93))
CNN_VERSION = 1   # of the kind "hand-cnn"; files of the former torch format: gestures.hand_images.legacy


class HandShapeNet(nn.Module):
    """I1-C2-S3-C4-S5-N6-H7-O8 of Fig. 9."""

    def __init__(self, n_classes: int = len(HAND_SHAPES)):
        super().__init__()
        self.features = nn.Sequential(
            nn.Conv2d(1, 6, 5), nn.ReLU(), nn.AvgPool2d(2),      # C2, S3
            nn.Conv2d(6, 12, 5), nn.ReLU(), nn.AvgPool2d(2),     # C4, S5
        )
        self.classifier = nn.Sequential(
            nn.Flatten(),                                        # N6: 12 * 4 * 4 = 192
            nn.Linear(192, 192), nn.ReLU(),                      # H7
            nn.Linear(192, n_classes),                           # O8 (logits)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.classifier(self.features(x))


def check_crops(X) -> np.ndarray:
    X = np.asarray(X, dtype=np.float32)
    if X.ndim != 3 or X.shape[1:] != (CROP_SIZE, CROP_SIZE):
        raise ImageFormatError(f"expected calibrated crops of shape (N, {CROP_SIZE}, {CROP_SIZE}), got {X.shape}")
    return X


class CNNClassifier:
    """Train and apply :class:`HandShapeNet` (Adam, cross-entropy, fixed seed, CPU).

    ``n_members`` networks of the same architecture, each from its own seed (initial weights,
    batch order, augmentation), are trained on the same data and their O8 scores averaged:
    a small ensemble whose members err on different images.  ``rotate_deg``, ``scale_jitter``,
    ``shift_px`` and ``gain_jitter`` bound the training augmentation (see :func:`_augment`).
    ``test_views``: (degrees, scale) turns and zooms of each crop, within the augmentation's
    range, whose scores are averaged with the crop's own at prediction (what calibration may
    have left: a size off by the shape's area, a principal axis a few degrees off).
    """

    def __init__(self, epochs: int = 200, batch_size: int = 64, learning_rate: float = 2e-3,
                 weight_decay: float = 1e-4, augment: bool = True, random_state: int = 0,
                 n_threads: int = 1, n_members: int = 1, rotate_deg: float = 10.0,
                 scale_jitter: float = 0.12, shift_px: float = 2.0, gain_jitter: float = 0.15,
                 label_smoothing: float = 0.0, test_views: tuple = TEST_VIEWS):
        self.epochs = epochs
        self.batch_size = batch_size
        self.learning_rate = learning_rate
        self.weight_decay = weight_decay
        self.augment = augment
        self.random_state = random_state
        self.n_threads = n_threads
        self.n_members = n_members
        self.rotate_deg = rotate_deg
        self.scale_jitter = scale_jitter
        self.shift_px = shift_px
        self.gain_jitter = gain_jitter
        self.label_smoothing = label_smoothing
        self.test_views = test_views

    def fit(self, X, y) -> "CNNClassifier":
        X = check_crops(X)
        y = np.asarray(y, dtype=np.int64)
        if len(X) != len(y) or len(X) == 0:
            raise ImageFormatError(f"{len(X)} crops but {len(y)} labels")
        if y.min() < 0 or y.max() >= len(HAND_SHAPES):
            raise ImageFormatError(f"labels must lie in 0..{len(HAND_SHAPES) - 1}")
        if int(self.n_members) < 1:
            raise ValueError(f"n_members must be at least 1, got {self.n_members}")
        torch.set_num_threads(self.n_threads)
        # member 0 uses random_state itself, so a one-member model is the single CNN of before
        torch.set_flush_denormal(True)    # see predict_proba: the late epochs run in the slow path
        try:
            self.members_ = [self._fit_one(X, y, self.random_state + 1000 * m) for m in range(int(self.n_members))]
        finally:
            torch.set_flush_denormal(False)
        self.classes_ = np.arange(len(HAND_SHAPES))
        return self

    def _fit_one(self, X: np.ndarray, y: np.ndarray, seed: int) -> HandShapeNet:
        gen = torch.Generator().manual_seed(seed)
        torch.manual_seed(seed)
        net = HandShapeNet()
        opt = torch.optim.Adam(net.parameters(), lr=self.learning_rate, weight_decay=self.weight_decay)
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(1, self.epochs))
        xt = torch.from_numpy(X[:, None])
        yt = torch.from_numpy(y)
        loss_fn = nn.CrossEntropyLoss(label_smoothing=self.label_smoothing)
        net.train()
        for _ in range(self.epochs):
            perm = torch.randperm(len(xt), generator=gen)
            for start in range(0, len(xt), self.batch_size):
                idx = perm[start:start + self.batch_size]
                xb = xt[idx]
                if self.augment:
                    xb = _augment(xb, gen, self.rotate_deg, self.scale_jitter, self.shift_px, self.gain_jitter)
                opt.zero_grad()
                loss = loss_fn(net(xb), yt[idx])
                loss.backward()
                opt.step()
            sched.step()
        net.eval()
        return net

    def predict_proba(self, X, batch_size: int = 512) -> np.ndarray:
        """O8 softmax scores (N, 7)."""
        if not hasattr(self, "members_"):
            raise NotFittedError("the CNN is not trained; call fit() or load()")
        X = check_crops(X)
        out = []
        # Denormal floats (tiny weights and activations after long training) change no O8
        # score but run in the CPU's slow path: measured 0.26 -> 0.02 ms/image when flushed.
        torch.set_flush_denormal(True)
        try:
            with torch.inference_mode():
                for start in range(0, len(X), batch_size):
                    xb = torch.from_numpy(X[start:start + batch_size, None])
                    views = [xb] + [_warp(xb, float(angle), float(scale)) for angle, scale in self.test_views]
                    scores = sum(torch.softmax(net(v), dim=1) for net in self.members_ for v in views)
                    out.append((scores / (len(self.members_) * len(views))).numpy())
        finally:
            torch.set_flush_denormal(False)   # the process default; other code keeps IEEE maths
        return np.concatenate(out) if out else np.zeros((0, len(HAND_SHAPES)), np.float32)

    def predict(self, X) -> np.ndarray:
        return self.predict_proba(X).argmax(axis=1)

    # -- persistence (gestures.persistence, kind "hand-cnn") ---------------------------------
    def to_file(self) -> tuple[dict, dict]:
        """(meta, weights) of the trained CNN: settings, class names, one state dict a member."""
        if not hasattr(self, "members_"):
            raise NotFittedError("the CNN is not trained; nothing to save")
        settings = {k: getattr(self, k) for k in _SETTINGS}
        settings["test_views"] = [[float(a), float(b)] for a, b in self.test_views]
        meta = {"classes": list(HAND_SHAPES), "settings": settings, "n_members": len(self.members_)}
        return meta, {f"member{m}": net.state_dict() for m, net in enumerate(self.members_)}

    @classmethod
    def from_file(cls, meta: dict, weights: dict, path="CNN") -> "CNNClassifier":
        """The CNN of :meth:`to_file`'s (meta, weights); inconsistent content raises."""
        if not isinstance(meta.get("classes"), list) or meta["classes"] != list(HAND_SHAPES):
            raise HandModelFileError(f"{path}: trained for classes {meta.get('classes')}, not {list(HAND_SHAPES)}")
        _check_settings(meta, path)
        try:
            kwargs = {k: v for k, v in meta["settings"].items() if k in _SETTINGS}
            kwargs["test_views"] = tuple(tuple(float(x) for x in v) for v in kwargs.get("test_views", TEST_VIEWS))
            model = cls(**kwargs)
            views_ok = all(len(v) == 2 and np.isfinite(v).all() and v[1] > 0 for v in model.test_views)
            states = [weights[f"member{m}"] for m in range(int(meta["n_members"]))]
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise HandModelFileError(f"{path}: unreadable CNN settings or weights: {exc}") from None
        if not views_ok:
            raise HandModelFileError(f"{path}: test_views must be (degrees, scale > 0) pairs, got {model.test_views}")
        if not states:
            raise HandModelFileError(f"{path}: holds no network weights")
        model._restore(states, path)
        return model

    def _restore(self, states: list, path) -> None:
        members = []
        for state in states:
            net = HandShapeNet()
            try:
                net.load_state_dict(state)
            except (RuntimeError, KeyError, TypeError, AttributeError) as exc:
                raise HandModelFileError(f"{path}: weights do not fit the network: {exc}") from None
            net.eval()
            members.append(net)
        self.members_ = members
        self.n_members = len(members)
        self.classes_ = np.arange(len(HAND_SHAPES))

    def save(self, path: str | os.PathLike) -> None:
        """Write the trained CNN to one model file (kind ``hand-cnn``)."""
        meta, weights = self.to_file()
        save_model(path, ModelFile(CNN_KIND, CNN_VERSION, meta, {}, weights))

    @classmethod
    def load(cls, path: str | os.PathLike) -> "CNNClassifier":
        f = load_model(path, CNN_KIND, (CNN_VERSION,), HandModelFileError, what="hand-shape CNN")
        return cls.from_file(f.meta, f.weights, path)


def _check_settings(meta: dict, path) -> None:
    """Type and range of every training setting a CNN file names (test_views are checked after)."""
    E = HandModelFileError
    settings = meta.get("settings")
    if not isinstance(settings, dict):
        raise E(f"{path}: unreadable CNN settings: settings must be a JSON object")
    try:
        schema.integer(meta.get("n_members"), "n_members", E, 1, 100)
        for key in ("epochs", "batch_size"):
            if key in settings:
                schema.integer(settings[key], f"settings.{key}", E, 1, 10_000_000)
        if "n_members" in settings:
            schema.integer(settings["n_members"], "settings.n_members", E, 1, 100)
        if "random_state" in settings:
            schema.integer(settings["random_state"], "settings.random_state", E)
        if "augment" in settings:
            schema.boolean(settings["augment"], "settings.augment", E)
        for key in ("learning_rate", "weight_decay", "rotate_deg", "scale_jitter", "shift_px", "gain_jitter",
                    "label_smoothing"):
            if key in settings:
                schema.real(settings[key], f"settings.{key}", E, 0.0)
    except HandModelFileError as exc:
        raise HandModelFileError(f"{path}: unreadable CNN settings: {exc}") from None


_SETTINGS = ("epochs", "batch_size", "learning_rate", "weight_decay", "augment", "random_state", "n_members",
             "rotate_deg", "scale_jitter", "shift_px", "gain_jitter", "label_smoothing", "test_views")


def _warp(xb: torch.Tensor, angle_deg: float, scale: float) -> torch.Tensor:
    """The crops turned by ``angle_deg`` and magnified by ``scale`` about their centre.

    The bilinear resampling of ``grid_sample`` (zeros outside, ``align_corners=False``) as
    four precomputed taps per output pixel: a gather instead of a grid search per image."""
    idx, w = _warp_taps(float(angle_deg), float(scale), xb.shape[-1])
    flat = torch.nn.functional.pad(xb.reshape(len(xb), -1), (0, 1))     # the last entry: zero
    return (flat[:, idx] * w).sum(-1).reshape(xb.shape)


@functools.lru_cache(maxsize=32)
def _warp_taps(angle_deg: float, scale: float, size: int) -> tuple[torch.Tensor, torch.Tensor]:
    a = np.radians(angle_deg)
    c, s = np.cos(a) / scale, np.sin(a) / scale
    theta = torch.tensor([[[c, -s, 0.0], [s, c, 0.0]]], dtype=torch.float64)
    grid = torch.nn.functional.affine_grid(theta, [1, 1, size, size], align_corners=False)[0].numpy()
    x = ((grid[..., 0] + 1.0) * size - 1.0) / 2.0         # input column of each output pixel
    y = ((grid[..., 1] + 1.0) * size - 1.0) / 2.0
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    idx, w = [], []
    for dy in (0, 1):
        for dx in (0, 1):
            xi, yi = x0 + dx, y0 + dy
            wt = (1.0 - np.abs(x - xi)) * (1.0 - np.abs(y - yi))
            inside = (xi >= 0) & (xi < size) & (yi >= 0) & (yi < size)
            idx.append(np.where(inside, yi * size + xi, size * size).ravel())
            w.append(np.where(inside, wt, 0.0).ravel())
    return (torch.from_numpy(np.stack(idx, -1)), torch.from_numpy(np.stack(w, -1).astype(np.float32)))


def _augment(xb: torch.Tensor, gen: torch.Generator, rotate_deg: float = 10.0, scale_jitter: float = 0.12,
             shift_px: float = 2.0, gain_jitter: float = 0.15) -> torch.Tensor:
    """What calibration leaves uncorrected: small turns (±``rotate_deg``), sizes
    (±``scale_jitter``), shifts (±``shift_px`` pixels) and brightness gains (±``gain_jitter``),
    drawn uniformly per image."""
    n = len(xb)
    u = lambda: 2 * torch.rand(n, generator=gen) - 1  # noqa: E731 - uniform in [-1, 1]
    angle = u() * np.radians(rotate_deg)
    scale = 1.0 + scale_jitter * u()
    half = CROP_SIZE / 2.0
    shift = u() * (shift_px / half), u() * (shift_px / half)
    cos, sin = torch.cos(angle) / scale, torch.sin(angle) / scale
    theta = torch.stack([torch.stack([cos, -sin, shift[0]], 1), torch.stack([sin, cos, shift[1]], 1)], 1)
    grid = torch.nn.functional.affine_grid(theta, list(xb.shape), align_corners=False)
    xb = torch.nn.functional.grid_sample(xb, grid, align_corners=False, padding_mode="zeros")
    gain = 1.0 + gain_jitter * u().view(n, 1, 1, 1)
    return (xb * gain).clamp(0.0, 1.0)
