"""BehaviorTree.CPP's control nodes, as the compiler and the tests name them, and ``failure_reason``.

The node registry's control vocabulary is BT.CPP 4's standard nodes (:mod:`behaviours.bt`,
registered by :func:`behaviours.registry.register_bt_standard`): ``Sequence``, ``Fallback``,
``ReactiveSequence``, ``ReactiveFallback``, ``Inverter``, ``RetryUntilSuccessful``,
``ForceFailure`` and the rest run with BT.CPP 4.10's semantics.  This module keeps the names
the compiler imports:

* :class:`RetryUntilSuccessful` — says in its feedback which attempt failed and why
  (``failures``, ``last_failure``);
* :class:`ForceFailure` — as a Fallback's last resort, remembers why the sibling before it
  failed (``cause``);
* :func:`failure_reason` — why a failed tree failed: its failing leaf and that leaf's feedback.

py_trees' spellings (``Selector``, ``Retry num_failures``, ``memory=``) are not BT.CPP's and
are refused by name (:data:`behaviours.bt.catalogue.REFUSED`).
"""

from __future__ import annotations

from .bt.controls import Fallback, ReactiveFallback, ReactiveSequence, Sequence
from .bt.decorators import ForceFailure, Inverter, RetryUntilSuccessful
from .bt.reasons import failure_reason

__all__ = ["RetryUntilSuccessful", "ReactiveSequence", "ReactiveFallback", "ForceFailure", "Sequence", "Fallback",
           "Inverter", "failure_reason"]
