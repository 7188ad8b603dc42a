"""therblig's testing kit: fake robots with scripted outcomes, deterministic ticking, assertions
on trees and runs, program files tested against fakes, and simulated scenes that close cleanly.

Its fixtures come with the ``therblig`` pytest plugin (:mod:`therblig.testing.plugin`); the
tutorial is ``docs/testing.md``.  Everything here imports without PyBullet; the scenes load it
when they are made.
"""

from behaviours.bt.clock import ManualClock

from .assertions import (ANY, TickCounter, assert_blackboard, assert_events_in_order, assert_failure_reason,
                         assert_not_ran, assert_ran, assert_status, blackboard_value, count_ticks, failure_reason,
                         find_node, run_events)
from .fakes import (SLIP, TABLE_Z, TICK, FakeArm, FakeCamera, FakeGripper, FakeMobileBase, FakeWorld,
                    sample_stream)
from .programs import ProgramRun, bind_to_fakes, load_program, run_program
from .scenes import cube_world, surgical_scene, teleop_arena, tick_in_simulation
from .leaves import Scripted
from .ticking import describe, tick_n, tick_once, tick_until

__all__ = [
    "ManualClock", "Scripted", "FakeWorld", "FakeArm", "FakeGripper", "FakeCamera", "FakeMobileBase", "sample_stream",
    "SLIP", "TABLE_Z", "TICK", "tick_once", "tick_n", "tick_until", "describe", "find_node", "assert_status",
    "TickCounter", "count_ticks", "assert_ran", "assert_not_ran", "blackboard_value", "assert_blackboard",
    "failure_reason", "assert_failure_reason", "run_events", "assert_events_in_order", "ANY",
    "load_program", "bind_to_fakes", "run_program", "ProgramRun", "cube_world", "teleop_arena",
    "surgical_scene", "tick_in_simulation",
]
