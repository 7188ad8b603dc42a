"""Run independent units in this process or as Ray tasks; outcomes in unit order, failures by unit.

A :class:`Unit` is an importable, module-level function with its arguments: a Ray worker
imports it by name, so it must not be a lambda or a closure, and it must own everything it
builds (a PyBullet client is created and disconnected inside the unit, nothing global is
shared between units).  :func:`run_units` runs a list of them:

- ``workers=None, address=None``: one after another in this process (the default, as a loop);
- ``workers=N``: on a local Ray instance with N CPUs, started here and shut down afterwards
  (if Ray is already running in this process, it is used and left running);
- ``address="HOST:PORT"`` (or ``"auto"``): on a running Ray cluster; ``workers`` then caps how
  many units run at once (default: the cluster's CPUs).

Each unit is tried at most ``1 + retries`` times: an exception raised by the unit, or its
worker process dying, costs one attempt.  A unit that is out of attempts becomes a failed
:class:`Outcome` with the reason; the others still run.  Outcomes are returned in the order of
the units, whatever finished first, so a sweep's results do not depend on the worker count.
"""

from __future__ import annotations

import os
import socket
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from common.errors import TherbligError

#: How a user gets Ray (one line of the error a --workers without Ray prints).
INSTALL_HINT = "pip install 'therblig[cluster]' (or: pip install 'ray==2.61.*')"
#: Default attempts beyond the first for a unit that raises or whose worker dies.
DEFAULT_RETRIES = 1
#: The project's root folder, put on the local Ray workers' PYTHONPATH so they import this code.
PROJECT_ROOT = Path(__file__).resolve().parents[1]


class SweepError(TherbligError):
    """A sweep that cannot run as asked (bad worker count, Ray missing, cluster unreachable)."""


class UnitsFailed(SweepError):
    """Units of a benchmark failed on every attempt, so its figures would be incomplete."""


def check_outcomes(outcomes: "list[Outcome]", label: str) -> "list[Outcome]":
    """``outcomes`` as they are when every unit succeeded; otherwise one :class:`UnitsFailed`
    naming each failed unit and its reason (for benchmarks whose figures need every unit)."""
    failed = [o for o in outcomes if not o.ok]
    if failed:
        raise UnitsFailed(f"{label}: " + "; ".join(f"{o.key}: {o.error}" for o in failed))
    return outcomes


class RayUnavailable(SweepError):
    """``--workers`` or ``--address`` was given, but Ray is not installed."""


@dataclass(frozen=True)
class Unit:
    """One independent piece of work: ``fn(*args, **kwargs)``, named by ``key`` in reports."""

    key: Any
    fn: Callable[..., Any]
    args: tuple = ()
    kwargs: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        name = getattr(self.fn, "__qualname__", "")
        if not callable(self.fn) or "<lambda>" in name or "<locals>" in name:
            raise SweepError(f"unit {self.key!r}: {name or self.fn!r} is not a module-level function; "
                             "Ray workers import a unit's function by name")


@dataclass
class Outcome:
    """How one unit went: its value (``None`` when it failed), the reason, attempts, where, how long."""

    key: Any
    value: Any = None
    error: str | None = None        # the last attempt's reason, when every attempt failed
    attempts: int = 1
    errors: list[str] = field(default_factory=list)   # every failed attempt's reason, in order
    wall_s: float | None = None     # the successful attempt's wall time inside its worker
    worker: str = ""                # host:pid of the process that ran the successful attempt

    @property
    def ok(self) -> bool:
        return self.error is None


def call_unit(fn: Callable[..., Any], args: tuple, kwargs: Mapping[str, Any]) -> tuple:
    """Run one attempt where it stands; ``("ok", value, wall_s, worker)`` or ``("error", reason, wall_s, worker)``.

    The unit's exceptions come back as values, so only a worker that dies reaches Ray's error path.
    """
    worker = f"{socket.gethostname()}:{os.getpid()}"
    t0 = time.perf_counter()
    try:
        value = fn(*args, **dict(kwargs))
    except Exception as exc:  # noqa: BLE001 - reported by unit, the sweep carries on
        where = traceback.extract_tb(exc.__traceback__)[-1]
        reason = f"{type(exc).__name__}: {exc} (at {Path(where.filename).name}:{where.lineno})"
        return ("error", reason, time.perf_counter() - t0, worker)
    return ("ok", value, time.perf_counter() - t0, worker)


