"""A fake laparoscopic tool arm for testing tool skills and protocol trees without a simulator.

:class:`FakeToolRig` implements :class:`skills.laparoscopy.ToolRig`: the instrument follows each
trocar path exactly on a manual clock (:meth:`FakeToolRig.advance`), jaws take a fixed time, and
the tissue is scripted: which clips hold (``clip_holds``: a list of booleans consumed one per
firing; the default is that every clip holds), whether a grasp takes, and where cuts land.  It
records every jaw closing (``closings``) and cut (``cut_log``), so a test can show that a skill
never closed the scissors.
"""

from __future__ import annotations

import math
from typing import Iterable, Mapping

import numpy as np

from skills.laparoscopy import InstrumentSpec, PortGeometry, Structure
from skills.robot import JointLimits

__all__ = ["FakeToolRig", "FAKE_INSTRUMENTS", "FAKE_STRUCTURES"]

FAKE_INSTRUMENTS: dict[str, InstrumentSpec] = {
    "forceps": InstrumentSpec("forceps", "grasp", 0.016, 0.012, 0.2),
    "clip_applier": InstrumentSpec("clip_applier", "clip", 0.014, 0.013, 0.2),
    "scissors": InstrumentSpec("scissors", "cut", 0.015, 0.012, 0.2),
}
FAKE_STRUCTURES: dict[str, Structure] = {
    "vessel": Structure("vessel", (-0.04, 0.0, 0.03), (0.04, 0.0, 0.03), 0.003),
    "kidney": Structure("kidney", (0.0, -0.06, 0.03), (0.0, -0.03, 0.03), 0.02),
}


class FakeToolRig:
    """A kinematic tool arm through a trocar at (0, 0, 0.2) over :data:`FAKE_STRUCTURES`."""

    def __init__(self, instrument: str = "clip_applier", inserted: bool = True, clip_holds: Iterable[bool] = (),
                 grasp_takes: bool = True, structures: Mapping[str, Structure] = FAKE_STRUCTURES):
        self.t = 0.0
        self._port = PortGeometry((0.0, 0.0, 0.2), inside_depth=0.02, retracted_depth=-0.035,
                                  ready=(0.0, 0.0, 0.08, 0.0))
        self._limits = JointLimits(np.array([-0.9, -0.9, -0.04, -math.pi]), np.array([0.9, 0.9, 0.3, math.pi]),
                                   np.array([0.5, 0.5, 0.06, 1.5]), np.array([1.5, 1.5, 0.25, 4.0]),
                                   np.array([15.0, 15.0, 2.5, 40.0]))
        start = np.array(self._port.ready if inserted else (0.0, 0.0, self._port.retracted_depth, 0.0))
        self._path, self._t0 = None, 0.0
        self._hold = start
        self._instrument: str | None = instrument
        self._exchange = None
        self._closed, self._opening = True, 0.0
        self._clip_holds = list(clip_holds)
        self.grasp_takes = grasp_takes
        self._structures = dict(structures)
        self._clips: dict[str, list[float]] = {n: [] for n in self._structures}
        self._cuts: dict[str, list[float]] = {n: [] for n in self._structures}
        self._grasped: str | None = None
        self.intended: tuple[str, ...] = ()
        self.closings: list[tuple[float, str]] = []  # (time, instrument) of every jaw closing
        self.follows = 0
        self.halted = ""
        #: where the next clip or cut lands (set by the test: a fraction along the vessel)
        self.aim_s: float | None = None

    # -- the clock -----------------------------------------------------------------------------
    def advance(self, dt: float) -> None:
        was = self._opening
        spec = FAKE_INSTRUMENTS.get(self._instrument or "")
        if spec is not None:
            rate = dt / spec.close_time
            self._opening = max(0.0, self._opening - rate) if self._closed else min(1.0, self._opening + rate)
            if was > 0.1 >= self._opening and self.state()[0][2] > self._port.inside_depth:
                self._closing(spec)
            if self._grasped and self._opening > 0.5:
                self._grasped = None
        self.t += dt
        if self._exchange is not None and self.t >= self._exchange[1]:
            self._instrument, self._exchange = self._exchange[0], None

    def _closing(self, spec: InstrumentSpec) -> None:
        self.closings.append((self.t, spec.name))
        target = self.intended[0] if self.intended else None
        s = self.aim_s if self.aim_s is not None else self._jaw_place(spec, target)
        if spec.action == "clip" and target in self._clips:
            holds = self._clip_holds.pop(0) if self._clip_holds else True
            if holds:
                self._clips[target].append(s)
        elif spec.action == "cut" and target in self._cuts:
            self._cuts[target].append(s)
        elif spec.action == "grasp" and self.grasp_takes and target is not None:
            self._grasped = target

    def _jaw_place(self, spec: InstrumentSpec, target: str | None) -> float:
        """Where along ``target`` the middle of the jaws is (a fraction from its start)."""
        if target is None:
            return math.nan
        from skills.motion.rcm import tool_pose

        pose = tool_pose(self._port.point, self.state()[0])
        centre = pose[:3, 3] - 0.5 * spec.jaw_length * pose[:3, 2]
        tube = self._structures[target]
        a, b = np.asarray(tube.start, float), np.asarray(tube.end, float)
        return float(np.clip((centre - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0))

    # -- ToolRig ---------------------------------------------------------------------------------
    def time(self) -> float:
        return self.t

    def port(self) -> PortGeometry:
        return self._port

    def limits(self) -> JointLimits:
        return self._limits

    def state(self):
        if self._path is None:
            z = np.zeros(4)
            return self._hold.copy(), z, z.copy()
        q, v, a = self._path.at(min(self.t - self._t0, self._path.duration))
        return np.asarray(q, float), np.asarray(v, float), np.asarray(a, float)

    def follow(self, path) -> None:
        if self.halted:
            from skills.errors import MotionError

            raise MotionError(f"halted: {self.halted}")
        self._path, self._t0 = path, self.t
        self.follows += 1

    def fault(self) -> str:
        return self.halted

    def instrument(self) -> str | None:
        return self._instrument

    def instruments(self) -> Mapping[str, InstrumentSpec]:
        return dict(FAKE_INSTRUMENTS)

    def exchange(self, name: str) -> None:
        self._exchange = (name, self.t + self.exchange_time())
        self._instrument = None
        self._opening, self._closed = 0.0, True

    def exchange_time(self) -> float:
        return 1.0

    def set_jaws(self, closed: bool) -> None:
        self._closed = bool(closed)

    def jaw_opening(self) -> float:
        return self._opening

    def structure(self, name: str) -> Structure:
        return self._structures[name]

    def structures(self) -> tuple[str, ...]:
        return tuple(self._structures)

    def grasped(self) -> str | None:
        return self._grasped

    def clips(self, vessel: str) -> tuple[float, ...]:
        return tuple(sorted(self._clips[vessel]))

    def cuts(self, vessel: str) -> tuple[float, ...]:
        return tuple(self._cuts[vessel])

    def intend_contact(self, names: Iterable[str]) -> None:
        self.intended = tuple(names)

    # -- the test's hands -------------------------------------------------------------------------
    def put_clips(self, vessel: str, places: Iterable[float]) -> None:
        self._clips[vessel].extend(float(s) for s in places)

    def remove_clip(self, vessel: str) -> None:
        self._clips[vessel].pop()
