"""therblig's testing kit: fake robots with scripted outcomes, deterministic ticking, assertions
on trees and runs, program files tested against fakes, and simulated scenes that close cleanly.

Its fixtures come with the ``therblig`` pytest plugin (:mod:`therblig.testing.plugin`); the
tutorial is ``docs/testing.md``.  Everything here imports without PyBullet; the scenes load it
when they are made.  Names are imported on first use: pytest imports the plugin (and so this
package) at every start, and a project that does not use the kit should not pay for it.
"""

from __future__ import annotations

import importlib
from typing import Any

_WHERE = {
    "ManualClock": "behaviours.bt.clock",
    "Scripted": ".leaves",
    "FakeRig": ".endoscope",
    "FakeToolRig": ".laparoscopy",
    "FakeMobileBase": ".mobile",
    "sample_stream": ".streams",
    **{name: ".fakes" for name in ("FakeWorld", "FakeArm", "FakeGripper", "FakeCamera",
                                   "fake_limits", "SLIP", "TABLE_Z", "TICK")},
    **{name: ".ticking" for name in ("tick_once", "tick_n", "tick_until", "describe")},
    **{name: ".assertions" for name in ("find_node", "assert_status", "TickCounter", "count_ticks", "assert_ran",
                                        "assert_not_ran", "blackboard_value", "assert_blackboard", "failure_reason",
                                        "assert_failure_reason", "run_events", "assert_events_in_order", "ANY")},
    **{name: ".programs" for name in ("load_program", "bind_to_fakes", "run_program", "ProgramRun")},
    **{name: ".scenes" for name in ("cube_world", "teleop_arena", "surgical_scene", "tick_in_simulation")},
}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module 'therblig.testing' has no attribute {name!r}")
    value = getattr(importlib.import_module(where, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))
