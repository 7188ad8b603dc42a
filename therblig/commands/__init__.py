"""The command modules of ``therblig``: one module a command, each registered in :mod:`therblig.registry`.

A command module defines ``add_arguments(parser)`` and ``main(args) -> int``, and its docstring
is the command's ``--help`` text.  It holds only what belongs to the command line: options,
input checks worded for them, printing (a report, or exactly one strict-JSON object with
``--json``) and the exit status.  What the command runs is a library call below it: a
scenario of :mod:`scenes.scenarios` through :mod:`scenes.runner`, or a planner.

    run_cube_stacking.py    therblig run cube-stacking
    run_teleop.py           therblig run teleop
    run_endoscope_follow.py therblig run endoscope-follow
    demo_cube_stacking.py   therblig demo cube-stacking
    program.py              therblig program
    replay.py               therblig replay
    sweep.py                therblig sweep (a scenario over many seeds, here or on Ray; see sweeps/)

Benchmarks (``therblig bench NAME``) are command modules of :mod:`benchmarks`, which sits
beside this package; nothing below the application imports these modules.
"""
