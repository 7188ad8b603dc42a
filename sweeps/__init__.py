"""Sweeps: run many independent units (a seed, a fold, a user) in this process or on Ray.

A benchmark or a command describes its work as a list of :class:`~sweeps.executor.Unit`
(an importable function and its arguments) and hands it to :func:`~sweeps.executor.run_units`.
Without ``workers`` or ``address`` the units run one after another here, exactly as a plain
loop would; with ``workers=N`` a local Ray instance of N CPUs is started (and stopped
afterwards), with ``address`` a running Ray cluster is used.  Whatever runs them, the outcomes
come back in unit order, a unit that raises or whose worker dies is retried once and then
reported by unit, and the rest of the sweep finishes.

    executor.py     Unit, Outcome, run_units(): the in-process and Ray back ends
    progress.py     the progress line on stderr (done, failed, running, time left)
    stats.py        Wilson interval, distributions
    scenarios.py    one sweep entry per registered scenario: its unit function and task options
    report.py       a scenario sweep's summary, markdown report and plots
    probe.py        synthetic units of a fixed amount of work (the scaling benchmark, tests)

Layering: this package sits above ``scenes`` and below ``benchmarks`` and ``therblig``;
``executor``, ``progress``, ``stats`` and ``probe`` import nothing of the project but
``common``, and Ray only when a Ray back end is asked for (``pip install therblig[cluster]``).
"""
