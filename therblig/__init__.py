"""therblig, the application: the command line and its registries.

This package sits above everything else (``scenes``, ``planners``, ``behaviours``, ``skills``,
``gestures``, ``benchmarks``); nothing below imports it.  ``therblig.cli`` is the ``therblig``
command; ``therblig.registry`` names every scenario, demonstration, benchmark and command it
can run, each by the module that implements it, imported only when chosen; the command modules
of scenarios, demonstrations and ``therblig program`` are in ``therblig.commands``.
"""
