"""The options every sweeping command shares: ``--workers N`` and ``--address ADDR``.

Benchmarks and ``therblig sweep`` add them with :func:`add_arguments` and check them with
:func:`check` before anything is rendered, trained or simulated, so that a ``--workers``
without Ray installed is one line (``therblig: error: … pip install 'therblig[cluster]'``).
"""

from __future__ import annotations

import argparse

from typing import Any, Callable

from sweeps.executor import Listener, Outcome, check_workers, import_ray


def _workers(text: str) -> int:
    try:
        value = int(str(text).strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of workers") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: at least one worker")
    return value


def add_arguments(parser: argparse.ArgumentParser, unit: str = "unit") -> None:
    group = parser.add_argument_group("execution (default: one after another in this process)")
    group.add_argument("--workers", type=_workers, default=None, metavar="N",
                       help=f"run each {unit} as a Ray task on N local workers (Ray is started and stopped "
                       "here; needs pip install 'therblig[cluster]'); with --address: at most N at once")
    group.add_argument("--address", default=None, metavar="ADDR",
                       help="run on the running Ray cluster at ADDR (HOST:PORT of its head, or auto); "
                       "see docs/scaling.md")


def check(args: argparse.Namespace) -> None:
    """Refuse a bad --workers/--address, or either one without Ray, before any work starts."""
    workers, address = getattr(args, "workers", None), getattr(args, "address", None)
    check_workers(workers, address)
    if workers is not None or address is not None:
        import_ray()


def execution(args: argparse.Namespace) -> dict:
    """``workers`` and ``address`` for :func:`sweeps.executor.run_units`."""
    return {"workers": getattr(args, "workers", None), "address": getattr(args, "address", None)}


class UnitLog(Listener):
    """A benchmark's own per-unit lines and nothing else: its output run in-process, as before."""

    def __init__(self, on_start: Callable[[int, Any], None] | None = None,
                 on_unit: Callable[[int, Outcome], None] | None = None) -> None:
        self.on_start, self.on_unit = on_start, on_unit
        self.workers = 1

    def started(self, total: int, workers: int) -> None:
        self.workers = workers

    def unit_started(self, index: int, key: Any) -> None:
        if self.on_start is not None:
            self.on_start(index, key)

    def unit_done(self, index: int, outcome: Outcome) -> None:
        if self.on_unit is not None:
            self.on_unit(index, outcome)


def listener(args: argparse.Namespace, label: str, on_start=None, on_unit=None) -> Listener:
    """In this process: only the benchmark's own lines (its output unchanged).  On Ray: those lines
    and the progress line (done, failed, running, time left) on stderr."""
    from sweeps.progress import ProgressBar

    if getattr(args, "workers", None) is None and getattr(args, "address", None) is None:
        return UnitLog(on_start, on_unit)
    return ProgressBar(label=label, on_start=on_start, on_unit=on_unit)
