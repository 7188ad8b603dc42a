"""Everything the ``therblig`` command can run, by name: one table per command group.

Each entry is ``name: (module, one-line summary)``.  The module defines
``add_arguments(parser)`` and ``main(args) -> int``; its docstring becomes the ``--help`` text.
Modules are imported only when their command runs, so ``therblig --help`` stays fast and
``therblig bench hals`` never imports PyBullet.  Adding a scenario or demonstration is its
library module in ``scenes/scenarios/``, its command module in ``therblig/commands/`` and one
line here; a benchmark is one module in ``benchmarks/`` plus one line (docs/architecture.md).
"""

from __future__ import annotations

# ``therblig run NAME``: scenarios in simulation.
SCENARIOS: dict[str, tuple[str, str]] = {
    "cube-stacking": (
        "therblig.commands.run_cube_stacking",
        "a UR3 builds towers of up to six coloured cubes (one or several, on pads)",
    ),
    "teleop": ("therblig.commands.run_teleop", "drive a Pioneer 3-DX with wrist-IMU gestures (multilayer HMM recogniser)"),
    "skeleton-teleop": ("therblig.commands.run_skeleton_teleop",
                        "drive a Pioneer 3-DX with skeleton gestures of a held-out user (seed 003 Laban HMMs)"),
    "robot-hand": ("therblig.commands.run_robot_hand",
                   "a robot hand shows a held-out user's recognised Leap postures; gestures turn its wrist"),
    "endoscope-follow": ("therblig.commands.run_endoscope_follow", "a WAM moves the magnetic endoscope camera to follow the surgeon's tool or hand"),
    "kidney-resection": ("therblig.commands.run_kidney_resection",
                         "the surgeon's glove gestures move a kidney-resection protocol; a UR3 clips and cuts "
                         "through a trocar while the WAM's camera follows"),
}

# ``therblig demo NAME``: programming by demonstration (show the task, the robot repeats it).
DEMOS: dict[str, tuple[str, str]] = {
    "cube-stacking": (
        "therblig.commands.demo_cube_stacking",
        "a teacher's hand stacks the cubes on camera; the UR3 learns the program and repeats it",
    ),
}

# ``therblig bench NAME``: a table, or one JSON object with --json.
BENCHMARKS: dict[str, tuple[str, str]] = {
    "hand-images": (
        "benchmarks.hand_images",
        "skin GMM vs threshold, CNN vs Eigenface/Fourier, hand sizes, end-to-end demonstrations",
    ),
    "motion": (
        "benchmarks.motion",
        "real-time factor, executed vs ruckig-optimal motion time, quintic baseline",
    ),
    "stacking": ("benchmarks.stacking", "cube stacking success over all six orders x seeds, sim vs wall time"),
    "hals": ("benchmarks.hals", "HALS glove gestures: HMM library, CI, online update none/fixed p/RL"),
    "imu": ("benchmarks.imu", "wrist-IMU gestures: lower HMMs vs multilayer HMM accuracy, spotting, latency"),
    "endoscope": ("benchmarks.endoscope", "endoscope follower vs fixed camera vs no dead zone over seeds x targets"),
    "skeleton": ("benchmarks.skeleton", "skeleton commands (seed 003): 5x5-fold CV and leave-one-subject-out F-scores"),
    "leap": ("benchmarks.leap", "Leap hand (seed 002): SVM vs k-NN vs ANBC postures, ND-DTW vs HMM gestures"),
    "real-data": ("benchmarks.real_data", "aeon's recordings: the project's recognisers vs 1-NN DTW and MiniRocket"),
    "endoscope-occlusion": ("benchmarks.endoscope_occlusion", "how often the hand hides the tool tip from every camera position: the in-view bound"),
    "kidney-protocol": ("benchmarks.kidney_protocol", "kidney-resection protocol without physics: gesture -> stage "
                        "recognition, bad results, corrections, wrong actions over held-out surgeons x seeds"),
    "scaling": ("benchmarks.scaling", "the execution layer: one sweep here, on 1 and 2 Ray workers; speed-up, overhead per unit"),
    "imu-false-alarms": ("benchmarks.imu_false_alarms", "false commands per minute of the IMU stream in idle, noise, drift, non-gesture motion, a sine sweep"),
    "fuzz": ("therblig.testing.fuzz_bench", "fuzz every loader and the command line for minutes: cases, crashes, 30 single-bit flips per model file"),
    "faults": ("benchmarks.faults", "cube stacking under injected faults: recovered / named failure / false success / hang, limits"),
    "tasks": ("benchmarks.tasks", "2-6 cubes, one/two towers and pads: success, tree size, time per cube, "
              "demonstrations, generalisation to new layouts"),
    "kidney-resection": ("benchmarks.kidney_resection", "whole kidney resections in the physics, held-out surgeons x "
                         "seeds: completion, safety, RCM, in-view share, recognition, real-time factor"),
    "tool-arm": ("benchmarks.tool_arm", "the laparoscopic tool arm's smoke run: RCM error, clips and cuts, contacts, cost per sim s"),
}

# ``therblig NAME``: single commands.
COMMANDS: dict[str, tuple[str, str]] = {
    "program": ("therblig.commands.program", "turn a saved demonstration into a program"),
    "replay": ("therblig.commands.replay", "print a recorded run's tree at any time and draw its timeline"),
    "models": ("therblig.commands.models", "rebuild or convert the shipped trained models"),
    "sweep": ("therblig.commands.sweep", "run a scenario over many seeds, here or on Ray: success rate, reasons, times"),
}
