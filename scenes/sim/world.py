"""A PyBullet physics world with one clock.

Every simulated robot and sensor of a scene lives in one :class:`World`.  The world owns the
physics client (DIRECT with the tiny renderer by default, GUI on request) and the simulation
clock; controllers register a per-step callback so that trajectory following, monitors and
recorders all advance in lock-step with the physics.
"""

from __future__ import annotations

import os
from typing import Callable

import pybullet as p

from skills.errors import ConfigurationError

DEFAULT_TIMESTEP = 1.0 / 240.0  # s; PyBullet's default, stable for the contact-rich grasps here

StepCallback = Callable[["World"], None]


def display_problem() -> str:
    """Why PyBullet's GUI cannot open here ("" when an X display answers).

    PyBullet exits the whole process from C when its window cannot connect, so the display is
    asked first, through Xlib, without PyBullet.
    """
    name = os.environ.get("DISPLAY")
    if not name:
        return "DISPLAY is not set"
    try:
        import ctypes
        import ctypes.util

        lib = ctypes.util.find_library("X11")
        if lib is None:
            return "the X11 client library is not installed"
        xlib = ctypes.CDLL(lib)
        xlib.XOpenDisplay.restype = ctypes.c_void_p
        xlib.XOpenDisplay.argtypes = [ctypes.c_char_p]
        xlib.XCloseDisplay.argtypes = [ctypes.c_void_p]
        handle = xlib.XOpenDisplay(name.encode())
        if not handle:
            return f"no X server answers on DISPLAY={name}"
        xlib.XCloseDisplay(handle)
    except (OSError, AttributeError) as exc:
        return f"cannot ask the X server ({exc})"
    return ""


class World:
    """A physics client, its clock and the callbacks run after every physics step.

    Parameters
    ----------
    gui:
        Open PyBullet's GUI (needs a display); otherwise DIRECT mode with the tiny renderer.
    timestep:
        Physics step in seconds.
    gravity:
        Gravity along the world's ``-z`` axis in m/s².
    """

    def __init__(self, gui: bool = False, timestep: float = DEFAULT_TIMESTEP, gravity: float = 9.81):
        if not 0.0 < timestep <= 0.02:
            raise ConfigurationError(f"timestep must lie in (0, 0.02] s, got {timestep}")
        if gui:
            problem = display_problem()
            if problem:
                raise ConfigurationError(f"--gui needs a display ({problem}); run headless without --gui")
        self.gui = gui
        self.timestep = float(timestep)
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        if self.client < 0:
            raise ConfigurationError("PyBullet could not open its " + ("window" if gui else "physics server"))
        p.setGravity(0.0, 0.0, -gravity, physicsClientId=self.client)
        p.setTimeStep(self.timestep, physicsClientId=self.client)
        self._steps = 0
        self._callbacks: list[StepCallback] = []

    # -- clock ---------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulation time in seconds since the world was made."""
        return self._steps * self.timestep

    @property
    def steps(self) -> int:
        return self._steps

    def add_step_callback(self, callback: StepCallback) -> None:
        """Run ``callback(world)`` before every physics step (controllers set their targets)."""
        self._callbacks.append(callback)

    def remove_step_callback(self, callback: StepCallback) -> None:
        self._callbacks.remove(callback)

    def step(self, n: int = 1) -> None:
        """Advance the physics by ``n`` steps, running the callbacks before each."""
        for _ in range(int(n)):
            for callback in tuple(self._callbacks):  # a callback may remove itself (a one-shot)
                callback(self)
            p.stepSimulation(physicsClientId=self.client)
            self._steps += 1

    def run_for(self, seconds: float) -> None:
        """Advance the physics by ``seconds`` (rounded to whole steps)."""
        self.step(max(0, int(round(seconds / self.timestep))))

    # -- lifetime ------------------------------------------------------------------------
    def close(self) -> None:
        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
