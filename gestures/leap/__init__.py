"""Leap-Motion-like hand postures and gestures (seed 002).

* :mod:`~gestures.leap.simulator`: a simulated hand tracker (palm pose, 21 joints) with fixed
  difficulty settings; postures (digits, ASL letters, simple postures) and dynamic gestures;
* :mod:`~gestures.leap.features`: hand-frame posture features and palm trajectories;
* :mod:`~gestures.leap.posture`: multiclass SVM, k-NN and ANBC over windows of samples;
* :mod:`~gestures.leap.ndtw`: N-dimensional DTW 1-NN with GRT's null rejection;
  the discrete HMM it is compared with is :class:`gestures.discrete_hmm.DiscreteHMMRecogniser`.
"""

from gestures.leap.ndtw import NDDTWRecogniser
from gestures.leap.posture import ANBCRecogniser, KNNPostureRecogniser, SVMPostureRecogniser

__all__ = ["ANBCRecogniser", "KNNPostureRecogniser", "NDDTWRecogniser", "SVMPostureRecogniser"]
