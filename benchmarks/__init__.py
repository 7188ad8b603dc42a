"""Benchmarks: one module a benchmark, registered by name in :mod:`therblig.registry`.

Each module defines ``add_arguments(parser)`` and ``main(args) -> int``.  A benchmark prints a
table and, with ``--json``, exactly one JSON object on standard output.  Benchmarks measure
speed, memory and accuracy; tests never assert timings.
"""
