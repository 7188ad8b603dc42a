"""Errors of the gestures side (recognisers, sensor front ends, their saved files).

``gestures`` imports nothing of the robot side, so it cannot reuse ``skills.errors``; the
command line treats :class:`GestureError` like the robot side's errors: one line, exit 2.
"""


class GestureError(ValueError):
    """Base class of the errors a user can cause and fix on the gestures side."""


class ImageFormatError(GestureError):
    """An image has the wrong shape, channel count or dtype."""


class NoHandError(GestureError):
    """No skin blob large enough to be a hand was found in an image."""


class AmbiguousHandError(GestureError):
    """Two or more skin blobs of hand size were found; which one is the hand is unknown."""


class NotFittedError(GestureError):
    """A model was used before it was trained or loaded."""


class ModelFileError(GestureError):
    """A saved model or demonstration file is missing, truncated, corrupt or of another version."""
