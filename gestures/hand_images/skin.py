"""Skin segmentation in YCbCr: the fixed threshold of eq. (1) and the GMM skin model (§3.1.2).

Eq. (1) did not survive the seed's conversion; we read it as the classic fixed YCbCr skin
box of Chai and Ngan (the one the paper's Fig. 5 shows): a pixel is skin when
77 <= Cb <= 127 and 133 <= Cr <= 173, whatever its luma Y.

The GMM of eq. (2) models P(x | skin) = sum_k pi_k N(x; mu_k, Sigma_k) over x = (Y, Cb, Cr),
trained by EM on pixels sampled round the hand's centre in each of 15 workspace cells.  To
decide skin versus not, we compare it with a second mixture fitted to the rest of the same
images (desk, cubes, sleeve): skin when log P(x|skin) - log P(x|background) > ``log_ratio``,
by default 2.0 ~ log(0.9 / 0.1), the Bayes decision for a hand covering a tenth of the view.
The paper thresholds the skin density alone; the likelihood ratio is the same model with a
data-driven threshold.  Both densities are tabulated on a 64^3 YCbCr grid, so a 200 x 200
image is segmented by one table look-up.

Shading: the §3.1.2 disk round the palm centre sees the back of the hand where it faces the
light; fingers, knuckles and the hand's sides are the same skin turned away from it, so
darker by the Lambertian cosine with the same chromaticity.  A pale hand in the lit room is
the worst case: its sampled palm is nearly white (Y ~ 220, channels clipping), its shaded
fingers (Y 150-210) lie outside a mixture fitted to the palm alone, and the hand falls apart.
``shading_floor`` adds each skin sample again at an intensity scaled by a factor drawn
uniformly in [shading_floor, 1] (RGB times k: the same surface under less light), so the
mixture covers the hand's own shading.  0.75 was chosen on development subjects (seed 5),
not on the benchmark's: light-on usable hands 0.54 -> 1.00 at the cost of a few more false
skin pixels in the dark room.
"""

from __future__ import annotations

import os

import numpy as np
from scipy import ndimage
from sklearn.mixture import GaussianMixture

from common import schema
from gestures.errors import HandModelFileError, ImageFormatError, NotFittedError
from gestures.persistence import ModelFile, load_model, save_model

SKIN_KIND = "skin-gmm"
SKIN_VERSION = 1
_LEVELS = 64  # look-up table resolution per channel (4 grey levels a bin)


def check_rgb(rgb: np.ndarray) -> np.ndarray:
    """The image as uint8 (H, W, 3), or an :class:`ImageFormatError` saying what is wrong."""
    arr = np.asarray(rgb)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise ImageFormatError(f"expected an RGB image of shape (H, W, 3), got shape {arr.shape}")
    if arr.dtype != np.uint8:
        raise ImageFormatError(f"expected 8-bit RGB (uint8), got dtype {arr.dtype}")
    if min(arr.shape[:2]) < 16:
        raise ImageFormatError(f"image of {arr.shape[1]} x {arr.shape[0]} pixels is too small")
    return arr


def denoise(rgb: np.ndarray, sigma: float = 1.0) -> np.ndarray:
    """Gaussian smoothing per channel before classifying pixels (sensor noise, esp. in the dark)."""
    if sigma <= 0:
        return rgb
    out = ndimage.gaussian_filter(rgb.astype(np.float32), sigma=(sigma, sigma, 0))
    return np.clip(np.round(out), 0, 255).astype(np.uint8)


def rgb_to_ycbcr(rgb: np.ndarray) -> np.ndarray:
    """ITU-R BT.601 full-range YCbCr (0..255, float32) of uint8 RGB pixels (..., 3)."""
    x = np.asarray(rgb, dtype=np.float32)
    r, g, b = x[..., 0], x[..., 1], x[..., 2]
    y = 0.299 * r + 0.587 * g + 0.114 * b
    cb = 128.0 - 0.168736 * r - 0.331264 * g + 0.5 * b
    cr = 128.0 + 0.5 * r - 0.418688 * g - 0.081312 * b
    return np.stack([y, cb, cr], axis=-1)


