"""Hand-shape recognition from top-camera colour images (seed 004, §3).

Pipeline: :mod:`.skin` (YCbCr threshold baseline, GMM skin model) -> :mod:`.calibration`
(centre and principal axis from image moments, rotation to the neutral pose, 28 x 28 grey
crop) -> :mod:`.cnn` (the CNN of §3.2.1) -> :mod:`.postprocess` (transitive frames, §3.2.2).
:mod:`.baselines` holds Eigenface and Fourier-descriptor classifiers, :mod:`.objects` finds
coloured cubes in the same images, :mod:`.demo_file` reads and writes demonstration files.
"""

from gestures.hand_images.classes import HAND_SHAPES, UNDETERMINED

__all__ = ["HAND_SHAPES", "UNDETERMINED"]
