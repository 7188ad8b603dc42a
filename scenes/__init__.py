"""PyBullet worlds, robot models, simulated sensors, scenarios and the one scenario runner.

The command line is the application package :mod:`therblig`, above this one; nothing here
imports it or :mod:`benchmarks`.

PyBullet prints its build time on standard error when it is first imported, which would put a
stray line before every one-line error message of the command line; it is imported here once
with both output streams silenced at the file descriptor, so every later ``import pybullet`` is
quiet.  Without PyBullet installed the robot models and their numpy kinematics
(:mod:`scenes.robots`) still import (a real-robot driver needs no simulator); the simulator's
modules then fail on their own ``import pybullet``.
"""

import os as _os
import sys as _sys


def _quiet_import_pybullet() -> None:
    try:
        _sys.stdout.flush()
        _sys.stderr.flush()
        saved = (_os.dup(1), _os.dup(2))
    except (OSError, ValueError, AttributeError):  # streams without descriptors: import as is
        try:
            import pybullet  # noqa: F401
        except ModuleNotFoundError:
            pass
        return
    devnull = _os.open(_os.devnull, _os.O_WRONLY)
    try:
        _os.dup2(devnull, 1)
        _os.dup2(devnull, 2)
        import pybullet  # noqa: F401
    except ModuleNotFoundError:
        pass  # no simulator here: scenes.robots works without it, scenes.sim will say what is missing
    finally:
        _os.dup2(saved[0], 1)
        _os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            _os.close(fd)


_quiet_import_pybullet()
