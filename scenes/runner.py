"""One runner for every scenario: build the world, bind the tree, tick until done, judge, write artefacts.

A scenario (:class:`Scenario`) says only what is its own: which world it builds, which tree it
binds to which robot, when it is over, how it is judged and which artefacts it leaves.  The
runner owns the loop, so every scenario ticks its tree by the same rules:

- the tree is ticked once every ``tick_period`` s of simulation, the physics stepped in between
  by the whole number of steps nearest to it (at least one);
- a *task* (``finish_on_completion``) is done when its root succeeds or fails; if the deadline
  comes first, the timeout rule preempts the tree (``Status.INVALID``: the running skill
  stops its motion) and the episode is marked ``timed_out``;
- a *session* (a reactive tree that never finishes by itself, as teleoperation) runs until
  its deadline and simply ends there;
- afterwards the robot is always halted (even after an error); then the scene may settle
  (physics only) before it is judged, inside the world, from the physics state.

With an ``out`` folder every run is also recorded: a
:class:`behaviours.bt.recorder.RunRecorder` on the world's clock writes ``run-log.jsonl`` there
(format: docs/run-log.md; ``therblig replay out/run-log.jsonl`` prints and draws it).

Benchmarks and commands call :func:`run_scenario` (or :func:`run_episode` on a scene they built
and instrumented themselves); no scenario keeps a loop of its own.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Generic, TypeVar

import py_trees
from py_trees.common import Status

from behaviours.bt.clock import CallableClock
from behaviours.bt.recorder import RunRecorder

#: the run log written next to a run's other artefacts (``run_scenario(..., out=DIR)``)
RUN_LOG = "run-log.jsonl"

Scene = TypeVar("Scene")
Result = TypeVar("Result")


@dataclass(frozen=True)
class Episode:
    """How one tick loop went: the tree's last status and the time it took."""

    status: Status
    ticks: int
    timed_out: bool        # the deadline came before the task finished (never set for a session)
    sim_time_s: float      # simulated time of the loop and the settling after it
    tick_wall_s: float     # wall-clock time of the tick loop alone
    wall_time_s: float     # wall-clock time of the loop and the settling
    cpu_time_s: float      # this process's CPU time over the same span


@dataclass
class Run(Generic[Result]):
    """A scenario's judged result, its episode and the artefacts written (paths, in order)."""

    result: Result
    episode: Episode
    artefacts: list[str] = field(default_factory=list)


class Scenario(ABC, Generic[Scene, Result]):
    """What a scenario tells the runner; everything else is the runner's."""

    #: s of simulation between two ticks of the tree
    tick_period: float = 1.0 / 60.0
    #: True for a task (ends when the root succeeds or fails), False for a session
    finish_on_completion: bool = True

    @abstractmethod
    def build(self) -> AbstractContextManager[Scene]:
        """A context manager that builds the world and yields the scene; it closes the world."""

    @abstractmethod
    def bind(self, scene: Scene) -> py_trees.trees.BehaviourTree:
        """The tree, set up with the scene's robot."""

    @abstractmethod
    def deadline(self, scene: Scene) -> float:
        """The simulated time (on the world's clock) at which the episode ends at the latest."""

    def world(self, scene: Scene):
        """The scene's :class:`scenes.sim.world.World` (its clock and stepping)."""
        return scene.world

    def before_tick(self, scene: Scene) -> None:
        """Bring the inputs up to the world's clock before a tick (a sensor stream, for one)."""

    def halt(self, scene: Scene) -> None:
        """Stop the robot; called after the loop, whatever happened in it."""

    def settle(self, scene: Scene) -> None:
        """Let the scene come to rest (physics only) before it is judged."""

    @abstractmethod
    def judge(self, scene: Scene, episode: Episode) -> Result:
        """The result, measured from the scene (the physics state, not the robot's beliefs)."""

    def write_artefacts(self, scene: Scene, result: Result, out: Path) -> list[str]:
        """Write what the run leaves behind into ``out`` (atomically); return the paths."""
        return []


