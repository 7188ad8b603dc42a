"""The two baselines of §5.2 on the same calibrated data: Eigenface and Fourier descriptors.

* :class:`EigenfaceClassifier` — PCA of the 28 x 28 grey crops keeping 3 x 3 = 9 eigen-images
  (the paper's choice), then the nearest training image in that space.
* :class:`FourierDescriptorClassifier` — the hand's outer contour as the centroid-distance
  signature r(φ) sampled at ``n_angles`` angles, the magnitudes of its Fourier coefficients
  1..``n_coefficients`` divided by the mean radius (invariant to translation, scale, rotation
  and starting point), then the nearest training contour.
"""

from __future__ import annotations

import numpy as np
from sklearn.decomposition import PCA
from sklearn.neighbors import KNeighborsClassifier

from gestures.errors import ImageFormatError


class EigenfaceClassifier:
    def __init__(self, n_components: int = 9, n_neighbors: int = 1):
        self.n_components = n_components
        self.n_neighbors = n_neighbors

    def fit(self, X, y) -> "EigenfaceClassifier":
        X = _flat(X)
        self.pca_ = PCA(n_components=self.n_components, random_state=0).fit(X)
        self.knn_ = KNeighborsClassifier(n_neighbors=self.n_neighbors).fit(self.pca_.transform(X), y)
        return self

    def predict(self, X) -> np.ndarray:
        return self.knn_.predict(self.pca_.transform(_flat(X)))


def contour_signature(mask: np.ndarray, n_angles: int = 64) -> np.ndarray:
    """Largest centroid distance of the silhouette's boundary in each of ``n_angles`` sectors."""
    mask = np.asarray(mask, dtype=bool)
    if mask.ndim != 2 or mask.sum() < 3:
        raise ImageFormatError("a contour needs a 2-D mask with a silhouette in it")
    inner = mask.copy()
    inner[1:-1, 1:-1] = mask[1:-1, 1:-1] & mask[:-2, 1:-1] & mask[2:, 1:-1] & mask[1:-1, :-2] & mask[1:-1, 2:]
    edge = mask & ~inner
    v, u = np.nonzero(mask)
    cy, cx = v.mean(), u.mean()
    ev, eu = np.nonzero(edge)
    ang = np.arctan2(ev - cy, eu - cx)
    rad = np.hypot(ev - cy, eu - cx)
    bins = ((ang + np.pi) / (2 * np.pi) * n_angles).astype(int) % n_angles
    sig = np.zeros(n_angles)
    np.maximum.at(sig, bins, rad)
    # sectors the boundary skipped take the mean of their neighbours
    empty = sig == 0
    if empty.any() and (~empty).any():
        idx = np.arange(n_angles)
        sig[empty] = np.interp(idx[empty], idx[~empty], sig[~empty], period=n_angles)
    return sig


def fourier_descriptors(mask: np.ndarray, n_coefficients: int = 16, n_angles: int = 64) -> np.ndarray:
    sig = contour_signature(mask, n_angles)
    spec = np.abs(np.fft.rfft(sig))
    return spec[1:n_coefficients + 1] / max(spec[0], 1e-9)


class FourierDescriptorClassifier:
    def __init__(self, n_coefficients: int = 16, n_angles: int = 64, n_neighbors: int = 1):
        self.n_coefficients = n_coefficients
        self.n_angles = n_angles
        self.n_neighbors = n_neighbors

    def _features(self, masks) -> np.ndarray:
        return np.stack([fourier_descriptors(m, self.n_coefficients, self.n_angles) for m in masks])

    def fit(self, masks, y) -> "FourierDescriptorClassifier":
        F = self._features(masks)
        self.scale_ = F.std(axis=0) + 1e-9
        self.knn_ = KNeighborsClassifier(n_neighbors=self.n_neighbors).fit(F / self.scale_, y)
        return self

    def predict(self, masks) -> np.ndarray:
        return self.knn_.predict(self._features(masks) / self.scale_)


def _flat(X) -> np.ndarray:
    X = np.asarray(X, dtype=np.float32)
    if X.ndim != 3:
        raise ImageFormatError(f"expected a stack of crops (N, H, W), got shape {X.shape}")
    return X.reshape(len(X), -1)
