"""Scenarios as a library: one module a scenario (its world, tree, judge and artefacts).

Each scenario is a :class:`scenes.runner.Scenario` that :func:`scenes.runner.run_scenario`
runs; commands (:mod:`therblig.commands`) and benchmarks call the same API, so what a command
prints and what a benchmark counts are the same judged result.

    cube_stacking.py        CubeStacking: a UR3 stacks the cubes in an order
    demo_cube_stacking.py   demonstrate(): a teacher shows the stack, the UR3 repeats it
    teleop.py               Teleoperation: wrist-IMU or skeleton gestures drive a Pioneer 3-DX
    robot_hand.py           RobotHandSigns: a robot hand shows a held-out user's Leap signs
"""
