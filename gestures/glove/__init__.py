"""Simulated data glove: hand kinematic model, surgeon simulator and the features of eq. (4)."""

from gestures.glove.features import FEATURE_KINDS, FEATURE_NAMES, N_FEATURES, RELEVANCE, glove_features
from gestures.glove.hand_model import HandMorphology, joint_frames

__all__ = ["FEATURE_KINDS", "FEATURE_NAMES", "N_FEATURES", "RELEVANCE", "glove_features",
           "HandMorphology", "joint_frames"]
