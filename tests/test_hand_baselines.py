"""Baselines of §5.2: Eigenface (PCA + nearest neighbour) and Fourier descriptors of the contour."""

import numpy as np
import pytest
from scipy import ndimage

from gestures.errors import ImageFormatError
from gestures.hand_images.baselines import EigenfaceClassifier, FourierDescriptorClassifier, fourier_descriptors


def star(points, size=56):
    v, u = np.mgrid[0:size, 0:size] - (size - 1) / 2
    r, a = np.hypot(u, v), np.arctan2(v, u)
    return r < 14 + 6 * np.cos(points * a)


def test_fourier_descriptors_do_not_change_with_rotation_but_with_shape():
    f0 = fourier_descriptors(star(3))
    f1 = fourier_descriptors(ndimage.rotate(star(3).astype(float), 40, reshape=False) > 0.5)
    f5 = fourier_descriptors(star(5))
    assert np.abs(f0 - f1).sum() < 0.3 * np.abs(f0 - f5).sum()


def test_both_baselines_tell_simple_shapes_apart():
    masks = [ndimage.rotate(star(k).astype(float), a, reshape=False) > 0.5 for k in (2, 3, 5) for a in (0, 20, 50)]
    y = np.repeat([0, 1, 2], 3)
    fd = FourierDescriptorClassifier().fit(masks, y)
    test = [ndimage.rotate(star(k).astype(float), 33, reshape=False) > 0.5 for k in (2, 3, 5)]
    assert list(fd.predict(test)) == [0, 1, 2]
    grey = np.stack([m[::2, ::2].astype(np.float32) for m in masks])
    eig = EigenfaceClassifier(n_components=4).fit(grey, y)
    assert list(eig.predict(grey)) == list(y)


def test_an_empty_mask_has_no_contour():
    with pytest.raises(ImageFormatError):
        fourier_descriptors(np.zeros((56, 56), bool))
