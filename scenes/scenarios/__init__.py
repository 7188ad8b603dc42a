"""Runnable scenarios: one module a scenario (world, robot, program, judge).

The command line registers them by name in :mod:`therblig.registry`.
"""
