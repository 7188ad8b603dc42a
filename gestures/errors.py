"""Errors of the gestures side.

Every failure a user can cause raises a subclass of :class:`GestureError` (itself a
``ValueError`` and a :class:`common.errors.TherbligError`, the one root), so the command line
prints one line and exits with code 2.  Whatever raised, a library or recogniser is left
exactly as it was before the call.
"""

from common.errors import TherbligError


class GestureError(TherbligError, ValueError):
    """Base class of the errors a user can cause and fix on the gestures side."""


class InvalidSampleError(GestureError):
    """A sample holds NaN or an infinite value, or a sequence is not a 2-D numeric array."""


class FeatureCountError(GestureError):
    """A sample has a different number of features than the library was trained on."""


class SegmentTooShortError(GestureError):
    """A segment has too few samples to be encoded and scored."""


class FeatureSetMismatchError(GestureError):
    """A library was trained on another feature set than the one it is used with."""


class UnknownGestureError(GestureError):
    """A gesture name the library does not know (e.g. when relabelling a record)."""


class TrainingDataError(GestureError):
    """Training data unusable: no sequences, mismatched labels, too few repetitions."""


class AlphabetTooLargeError(TrainingDataError):
    """A discrete recogniser's symbol alphabet (e.g. the glove library's eq. (7) tags, the
    product of the clusters of every selected feature) would exceed its cap; the message names
    the size and the parameters that shrink it."""


# -- hand images (gestures/hand_images) -----------------------------------------------------
class ImageFormatError(GestureError):
    """An image has the wrong shape, channel count or dtype."""


class NoHandError(GestureError):
    """No skin blob large enough to be a hand was found in an image."""


class AmbiguousHandError(GestureError):
    """Two or more skin blobs of hand size were found; which one is the hand is unknown."""


# -- continuous IMU recognition (gestures.imu) ---------------------------------------------


class UnknownCommandError(GestureError):
    """A command name or index that the recogniser does not know."""


class StreamError(GestureError):
    """A sensor stream that cannot be recognised as it is (bad values, clock or rate)."""


class NonFiniteSampleError(StreamError):
    """A sample holds NaN or infinity; it is rejected and the recogniser state is unchanged."""


class TimestampError(StreamError):
    """A timestamp does not increase; the sample is rejected."""


class SampleRateError(StreamError):
    """The stream runs at a different rate than the recogniser was trained for, or a rate or
    rate-dependent setting cannot work (a rate <= 0, a cut-off at or above Nyquist)."""


# -- shared by the recognisers -----------------------------------------------------------
class NotFittedError(GestureError):
    """A recogniser or model was used before ``fit`` (or loading a model)."""


class EmptyLibraryError(NotFittedError):
    """The library holds no trained gesture (not fitted, or fitted on nothing usable)."""


class ModelFileError(GestureError):
    """A saved model or demonstration file is missing, damaged (truncated, corrupt), of
    another format version, or does not match."""


# -- one error class per kind of model file (gestures.persistence) --------------------------
class LibraryFormatError(ModelFileError):
    """A saved glove gesture library is corrupt, truncated, of another version or not a library."""


class ImuModelFileError(ModelFileError):
    """An IMU recogniser file is missing, damaged, foreign or of another version."""


class HandModelFileError(ModelFileError):
    """A hand-image model file (skin model, CNN, the whole recogniser) is missing, damaged,
    foreign or of another version."""


class DemonstrationFileError(ModelFileError):
    """A saved demonstration (camera frames, timestamps, metadata) is missing, damaged, foreign,
    of another version, larger than the reader accepts or holds values it cannot use."""


class MissingDependencyError(GestureError):
    """An optional package a recogniser needs is not installed (the message says which extra)."""
