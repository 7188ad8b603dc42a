"""The one scenario runner: tick in step with the world, the timeout rule, halt always, judge, artefacts."""

from contextlib import contextmanager
from types import SimpleNamespace

import py_trees
import pytest
from py_trees.common import Status

from behaviours.bt.recorder import read_log
from scenes.runner import Scenario, run_scenario


class ClockWorld:
    """Just a clock: ``step(n)`` advances n physics steps of ``timestep``."""

    timestep = 0.01

    def __init__(self):
        self.time, self.steps, self.closed = 0.0, 0, False

    def step(self, n=1):
        self.steps += n
        self.time = self.steps * self.timestep


class Counting(py_trees.behaviour.Behaviour):
    """RUNNING for ``ticks_to_finish`` ticks, then ``outcome``; remembers how it was stopped."""

    def __init__(self, ticks_to_finish, outcome=Status.SUCCESS):
        super().__init__("counting")
        self.left, self.outcome, self.stopped_with = ticks_to_finish, outcome, None

    def update(self):
        self.left -= 1
        return Status.RUNNING if self.left > 0 else self.outcome

    def terminate(self, new_status):
        self.stopped_with = new_status


class Toy(Scenario):
    tick_period = 0.05   # five physics steps a tick

    def __init__(self, behaviour, timeout, task=True, fail_on_tick=None):
        self.behaviour, self.timeout, self.finish_on_completion = behaviour, timeout, task
        self.fail_on_tick, self.log = fail_on_tick, []

    @contextmanager
    def build(self):
        scene = SimpleNamespace(world=ClockWorld(), ticks=0)
        try:
            yield scene
        finally:
            scene.world.closed = True
            self.log.append("closed")

    def bind(self, scene):
        return py_trees.trees.BehaviourTree(self.behaviour)

    def deadline(self, scene):
        return scene.world.time + self.timeout

    def before_tick(self, scene):
        scene.ticks += 1
        if scene.ticks == self.fail_on_tick:
            raise RuntimeError("sensor died")

    def halt(self, scene):
        self.log.append("halt")

    def settle(self, scene):
        scene.world.step(10)
        self.log.append("settle")

    def judge(self, scene, episode):
        return {"status": episode.status, "time": scene.world.time, "ticks": episode.ticks}

    def write_artefacts(self, scene, result, out):
        path = out / "result.txt"
        path.write_text(str(result["ticks"]))
        return [str(path)]


def test_a_task_ends_on_the_tick_its_root_finishes_then_settles_and_is_judged():
    scenario = Toy(Counting(3), timeout=10.0)
    run = run_scenario(scenario)
    assert run.result == {"status": Status.SUCCESS, "time": pytest.approx(0.2), "ticks": 3}
    assert not run.episode.timed_out and run.episode.ticks == 3
    assert run.episode.sim_time_s == pytest.approx(0.2)   # two steps of 5 between three ticks, then 10
    assert scenario.log == ["halt", "settle", "closed"]


def test_the_deadline_preempts_a_task_that_has_not_finished():
    behaviour = Counting(1000)
    run = run_scenario(Toy(behaviour, timeout=1.0))
    assert run.episode.timed_out and run.result["status"] == Status.INVALID
    assert behaviour.stopped_with == Status.INVALID   # the running skill was told to stop
    assert run.episode.ticks == 20                     # 1 s of simulation at 20 Hz


def test_a_session_runs_to_its_deadline_even_after_its_root_finished_and_is_not_preempted():
    behaviour = Counting(2)
    run = run_scenario(Toy(behaviour, timeout=1.0, task=False))
    assert run.episode.ticks == 20 and not run.episode.timed_out
    assert run.result["status"] == Status.SUCCESS and behaviour.stopped_with is not Status.INVALID


def test_the_robot_is_halted_and_the_world_closed_when_a_tick_fails():
    scenario = Toy(Counting(1000), timeout=5.0, fail_on_tick=4)
    with pytest.raises(RuntimeError, match="sensor died"):
        run_scenario(scenario)
    assert scenario.log == ["halt", "closed"]   # no settling or judging of a broken run


def test_artefacts_are_written_only_with_an_output_folder(tmp_path):
    assert run_scenario(Toy(Counting(2), timeout=1.0)).artefacts == []
    run = run_scenario(Toy(Counting(2), timeout=1.0), out=tmp_path / "run")
    assert run.artefacts == [str(tmp_path / "run" / "run-log.jsonl"), str(tmp_path / "run" / "result.txt")]
    assert (tmp_path / "run" / "result.txt").read_text() == "2"


def test_a_run_with_an_output_folder_is_recorded_on_the_world_clock(tmp_path):
    run = run_scenario(Toy(Counting(3), timeout=1.0), out=tmp_path / "run")
    log = read_log(tmp_path / "run" / "run-log.jsonl")
    assert len(log.ticks) == run.episode.ticks and log.time_unit == "s"
    assert [t["t"] for t in log.ticks] == sorted(t["t"] for t in log.ticks)   # simulated seconds, in order
    assert log.statuses_at()[0] == run.episode.status.name
    unrecorded = run_scenario(Toy(Counting(3), timeout=1.0), out=tmp_path / "quiet", record=False)
    assert not (tmp_path / "quiet" / "run-log.jsonl").exists() and unrecorded.artefacts == [str(tmp_path / "quiet" / "result.txt")]