class ThresholdSkin:
    """The fixed YCbCr box of eq. (1) (our reading: Cb in [77, 127], Cr in [133, 173])."""

    def __init__(self, cb_range=(77.0, 127.0), cr_range=(133.0, 173.0), smoothing: float = 1.0):
        self.cb_range = cb_range
        self.cr_range = cr_range
        self.smoothing = smoothing

    def predict_mask(self, rgb: np.ndarray) -> np.ndarray:
        ycc = rgb_to_ycbcr(denoise(check_rgb(rgb), self.smoothing))
        cb, cr = ycc[..., 1], ycc[..., 2]
        return ((cb >= self.cb_range[0]) & (cb <= self.cb_range[1])
                & (cr >= self.cr_range[0]) & (cr <= self.cr_range[1]))


def cell_samples(rgb: np.ndarray, centre_uv, radius_px: float) -> np.ndarray:
    """The RGB pixels (N, 3) within ``radius_px`` of the hand centre: one cell's skin sample."""
    rgb = check_rgb(rgb)
    v, u = np.mgrid[0:rgb.shape[0], 0:rgb.shape[1]]
    inside = (u - centre_uv[0]) ** 2 + (v - centre_uv[1]) ** 2 <= radius_px ** 2
    return rgb[inside]


def session_samples(frames, palms_uv, radii_px, smoothing: float = 1.0, background_per_frame: int = 800,
                    rng: np.random.Generator | int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Skin and background pixels of a §3.1.2 sampling session (an open hand over each cell).

    Skin: the disk of ``radii_px`` round each frame's hand centre; background: up to
    ``background_per_frame`` pixels farther than six radii from it.  Pixels are smoothed as
    :meth:`GMMSkinModel.predict_mask` smooths them, so the model learns what it will classify.
    """
    rng = np.random.default_rng(rng)
    skin, background = [], []
    for rgb, palm, radius in zip(frames, palms_uv, radii_px):
        rgb = denoise(check_rgb(rgb), smoothing)
        skin.append(cell_samples(rgb, palm, radius))
        v, u = np.mgrid[0:rgb.shape[0], 0:rgb.shape[1]]
        far = (u - palm[0]) ** 2 + (v - palm[1]) ** 2 > (6 * radius) ** 2
        pix = rgb[far]
        background.append(pix[rng.choice(len(pix), min(len(pix), background_per_frame), replace=False)])
    if not skin:
        raise ImageFormatError("a sampling session needs at least one frame")
    return np.concatenate(skin), np.concatenate(background)


class GMMSkinModel:
    """Skin versus background by two Gaussian mixtures in YCbCr (scikit-learn estimator style)."""

    def __init__(self, n_components: int = 4, n_background_components: int = 8,
                 log_ratio: float = 2.0, smoothing: float = 1.0, max_samples: int = 20000,
                 shading_floor: float | None = 0.75, random_state: int = 0):
        self.smoothing = smoothing
        self.shading_floor = shading_floor
        self.n_components = n_components
        self.n_background_components = n_background_components
        self.log_ratio = log_ratio
        self.max_samples = max_samples
        self.random_state = random_state

    def fit(self, skin_rgb: np.ndarray, background_rgb: np.ndarray) -> "GMMSkinModel":
        """Learn from skin pixels (N, 3) and background pixels (M, 3), both uint8 RGB."""
        rng = np.random.default_rng(self.random_state)
        if self.shading_floor is not None and not 0.0 < self.shading_floor <= 1.0:
            raise ValueError(f"shading_floor must lie in (0, 1], got {self.shading_floor}")
        skin_rgb = self._with_shading(skin_rgb, rng)
        parts = [self._fit_mixture(name, pix, k, rng)
                 for name, pix, k in (("skin", skin_rgb, self.n_components),
                                      ("background", background_rgb, self.n_background_components))]
        self.skin_gmm_, self.background_gmm_ = parts
        self._tabulate()
        return self

    def adapted(self, skin_rgb: np.ndarray, weight: float = 0.5) -> "GMMSkinModel":
        """This model extended by one user's own skin (their 15-cell session, §3.1.2).

        The skin density becomes ``(1 - weight) * p_trained + weight * p_user``, p_user a
        mixture of ``n_components`` fitted to the user's pixels (with the same shading
        samples); the background mixture and the threshold are kept.  A new user whose skin
        lies outside the trained users' tones is then segmented like a trained one, and the
        trained tones still are.  Returns a new model; this one is unchanged.
        """
        if not hasattr(self, "skin_gmm_"):
            raise NotFittedError("the skin model is not trained; call fit() or load()")
        if not 0.0 < weight <= 1.0:
            raise ValueError(f"weight must lie in (0, 1], got {weight}")
        user = GMMSkinModel(n_components=self.n_components, n_background_components=self.n_background_components,
                            log_ratio=self.log_ratio, smoothing=self.smoothing, max_samples=self.max_samples,
                            shading_floor=self.shading_floor, random_state=self.random_state)
        user_gmm = user._fit_mixture("skin", user._with_shading(skin_rgb, np.random.default_rng(self.random_state)),
                                     self.n_components, np.random.default_rng(self.random_state))
        gmm = GaussianMixture(n_components=self.skin_gmm_.n_components + user_gmm.n_components,
                              covariance_type="full")
        gmm.weights_ = np.concatenate([(1.0 - weight) * self.skin_gmm_.weights_, weight * user_gmm.weights_])
        gmm.means_ = np.concatenate([self.skin_gmm_.means_, user_gmm.means_])
        gmm.covariances_ = np.concatenate([self.skin_gmm_.covariances_, user_gmm.covariances_])
        gmm.precisions_cholesky_ = np.concatenate([self.skin_gmm_.precisions_cholesky_,
                                                   user_gmm.precisions_cholesky_])
        user.skin_gmm_, user.background_gmm_ = gmm, self.background_gmm_
        user._tabulate()
        return user

    def _with_shading(self, skin_rgb: np.ndarray, rng) -> np.ndarray:
        """The skin pixels plus each again at 0.75-1 of its intensity (``shading_floor``)."""
        skin_rgb = np.asarray(skin_rgb).reshape(-1, 3)
        if self.shading_floor is not None and self.shading_floor < 1.0 and len(skin_rgb):
            k = rng.uniform(self.shading_floor, 1.0, (len(skin_rgb), 1))
            shaded = np.clip(np.round(skin_rgb.astype(np.float64) * k), 0, 255).astype(np.uint8)
            skin_rgb = np.concatenate([skin_rgb.astype(np.uint8), shaded])
        return skin_rgb

    def _fit_mixture(self, name: str, pix: np.ndarray, k: int, rng) -> GaussianMixture:
        pix = np.asarray(pix).reshape(-1, 3)
        if len(pix) < 10 * k:
            raise ImageFormatError(f"need at least {10 * k} {name} pixels to fit the GMM, got {len(pix)}")
        if len(pix) > self.max_samples:
            pix = pix[rng.choice(len(pix), self.max_samples, replace=False)]
        return GaussianMixture(n_components=k, covariance_type="full", reg_covar=1.0,
                               random_state=self.random_state).fit(rgb_to_ycbcr(pix.astype(np.uint8)))

    def _tabulate(self) -> None:
        step = 256 / _LEVELS
        axis = (np.arange(_LEVELS) + 0.5) * step
        grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
        ratio = self.skin_gmm_.score_samples(grid) - self.background_gmm_.score_samples(grid)
        self.log_ratio_table_ = ratio.reshape(_LEVELS, _LEVELS, _LEVELS).astype(np.float32)

    def log_likelihood_ratio(self, rgb: np.ndarray) -> np.ndarray:
        if not hasattr(self, "log_ratio_table_"):
            raise NotFittedError("the skin model is not trained; call fit() or load()")
        idx = np.clip((rgb_to_ycbcr(denoise(check_rgb(rgb), self.smoothing)) * (_LEVELS / 256.0)).astype(np.intp), 0, _LEVELS - 1)
        return self.log_ratio_table_[idx[..., 0], idx[..., 1], idx[..., 2]]

    def predict_mask(self, rgb: np.ndarray) -> np.ndarray:
        return self.log_likelihood_ratio(rgb) > self.log_ratio

    # -- persistence (gestures.persistence, kind "skin-gmm") -------------------------------
    def to_file(self) -> tuple[dict, dict]:
        """(meta, arrays) of the fitted model, for :mod:`gestures.persistence`."""
        if not hasattr(self, "skin_gmm_"):
            raise NotFittedError("the skin model is not trained; nothing to save")
        arrays = {}
        for tag, gmm in (("skin", self.skin_gmm_), ("background", self.background_gmm_)):
            arrays[f"{tag}_weights"] = gmm.weights_
            arrays[f"{tag}_means"] = gmm.means_
            arrays[f"{tag}_covariances"] = gmm.covariances_
        meta = dict(log_ratio=self.log_ratio, smoothing=self.smoothing, shading_floor=self.shading_floor,
                    n_components=self.n_components, n_background_components=self.n_background_components,
                    max_samples=self.max_samples, random_state=self.random_state)
        return meta, arrays

    @classmethod
    def from_file(cls, meta: dict, arrays: dict, path="skin model") -> "GMMSkinModel":
        """The model of :meth:`to_file`'s (meta, arrays); inconsistent content raises."""
        try:
            model = cls(n_components=int(meta["n_components"]),
                        n_background_components=int(meta["n_background_components"]),
                        log_ratio=float(meta["log_ratio"]), smoothing=float(meta.get("smoothing", 1.0)),
                        shading_floor=meta.get("shading_floor"),
                        max_samples=int(meta.get("max_samples", 20000)),
                        random_state=int(meta.get("random_state", 0)))
            parts = [arrays[f"{tag}_{k}"] for tag in ("skin", "background") for k in ("weights", "means", "covariances")]
        except (KeyError, TypeError, ValueError) as exc:
            raise HandModelFileError(f"{path}: skin model entry missing or malformed: {exc}") from None
        E = HandModelFileError
        try:
            for key in ("n_components", "n_background_components", "max_samples"):
                if key in meta:
                    schema.integer(meta[key], key, E, 1, 10_000_000)
            schema.real(meta.get("log_ratio"), "log_ratio", E)
            if "smoothing" in meta:
                schema.real(meta["smoothing"], "smoothing", E, 0.0, 100.0)
            if meta.get("shading_floor") is not None:
                schema.real(meta["shading_floor"], "shading_floor", E, 0.0, 1.0)
            for tag, (w, m, c) in zip(("skin", "background"), (parts[:3], parts[3:])):
                schema.finite_array(m, f"{tag}_means", E, (None, 3))
                schema.stochastic(w, f"{tag}_weights", E, (len(m),))
                schema.finite_array(c, f"{tag}_covariances", E, (len(m), 3, 3))
                if not np.allclose(c, np.swapaxes(c, 1, 2)):
                    raise E(f"{tag}_covariances are not symmetric")
        except HandModelFileError as exc:
            raise HandModelFileError(f"{path}: {exc}") from None
        gmms = []
        for tag, (w, m, c) in zip(("skin", "background"), (parts[:3], parts[3:])):
            if m.ndim != 2 or m.shape[1] != 3 or c.shape != (len(m), 3, 3) or w.shape != (len(m),):
                raise HandModelFileError(f"{path}: {tag} mixture arrays have inconsistent shapes")
            gmm = GaussianMixture(n_components=len(m), covariance_type="full")
            gmm.weights_, gmm.means_, gmm.covariances_ = w, m, c
            try:
                gmm.precisions_cholesky_ = np.linalg.cholesky(np.linalg.inv(c))
            except np.linalg.LinAlgError as exc:
                raise HandModelFileError(f"{path}: {tag} covariances are not positive definite") from exc
            gmms.append(gmm)
        model.skin_gmm_, model.background_gmm_ = gmms
        model._tabulate()
        return model

    def save(self, path: str | os.PathLike) -> None:
        """Write the fitted model to one model file (kind ``skin-gmm``)."""
        meta, arrays = self.to_file()
        save_model(path, ModelFile(SKIN_KIND, SKIN_VERSION, meta, arrays))

    @classmethod
    def load(cls, path: str | os.PathLike) -> "GMMSkinModel":
        f = load_model(path, SKIN_KIND, (SKIN_VERSION,), HandModelFileError, what="skin model")
        return cls.from_file(f.meta, f.arrays, path)