def tick_tree(tree: py_trees.trees.BehaviourTree) -> None:
    """``tree.tick()``, without its walk over every node after the tick when no visitor needs it.

    py_trees' ``BehaviourTree.tick`` ends by iterating the whole tree for its "full" visitors even
    when there are none: on a six-cube program (some 200 nodes, ticked at 60 Hz) that walk was the
    largest single cost of a run after the physics.  Handlers and visitors run exactly as in
    ``tick()``; with a full visitor attached, ``tick()`` itself is called.
    """
    visitors = tree.visitors
    if any(v.full for v in visitors):
        tree.tick()
        return
    for handler in tree.pre_tick_handlers:
        handler(tree)
    for visitor in visitors:
        visitor.initialise()
    if visitors:
        for node in tree.root.tick():
            for visitor in visitors:
                node.visit(visitor)
    else:
        for _ in tree.root.tick():
            pass
    for visitor in visitors:
        visitor.finalise()
    for handler in tree.post_tick_handlers:
        handler(tree)
    tree.count += 1


def tick_until_done(tree: py_trees.trees.BehaviourTree, world, deadline: float, *, tick_period: float,
                    finish_on_completion: bool = True, before_tick=None) -> tuple[Status, int, bool]:
    """Tick ``tree`` in step with ``world`` until it is done or ``deadline``; (status, ticks, timed out)."""
    steps_per_tick = max(1, int(round(tick_period / world.timestep)))
    ticks = 0
    while world.time < deadline:
        if before_tick is not None:
            before_tick()
        tick_tree(tree)
        ticks += 1
        if finish_on_completion and tree.root.status in (Status.SUCCESS, Status.FAILURE):
            return tree.root.status, ticks, False
        world.step(steps_per_tick)
    if finish_on_completion:
        tree.root.stop(Status.INVALID)  # time is up: preempt whatever runs (it stops its motion)
        return tree.root.status, ticks, True
    return tree.root.status, ticks, False


def run_episode(scenario: Scenario[Scene, Result], scene: Scene, *,
                log: str | Path | None = None) -> tuple[Result, Episode]:
    """Bind, tick until done, settle and judge ``scenario`` in a scene already built.

    With ``log`` (a file path) every tick is recorded there in the run-log format, timed by the
    world's clock; the log is flushed tick by tick, so an interrupted run keeps what it did.
    """
    world = scenario.world(scene)
    wall0, cpu0, sim0 = time.perf_counter(), time.process_time(), world.time
    tree = scenario.bind(scene)
    recorder = RunRecorder(log, clock=CallableClock(lambda: world.time)).attach(tree) if log is not None else None
    loop0 = time.perf_counter()
    try:
        status, ticks, timed_out = tick_until_done(
            tree, world, scenario.deadline(scene), tick_period=scenario.tick_period,
            finish_on_completion=scenario.finish_on_completion,
            before_tick=lambda: scenario.before_tick(scene))
        tick_wall = time.perf_counter() - loop0
    finally:
        scenario.halt(scene)
        if recorder is not None:
            recorder.close()
    scenario.settle(scene)
    episode = Episode(status=status, ticks=ticks, timed_out=timed_out, sim_time_s=world.time - sim0,
                      tick_wall_s=tick_wall, wall_time_s=time.perf_counter() - wall0,
                      cpu_time_s=time.process_time() - cpu0)
    return scenario.judge(scene, episode), episode


def run_scenario(scenario: Scenario[Any, Result], out: str | Path | None = None, *,
                 when_built: Callable[[Any], None] | None = None, record: bool = True) -> Run[Result]:
    """Build the scenario's world, run one episode in it, judge it and (with ``out``) write its artefacts.

    With ``out`` and ``record`` (the default) the run is recorded to ``out/run-log.jsonl``
    (:data:`RUN_LOG`), listed first among the artefacts.

    ``when_built(scene)`` is called once the world stands (its own input checks have passed),
    before the episode: where a command announces the run, so a refused input prints nothing.
    """
    folder = Path(out) if out is not None else None
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
    with scenario.build() as scene:
        if when_built is not None:
            when_built(scene)
        log = folder / RUN_LOG if folder is not None and record else None
        result, episode = run_episode(scenario, scene, log=log)
        artefacts = [str(log)] if log is not None else []
        if folder is not None:
            artefacts += scenario.write_artefacts(scene, result, folder)
    return Run(result=result, episode=episode, artefacts=artefacts)
