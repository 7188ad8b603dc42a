"""Runnable scenarios: one module a scenario, registered here by name.

Each module defines ``add_arguments(parser)`` and ``main(args) -> int``; its docstring's
first line is the summary ``therblig run --help`` shows.  Modules are imported only when
their scenario runs, so ``--help`` stays fast.
"""

SCENARIOS: dict[str, tuple[str, str]] = {
    # name: (module, one-line summary)
    "cube-stacking": (
        "scenes.scenarios.cube_stacking",
        "a UR3 stacks green, red and blue cubes in the requested order",
    ),
    "teleop": ("scenes.scenarios.teleop", "drive a Pioneer 3-DX with wrist-IMU gestures (multilayer HMM recogniser)"),
}

# Programming-by-demonstration scenarios (``therblig demo NAME``), same module contract.
DEMOS: dict[str, tuple[str, str]] = {
    "cube-stacking": (
        "scenes.scenarios.demo_cube_stacking",
        "a teacher's hand stacks the cubes on camera; the UR3 learns the program and repeats it",
    ),
}
