"""The one root of the errors a user can cause and fix.

Every package raises subclasses of :class:`TherbligError` for bad input, unusable files and
impossible requests (``skills.errors`` for the robot side, ``gestures.errors`` for the gesture
side).  The command line turns any of them into one line ``therblig: error: …`` and exit code
2; anything else is a bug.  A caller that wants every user-fixable failure catches this class.
"""


class TherbligError(Exception):
    """Base class of the errors a user can cause and fix, on every side of therblig."""


class FileFormatError(TherbligError, ValueError):
    """A file therblig reads is missing, a folder, truncated, corrupt, of another format or
    version, or holds values it cannot use.  Each kind of file has its own subclass."""
