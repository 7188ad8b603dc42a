"""Benchmarks: one module a benchmark, registered here by name.

Each module defines ``add_arguments(parser)`` and ``main(args) -> int``.  A benchmark prints a
table and, with ``--json``, exactly one JSON object on standard output.  Benchmarks measure
speed, memory and accuracy; tests never assert timings.
"""

BENCHMARKS: dict[str, tuple[str, str]] = {
    # name: (module, one-line summary)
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
}
