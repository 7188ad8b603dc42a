"""Errors of programs: therblig text, therblig sequences, behaviour trees and their XML files.

:class:`ProgramError` lives here, in the lowest package that knows what a program is, so that
the node registry (:mod:`behaviours.registry`), the compiler and the XML import/export
(:mod:`planners`) raise one class; ``planners.therbligs`` re-exports it.
"""

from common.errors import TherbligError

__all__ = ["ProgramError", "NodeTypeError"]


class ProgramError(TherbligError, ValueError):
    """A program (therblig text or sequence, behaviour tree, XML file) that cannot be run as written."""


class NodeTypeError(ProgramError):
    """A node type that is not registered, is registered twice, or is given ports it does not have."""
