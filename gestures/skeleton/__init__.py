"""Skeleton gestures with Laban features and banded discrete HMMs (seed 003).

* :mod:`~gestures.skeleton.simulator`: a simulated 19-joint tracker at 30 Hz and the eight
  teleoperation commands of §IV, with fixed difficulty settings;
* :mod:`~gestures.skeleton.features`: view-invariant normalisation eq. (1)-(4) and Laban
  body/space/shape features eq. (5)-(8);
* :mod:`~gestures.skeleton.recogniser`: :class:`LabanHMMRecogniser` (Algorithm 1, 12 K-means
  symbols, one left-right banded HMM per command);
* :mod:`~gestures.skeleton.streaming`: :class:`StillnessSpotter`, online start/end detection by
  still frames.
"""

from gestures.skeleton.recogniser import LabanHMMRecogniser

__all__ = ["LabanHMMRecogniser"]
