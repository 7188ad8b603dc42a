"""Test a program file against fakes: load the XML (as saved by therblig or edited in Groot2),
bind it to a :class:`~therblig.testing.fakes.FakeWorld`, tick it, assert.

The program is loaded by the same public import the command line uses
(:func:`planners.xml_io.from_xml`), so a file that passes here loads the same way on the robot.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import py_trees
from py_trees.common import Status

from behaviours.bt.recorder import RunLog, RunRecorder, read_log
from planners.compile import bind
from planners.xml_io import from_xml

from .assertions import TickCounter, count_ticks
from .fakes import TICK, FakeWorld
from .ticking import describe

__all__ = ["load_program", "bind_to_fakes", "ProgramRun", "run_program"]


def load_program(source: str | os.PathLike) -> py_trees.behaviour.Behaviour:
    """The tree of an XML program: a file path or the XML text itself."""
    return from_xml(source if isinstance(source, str) and source.lstrip().startswith("<") else Path(source))


def bind_to_fakes(program: py_trees.behaviour.Behaviour | str | os.PathLike, world: FakeWorld
                  ) -> py_trees.trees.BehaviourTree:
    """A ready tree: the program's behaviours get the fake arm and the fake skills (and a clean
    world state on the blackboard, as on the robot)."""
    root = program if isinstance(program, py_trees.behaviour.Behaviour) else load_program(program)
    return bind(root, world.arm, skill_factory=world.factory())


@dataclass
class ProgramRun:
    """What :func:`run_program` saw: the tree, its final status, the ticks it took, a
    :class:`~therblig.testing.assertions.TickCounter` and the run log (when one was written)."""

    tree: py_trees.trees.BehaviourTree
    status: Status
    ticks: int
    counter: TickCounter
    log_path: Path | None = None
    _log: RunLog | None = field(default=None, repr=False)

    @property
    def log(self) -> RunLog:
        if self.log_path is None:
            raise AssertionError("this run wrote no run log; pass log=PATH to run_program")
        if self._log is None:
            self._log = read_log(self.log_path)
        return self._log

    def describe(self) -> str:
        return describe(self.tree)


def run_program(program: py_trees.behaviour.Behaviour | str | os.PathLike, world: FakeWorld, *,
                max_ticks: int = 2000, log: str | os.PathLike | None = None) -> ProgramRun:
    """Bind ``program`` to ``world``'s fakes and tick it (``world.advance()`` between ticks) until
    it succeeds or fails; with ``log=PATH`` the run is recorded in the run-log format.

    Raises :class:`AssertionError` with the tree drawn when it is still running after ``max_ticks``.
    """
    tree = bind_to_fakes(program, world)
    counter = count_ticks(tree)
    recorder = None
    if log is not None:
        recorder = RunRecorder(log, clock=_FakeClock(world)).attach(tree)
    try:
        for n in range(1, max_ticks + 1):
            tree.tick()
            world.advance(TICK)
            if tree.root.status in (Status.SUCCESS, Status.FAILURE):
                return ProgramRun(tree, tree.root.status, n, counter, Path(log) if log is not None else None)
    finally:
        if recorder is not None:
            recorder.close()
    raise AssertionError(f"{tree.root.name!r} is still running after {max_ticks} ticks:\n{describe(tree)}")


class _FakeClock:
    def __init__(self, world: FakeWorld) -> None:
        self.world = world

    def now(self) -> float:
        return self.world.clock
