"""Errors of the gestures side.

Every failure a user can cause with bad sensor data, a bad option or a damaged model file
raises a subclass of :class:`GestureError`; the command line prints it as one line.
"""


class GestureError(ValueError):
    """Base class of the errors a user of a recogniser can cause and fix."""


class UnknownCommandError(GestureError):
    """A command or gesture name (or index) that the recogniser does not know."""


class StreamError(GestureError):
    """A sensor stream that cannot be recognised as it is (bad values, clock or rate)."""


class NonFiniteSampleError(StreamError):
    """A sample holds NaN or infinity; it is rejected and the recogniser state is unchanged."""


class TimestampError(StreamError):
    """A timestamp does not increase; the sample is rejected."""


class SampleRateError(StreamError):
    """The stream runs at a different rate than the recogniser was trained for."""


class NotFittedError(GestureError):
    """A recogniser was used before ``fit`` (or ``load``)."""


class ModelFileError(GestureError):
    """A saved model is missing, damaged, of another format version, or does not match."""