class Listener:
    """What a sweep tells its watcher (a progress bar, a benchmark's log); every method optional."""

    def started(self, total: int, workers: int) -> None: ...

    def update(self, done: int, failed: int, running: int) -> None: ...

    def unit_started(self, index: int, key: Any) -> None: ...

    def unit_done(self, index: int, outcome: Outcome) -> None: ...

    def retrying(self, index: int, key: Any, reason: str) -> None: ...

    def finished(self) -> None: ...


def check_workers(workers: int | None, address: str | None) -> None:
    """Refuse a worker count or address that cannot work, before anything starts."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise SweepError(f"--workers must be a whole number of at least 1, got {workers!r}")
    if address is not None and not str(address).strip():
        raise SweepError("--address is empty; give the cluster's HOST:PORT (or auto)")


def import_ray():
    """Ray, or :class:`RayUnavailable` with the way to get it."""
    try:
        import ray
    except ImportError:
        raise RayUnavailable(f"--workers and --address run units on Ray, which is not installed: {INSTALL_HINT}") from None
    return ray


def backend_name(workers: int | None, address: str | None) -> str:
    return "in-process" if workers is None and address is None else ("ray-cluster" if address else "ray-local")


def run_units(units: Sequence[Unit], *, workers: int | None = None, address: str | None = None,
              retries: int = DEFAULT_RETRIES, listener: Listener | None = None) -> list[Outcome]:
    """Run ``units`` (see the module docstring); one :class:`Outcome` per unit, in unit order."""
    check_workers(workers, address)
    if retries < 0:
        raise SweepError(f"retries must be 0 or more, got {retries}")
    units = list(units)
    listener = listener or Listener()
    if workers is None and address is None:
        return _run_here(units, retries, listener)
    ray = import_ray()
    with RaySession(ray, workers, address) as session:
        return _run_on_ray(ray, units, session.slots, retries, listener)


def _run_here(units: list[Unit], retries: int, listener: Listener) -> list[Outcome]:
    listener.started(len(units), 1)
    outcomes: list[Outcome] = []
    failed = 0
    for index, unit in enumerate(units):
        listener.update(index, failed, 1)
        listener.unit_started(index, unit.key)
        errors: list[str] = []
        while True:
            status, value, wall, worker = call_unit(unit.fn, unit.args, unit.kwargs)
            if status == "ok":
                outcome = Outcome(unit.key, value=value, attempts=len(errors) + 1, errors=errors,
                                  wall_s=wall, worker=worker)
                break
            errors.append(value)
            if len(errors) > retries:
                outcome = Outcome(unit.key, error=value, attempts=len(errors), errors=errors)
                break
            listener.retrying(index, unit.key, value)
        failed += not outcome.ok
        outcomes.append(outcome)
        listener.unit_done(index, outcome)
        listener.update(index + 1, failed, 0)
    listener.finished()
    return outcomes


#: ray.init options of every sweep: no dashboard, workers' output not copied into the command's.
RAY_OPTIONS = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)


def start_local_ray(ray, num_cpus: int | None) -> None:
    """``ray.init(num_cpus=...)`` on this machine, its workers importing this very checkout.

    The workers run at this command's own priority: Ray lowers its workers' priority by 15 by
    default, which on a machine shared with other work leaves them only idle cycles.
    """
    # local workers are children of this process: they inherit its environment at start-up
    wanted = {"PYTHONPATH": os.pathsep.join(
                  [str(PROJECT_ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep)
                                         if p and p != str(PROJECT_ROOT)]),
              "RAY_worker_niceness": os.environ.get("RAY_worker_niceness", "0")}
    before = {k: os.environ.get(k) for k in wanted}
    os.environ.update(wanted)
    try:
        for attempt in (1, 2):   # on a crowded machine Ray's own 30 s start-up limit can pass
            try:
                ray.init(num_cpus=num_cpus, **RAY_OPTIONS)
                break
            except Exception as exc:  # noqa: BLE001 - Ray raises plain Exception for a slow start
                ray.shutdown()
                if attempt == 2:
                    raise SweepError(f"Ray could not start here ({str(exc).splitlines()[0][:200]}); "
                                     "try again when the machine is less busy, or run without --workers") from None
    finally:  # the raylet (and so every worker) has its copy; this process keeps its own settings
        for key, value in before.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


class RaySession:
    """Ray for one sweep: a local instance started and shut down here, or a cluster joined and left.

    If Ray is already initialised in this process (a test's fixture, a notebook), it is used as
    it is and left running.  ``slots`` is how many units run at once.
    """

    def __init__(self, ray, workers: int | None, address: str | None) -> None:
        self.ray, self.workers, self.address = ray, workers, address
        self.started_here = False
        self.slots = 1
        self.startup_s = 0.0

    def __enter__(self) -> "RaySession":
        ray = self.ray
        t0 = time.perf_counter()
        if not ray.is_initialized():
            if self.address is None:
                start_local_ray(ray, self.workers)
            else:
                try:
                    ray.init(address=self.address, **RAY_OPTIONS)
                except Exception as exc:  # noqa: BLE001 - Ray raises ConnectionError, RuntimeError, ...
                    raise SweepError(f"cannot reach the Ray cluster at --address {self.address}: {exc}") from None
            self.started_here = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.slots = max(1, min(self.workers, cpus) if self.workers is not None else cpus)
        self.startup_s = time.perf_counter() - t0
        return self

    def __exit__(self, *exc) -> None:
        if self.started_here:
            self.ray.shutdown()


def call_unit_flat(fn: Callable[..., Any], n_args: int, names: tuple, *values) -> tuple:
    """:func:`call_unit` with the arguments flat, so that Ray resolves the shared objects among them."""
    return call_unit(fn, tuple(values[:n_args]), dict(zip(names, values[n_args:])))


_PLAIN = (int, float, str, bool, bytes, type(None))


def _flat(ray, unit: Unit, shared: dict[int, Any]) -> tuple:
    """The unit's call for Ray: an argument object that several units pass goes to Ray's object
    store once (``shared`` maps its id to the reference), not once per unit."""
    values = []
    for value in (*unit.args, *unit.kwargs.values()):
        if not isinstance(value, _PLAIN) and id(value) in shared:
            entry = shared[id(value)]
            if entry[1] is None:
                entry[1] = ray.put(value)
            value = entry[1]
        values.append(value)
    return (unit.fn, len(unit.args), tuple(unit.kwargs), *values)


def _run_on_ray(ray, units: list[Unit], slots: int, retries: int, listener: Listener) -> list[Outcome]:
    remote = ray.remote(num_cpus=1, max_retries=0)(call_unit_flat)
    seen: dict[int, int] = {}
    for unit in units:
        for value in (*unit.args, *unit.kwargs.values()):
            if not isinstance(value, _PLAIN):
                seen[id(value)] = seen.get(id(value), 0) + 1
    shared: dict[int, list] = {i: [None, None] for i, n in seen.items() if n > 1}
    listener.started(len(units), slots)
    outcomes: list[Outcome | None] = [None] * len(units)
    errors: list[list[str]] = [[] for _ in units]
    queue = list(range(len(units)))[::-1]      # next unit at the end; retries go back on the queue
    running: dict[Any, int] = {}                # object ref -> unit index
    done = failed = 0
    while queue or running:
        while queue and len(running) < slots:
            index = queue.pop()
            unit = units[index]
            running[remote.remote(*_flat(ray, unit, shared))] = index
            if not errors[index]:
                listener.unit_started(index, unit.key)
        listener.update(done, failed, len(running))
        ready, _ = ray.wait(list(running), num_returns=1, timeout=0.5)
        for ref in ready:
            index = running.pop(ref)
            unit = units[index]
            try:
                status, value, wall, worker = ray.get(ref)
            except Exception as exc:  # noqa: BLE001 - the worker died (or Ray lost the task)
                status, value, wall, worker = "error", _ray_failure(exc), None, ""
            if status == "ok":
                outcomes[index] = Outcome(unit.key, value=value, attempts=len(errors[index]) + 1,
                                          errors=errors[index], wall_s=wall, worker=worker)
            else:
                errors[index].append(value)
                if len(errors[index]) <= retries:
                    listener.retrying(index, unit.key, value)
                    queue.append(index)         # retried next, before the units not yet started
                    continue
                outcomes[index] = Outcome(unit.key, error=value, attempts=len(errors[index]),
                                          errors=errors[index])
            done += 1
            failed += not outcomes[index].ok
            listener.unit_done(index, outcomes[index])
    listener.update(done, failed, 0)
    listener.finished()
    return outcomes  # type: ignore[return-value]


def _ray_failure(exc: BaseException) -> str:
    """A worker death or a lost task, in one line."""
    name = type(exc).__name__
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    if "WorkerCrashed" in name or "died" in first.lower() or "exit" in first.lower():
        return f"worker died ({name}): {first}"[:300]
    return f"{name}: {first}"[:300]
