"""HALS hand-gesture recognition of seed 000: automatically trained discrete-HMM gesture
libraries, the confidence index, and their online reinforcement-learning update.

Pipeline (one module a stage)::

    segmentation     eq. (6) energy, thresholds from a rest recording, maximum length
    dtw_fit          DTW fitting, removal of dissimilar repetitions (M < N)
    feature_selection relevance and similarity
    discretisation   X-means (Calinski-Harabasz) with hysteresis
    encoding         eq. (7) tags
    hmm              banded 5-state discrete HMMs (hmmlearn), forward log-likelihood
    library          the estimator: fit / predict / predict_proba / score_samples / score
    confidence       eq. (9) CI and its groups
    online_update    eq. (10)-(11)
    sarsa            eq. (12) choice of p (and the none / fixed-p policies)
    dynamic          recognise -> confirm / correct, bad results
    streaming        samples one at a time -> gestures.base.GestureEvent
    persistence      save / load through gestures.persistence
"""

from gestures.hals.confidence import ci_group, confidence_index
from gestures.hals.dynamic import OnlineRecogniser, Outcome
from gestures.hals.library import GestureLibrary, Recognition
from gestures.hals.persistence import load_library, save_library
from gestures.hals.sarsa import FixedWeight, NoUpdate, SarsaWeight
from gestures.hals.segmentation import EnergySegmenter
from gestures.hals.streaming import StreamingRecogniser

__all__ = ["ci_group", "confidence_index", "OnlineRecogniser", "Outcome", "GestureLibrary",
           "Recognition", "load_library", "save_library", "FixedWeight", "NoUpdate",
           "SarsaWeight", "EnergySegmenter", "StreamingRecogniser"]
