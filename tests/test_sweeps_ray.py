"""The execution layer on Ray: 1 and 2 local workers give the in-process results; failures by unit.

One local Ray instance with 2 CPUs serves the whole module (Ray's start-up costs seconds) and
is shut down at its end; ``workers=1`` runs one unit at a time on it, ``workers=2`` two.
"""

from __future__ import annotations

import os

import pytest

ray = pytest.importorskip("ray", reason="Ray is the optional extra therblig[cluster]")

from sweeps import probe  # noqa: E402
from sweeps.executor import Listener, Unit, run_units, start_local_ray  # noqa: E402
from sweeps.scenarios import SWEEPS  # noqa: E402


@pytest.fixture(scope="module")
def local_ray():
    if ray.is_initialized():
        ray.shutdown()
    start_local_ray(ray, 2)
    yield ray
    ray.shutdown()


class Recorder(Listener):
    def __init__(self):
        self.workers, self.retried, self.most_running = None, [], 0

    def started(self, total, workers):
        self.workers = workers

    def update(self, done, failed, running):
        self.most_running = max(self.most_running, running)

    def retrying(self, index, key, reason):
        self.retried.append(key)


def test_one_and_two_workers_give_the_in_process_results_in_seed_order(local_ray):
    sweep = SWEEPS["cube-stacking"]
    task = sweep.parse_task(["timeout=1.5"])
    seeds = [1, 0]
    units = [Unit(s, sweep.unit, (s,), task) for s in seeds]

    def deterministic(outcomes):
        assert all(o.ok for o in outcomes), [o.error for o in outcomes]
        return [{k: v for k, v in o.value.items() if k not in sweep.timing_keys} for o in outcomes]

    here = deterministic(run_units(units))
    seen = {}
    for workers in (1, 2):
        recorder = Recorder()
        outcomes = run_units(units, workers=workers, listener=recorder)
        assert recorder.workers == workers and recorder.most_running == workers
        seen[workers] = {o.worker for o in outcomes}
        assert deterministic(outcomes) == here
    assert [r["seed"] for r in here] == seeds
    assert all(str(os.getpid()) not in w for ws in seen.values() for w in ws)   # ran in Ray's workers


def test_a_unit_that_raises_and_a_worker_that_dies_are_reported_by_unit(local_ray, tmp_path):
    shared = list(range(1000))   # one argument of two units: in Ray's object store once
    units = ([Unit(s, probe.fail_for, (s, (1,))) for s in range(3)]
             + [Unit(3, probe.die_for, (3, (3,), os.getpid())), Unit(4, probe.fail_once, (4, str(tmp_path)))]
             + [Unit(s, probe.work, (s, 2000)) for s in range(5, 8)]
             + [Unit(s, probe.weighted_sum, (s, shared)) for s in (8, 9)])
    recorder = Recorder()
    outcomes = run_units(units, workers=2, listener=recorder)
    assert [o.key for o in outcomes] == list(range(10))
    assert [o.ok for o in outcomes] == [True, False, True, False, True, True, True, True, True, True]
    assert outcomes[1].attempts == 2 and outcomes[1].error.startswith("ValueError: unit 1 fails on purpose")
    assert outcomes[3].attempts == 2 and outcomes[3].error.startswith("worker died")
    assert outcomes[4].attempts == 2 and outcomes[4].value == {"seed": 4}
    assert sorted(recorder.retried) == [1, 3, 4]
    assert [o.value for o in outcomes[5:8]] == [probe.work(s, 2000) for s in range(5, 8)]
    assert [o.value for o in outcomes[8:]] == [8 * 499500.0, 9 * 499500.0]
