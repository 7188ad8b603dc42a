"""Errors of the robot side.

Every failure a user can cause (bad input, an unreachable target, a program that breaks the
therblig grammar) raises a subclass of :class:`common.errors.TherbligError` (the one root,
re-exported here); the command line turns it into a one-line message and a non-zero exit
code.  ``planners``, ``behaviours`` and ``scenes`` reuse these classes.
"""

from common.errors import TherbligError

__all__ = ["TherbligError", "ConfigurationError", "UnreachableError", "MotionError", "PerceptionError"]


class ConfigurationError(TherbligError, ValueError):
    """A parameter, option or file has a value the library cannot use."""


class UnreachableError(TherbligError):
    """A pose lies outside the robot's workspace or no inverse-kinematics solution exists."""


class MotionError(TherbligError):
    """A trajectory could not be generated or would violate the robot's limits."""


class PerceptionError(TherbligError):
    """An object could not be found in a camera image."""
