"""Why a failed tree failed: follow it down to the failing leaf and read that leaf's feedback.

BT.CPP resets a finished child to IDLE, so statuses alone cannot say which leaf failed; the
controls here remember the child they ticked last (``current_child``) and the decorators pass
through to their child.  Fallbacks (all of whose children failed) are followed to their last
child that is not a last-resort :class:`~behaviours.bt.decorators.ForceFailure` (a "let it
settle" wait, a "put it back"); such a last resort noted why it had to run (``cause``).
py_trees' own composites (``current_child``) are followed the same way.
"""

from __future__ import annotations

import py_trees
from py_trees.common import Status

__all__ = ["failure_reason", "is_fallback"]


def is_fallback(node: py_trees.behaviour.Behaviour) -> bool:
    """A node that tries its children until one succeeds (BT.CPP's Fallbacks, py_trees' Selector)."""
    from .controls import Fallback, ReactiveFallback

    return isinstance(node, (Fallback, ReactiveFallback, py_trees.composites.Selector))


def failure_reason(node: py_trees.behaviour.Behaviour) -> str:
    """Why ``node`` failed: the failing leaf's name and feedback (``""`` if it did not fail)."""
    from .decorators import ForceFailure

    if node.status != Status.FAILURE:
        return ""
    while node.children:
        if isinstance(node, py_trees.decorators.Decorator):
            inner = node.decorated
        elif is_fallback(node):
            last = node.children[-1]
            if isinstance(last, ForceFailure) and last.cause:
                return last.cause  # what failed before the fallback's last resort ran
            real = [c for c in node.children if not isinstance(c, ForceFailure)]
            inner = real[-1] if real else node.current_child
        else:
            inner = node.current_child
        if inner is None:
            break
        node = inner
    return f"{node.name}: {node.feedback_message}" if node.feedback_message else node.name
