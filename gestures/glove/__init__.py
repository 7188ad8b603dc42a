"""Simulated data glove: hand kinematic model, surgeon simulator and the features of eq. (4)."""

from gestures.glove.features import FEATURE_KINDS, FEATURE_NAMES, N_FEATURES, RELEVANCE, glove_features
from gestures.glove.hand_model import HandMorphology, PostureFrames, joint_frames

__all__ = ["FEATURE_KINDS", "FEATURE_NAMES", "N_FEATURES", "RELEVANCE", "glove_features",
           "HandMorphology", "PostureFrames", "joint_frames"]
