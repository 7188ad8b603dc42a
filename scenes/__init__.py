"""PyBullet worlds, robot models, simulated sensors, scenarios and the command line.

PyBullet prints its build time on standard output when it is first imported, which would spoil
``--json`` output; it is imported here once with standard output silenced at the file
descriptor, so every later ``import pybullet`` is quiet.
"""

import os as _os
import sys as _sys


def _quiet_import_pybullet() -> None:
    try:
        _sys.stdout.flush()
        saved = _os.dup(1)
    except (OSError, ValueError, AttributeError):  # no real stdout (e.g. captured): import as is
        import pybullet  # noqa: F401
        return
    devnull = _os.open(_os.devnull, _os.O_WRONLY)
    try:
        _os.dup2(devnull, 1)
        import pybullet  # noqa: F401
    finally:
        _os.dup2(saved, 1)
        _os.close(saved)
        _os.close(devnull)


_quiet_import_pybullet()
