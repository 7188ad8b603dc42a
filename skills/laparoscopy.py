"""The laparoscopic tool arm's skills: insert and retract instruments, grasp and retract tissue,
clip vessels and cut between clips (seed 000 §2.5, Table 1).

The instrument passes through a trocar, a remote centre of motion: every motion is planned in
trocar coordinates ``(pitch, yaw, depth, roll)`` (:mod:`skills.motion.rcm`), jerk-limited with
ruckig, and handed to a :class:`ToolRig` — the arm holding the instrument, as the skills see it.
The rig maps each sample to joints (a scene does it with its arm's inverse kinematics at every
control step) and reports what the instrument did to the tissue: what the forceps hold, which
clips hold, where a vessel is cut.  Skills never see a robot's joints, so any arm that can keep a
shaft through a trocar runs them.

Safety (the rule of the protocol): :class:`Cut` refuses to close the scissors unless the vessel
holds at least :data:`PATIENT_CLIPS_NEEDED` clips on the patient's side of the cut and
:data:`SPECIMEN_CLIPS_NEEDED` on the specimen's side; it checks when it starts and again just
before the blades close.  (The scene checks the same rule on its own at every physics step.)

Positions along a vessel are fractions ``s`` in [0, 1] from its specimen end (at the kidney,
``s = 0``) to its patient end (``s = 1``).  ``Clip(vessel, "patient")`` puts a clip on the next
free place of :data:`CLIP_PLACES` on that side; a number places it there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Mapping, Protocol, runtime_checkable

import numpy as np

from skills.base import Skill, SkillResult
from skills.errors import ConfigurationError, MotionError
from skills.motion.joint import plan_stop, plan_through
from skills.motion.rcm import trocar_coordinates
from skills.robot import JointLimits

__all__ = ["InstrumentSpec", "Structure", "PortGeometry", "ToolRig", "CLIP_PLACES", "PATIENT_CLIPS_NEEDED",
           "SPECIMEN_CLIPS_NEEDED", "STANDOFF", "MAX_CLIP_ATTEMPTS", "clip_position", "cut_position",
           "cut_permitted", "InsertInstrument", "RetractInstrument", "GraspTissue", "RetractTissue", "Clip",
           "Cut", "ToolSkill"]

# --- the skills' own settings (one place) ------------------------------------------------------
#: Named clip places per side of a vessel (fractions from the specimen end), tried in order.
CLIP_PLACES: Mapping[str, tuple[float, ...]] = {"specimen": (0.30, 0.18), "patient": (0.65, 0.78, 0.90)}
#: Two clips stay on the patient's side of a cut, one on the specimen's (the safety rule).
PATIENT_CLIPS_NEEDED = 2
SPECIMEN_CLIPS_NEEDED = 1
#: A clip this close (fraction of the vessel) to a place occupies it.
PLACE_TAKEN = 0.05
#: The jaws wait this far [m] before the tissue (along the shaft) before the last, slow advance.
STANDOFF = 0.012
#: A clip that does not hold is retried this many times in all.
MAX_CLIP_ATTEMPTS = 3
#: RetractTissue pulls the grasped tissue back along the shaft by this much [m].
TISSUE_RETRACTION = 0.015
#: The forceps bite this deep [m] below the tissue's surface.
GRASP_BITE = 0.0015
#: Jaw open/closed thresholds (fraction of the full opening).
JAWS_OPEN, JAWS_CLOSED = 0.95, 0.05
#: The jaws take at most this long to open or close before the skill gives up [s].
JAW_TIMEOUT = 3.0
#: The final advance and the retreat move at this fraction of the rig's speed limits.
SLOW = 0.3


@dataclass(frozen=True)
class InstrumentSpec:
    """One laparoscopic instrument: what its jaws do and their size (SI units).

    ``action``: ``"grasp"`` (forceps), ``"clip"`` (clip applier) or ``"cut"`` (scissors);
    ``jaw_length``: from the hinge to the tip; ``jaw_opening``: the gap between the jaws' tips
    when fully open; ``close_time``: a full close (or open) takes this long.
    """

    name: str
    action: str
    jaw_length: float
    jaw_opening: float
    close_time: float


@dataclass(frozen=True)
class Structure:
    """A tubular structure (a vessel, the ureter) or organ as a capsule: the skills' anatomy model.

    ``start`` is the specimen's end (at the kidney), ``end`` the patient's; metres, world frame.
    """

    name: str
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    radius: float

    def point(self, s: float) -> np.ndarray:
        a, b = np.asarray(self.start, float), np.asarray(self.end, float)
        return a + float(s) * (b - a)

    @property
    def direction(self) -> np.ndarray:
        v = np.asarray(self.end, float) - np.asarray(self.start, float)
        return v / np.linalg.norm(v)


@dataclass(frozen=True)
class PortGeometry:
    """The trocar as the skills need it: its point, and the depths [m] that matter along the shaft.

    ``inside_depth``: the tip has passed the wall's inner face; ``retracted_depth``: the tip is
    out of the trocar (instruments are exchanged there); ``ready``: the trocar coordinates of the
    waiting pose inside (clear of the wall and the organs, pointing at the work).
    """

    point: tuple[float, float, float]
    inside_depth: float
    retracted_depth: float
    ready: tuple[float, float, float, float]


@runtime_checkable
class ToolRig(Protocol):
    """An arm holding a laparoscopic instrument through a trocar, as the tool skills see it."""

    def time(self) -> float: ...

    def port(self) -> PortGeometry: ...

    def limits(self) -> JointLimits:
        """Limits of the trocar coordinates (pitch, yaw [rad], depth [m], roll [rad])."""

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The commanded trocar coordinates, their velocity and acceleration now."""

    def follow(self, path) -> None:
        """Follow ``path`` (``.duration``, ``.at(t) -> (p, v, a)`` in trocar coordinates, t from now)."""

    def fault(self) -> str:
        """Why the arm stopped for good ("" while it may move): an emergency stop, the RCM lost, …"""

    def instrument(self) -> str | None:
        """The instrument mounted now (``None`` while it is being exchanged)."""

    def instruments(self) -> Mapping[str, InstrumentSpec]: ...

    def exchange(self, name: str) -> None:
        """Start exchanging the instrument (outside the trocar only); takes :meth:`exchange_time`."""

    def exchange_time(self) -> float: ...

    def set_jaws(self, closed: bool) -> None: ...

    def jaw_opening(self) -> float:
        """The jaws' opening now, as a fraction of the full opening (0 closed, 1 open)."""

    def structure(self, name: str) -> Structure: ...

    def structures(self) -> tuple[str, ...]: ...

    def grasped(self) -> str | None:
        """The tissue the forceps hold, as their jaws' sensor tells (``None``: nothing)."""

    def clips(self, vessel: str) -> tuple[float, ...]:
        """Where the clips that hold on ``vessel`` sit (fractions from its specimen end)."""

    def cuts(self, vessel: str) -> tuple[float, ...]:
        """Where ``vessel`` has been cut."""

    def intend_contact(self, names: Iterable[str]) -> None:
        """Declare which structures the instrument is meant to touch from now on (others are unintended)."""


# --------------------------------------------------------------------------- positions
def clip_position(position, taken: Iterable[float]) -> float:
    """The fraction along the vessel for ``position`` (``"patient"``, ``"specimen"`` or a number)."""
    taken = list(taken)
    if isinstance(position, str) and position.strip() in CLIP_PLACES:
        side = position.strip()
        for s in CLIP_PLACES[side]:
            if all(abs(s - t) > PLACE_TAKEN for t in taken):
                return s
        raise ConfigurationError(f"no free clip place left on the {side}'s side (places "
                                 f"{', '.join(f'{s:g}' for s in CLIP_PLACES[side])} are taken)")
    try:
        s = float(position)
    except (TypeError, ValueError):
        raise ConfigurationError(f"clip position must be 'patient', 'specimen' or a fraction in (0, 1), "
                                 f"got {position!r}") from None
    if not 0.0 < s < 1.0:
        raise ConfigurationError(f"clip position must be a fraction in (0, 1) along the vessel, got {s:g}")
    return s


def cut_position(clips: Iterable[float]) -> float | None:
    """Where to cut: midway between the innermost specimen-side and patient-side clips of the
    arrangement that leaves the most clips on the weaker side (``None`` without two clips)."""
    c = sorted(clips)
    best, score = None, -1
    for i in range(len(c) - 1):
        s = 0.5 * (c[i] + c[i + 1])
        specimen, patient = i + 1, len(c) - i - 1
        value = min(specimen / SPECIMEN_CLIPS_NEEDED, patient / PATIENT_CLIPS_NEEDED)
        if value > score:
            best, score = s, value
    return best


def cut_permitted(clips: Iterable[float], s_cut: float) -> tuple[bool, str]:
    """The safety rule for a cut at ``s_cut``: (permitted, the counts as a sentence)."""
    c = list(clips)
    patient = sum(1 for s in c if s > s_cut)
    specimen = sum(1 for s in c if s < s_cut)
    ok = patient >= PATIENT_CLIPS_NEEDED and specimen >= SPECIMEN_CLIPS_NEEDED
    return ok, (f"{patient} clip{'s' if patient != 1 else ''} on the patient's side and {specimen} on the "
                f"specimen's side (at least {PATIENT_CLIPS_NEEDED} and {SPECIMEN_CLIPS_NEEDED} needed)")


# --------------------------------------------------------------------------- the skills
class ToolSkill(Skill):
    """What every tool skill shares: a queue of steps (moves, jaw commands, waits), fault checks,
    and a smooth stop in trocar coordinates when cancelled."""

    def __init__(self, rig: ToolRig):
        self.rig = rig
        self._queue: list[tuple] = []
        self._current: tuple | None = None
        self._since = 0.0
        self._path_duration = 0.0

    # -- building blocks -------------------------------------------------------------------
    def _limits(self, slow: bool = False) -> JointLimits:
        lim = self.rig.limits()
        if not slow:
            return lim
        return JointLimits(lim.lower, lim.upper, lim.max_velocity * SLOW, lim.max_acceleration * SLOW,
                           lim.max_jerk * SLOW)

    def _plan(self, goal, slow: bool = False):
        p, v, a = self.rig.state()
        limits = self._limits(slow)
        goal = np.asarray(goal, dtype=float)
        if not limits.contains(goal, tol=1e-9):
            raise MotionError(f"trocar coordinates {np.round(goal, 4).tolist()} lie outside the instrument's range "
                              f"(pitch, yaw, depth, roll from {np.round(limits.lower, 3).tolist()} to "
                              f"{np.round(limits.upper, 3).tolist()})")
        v = np.clip(v, -limits.max_velocity, limits.max_velocity)
        a = np.clip(a, -limits.max_acceleration, limits.max_acceleration)
        return plan_through(np.vstack([p, goal]), limits, v_start=v, a_start=a, scales=(0.0,))

    def move(self, goal, slow: bool = False) -> None:
        self._queue.append(("move", np.asarray(goal, dtype=float), slow))

    def jaws(self, closed: bool) -> None:
        self._queue.append(("jaws", bool(closed)))

    def call(self, fn) -> None:
        """Run ``fn()`` when the queue reaches it; it may return a SkillResult to end the skill."""
        self._queue.append(("call", fn))

    def wait(self, seconds: float) -> None:
        self._queue.append(("wait", float(seconds)))

    def approach(self, goal, standoff_depth: float) -> None:
        """Reach ``goal`` without sweeping the tip through tissue: back out to the ready depth if the
        shaft must turn, turn there, come in to ``standoff_depth``, then advance slowly."""
        ready_depth = self.rig.port().ready[2]
        here = self.rig.state()[0] if self._current is None and not self._queue else self._planned_end()
        turn = abs(goal[0] - here[0]) + abs(goal[1] - here[1]) + abs(goal[3] - here[3]) > 1e-3
        if turn and here[2] > ready_depth + 1e-4:
            self.move([here[0], here[1], ready_depth, here[3]])
        depth = min(here[2], ready_depth) if turn else here[2]
        if turn:
            self.move([goal[0], goal[1], depth, goal[3]])
        if standoff_depth > depth + 1e-4:
            self.move([goal[0], goal[1], standoff_depth, goal[3]])
        self.move(goal, slow=True)

    def _withdraw(self, here) -> None:
        """Let go of any tissue (open, back off along the shaft) and close the jaws to pass the trocar.

        The clip applier stays open: closing it fires a clip (its empty jaws are taken to fold
        into the shaft's diameter, a simplification)."""
        if self.rig.grasped() is not None:
            self.jaws(False)
            self.move([here[0], here[1], max(here[2] - STANDOFF, self.rig.port().inside_depth), here[3]], slow=True)
        spec = self.rig.instruments().get(self.rig.instrument() or "")
        if spec is not None and spec.action != "clip":  # closing the clip applier would fire a clip
            self.jaws(True)

    def _planned_end(self) -> np.ndarray:
        for item in reversed(self._queue):
            if item[0] == "move":
                return item[1]
        return self.rig.state()[0]

    # -- checks --------------------------------------------------------------------------------
    def need_instrument(self, action: str) -> InstrumentSpec:
        name = self.rig.instrument()
        specs = self.rig.instruments()
        if name is None:
            raise ConfigurationError(f"{self.name}: no instrument is mounted (an exchange is under way)")
        spec = specs[name]
        if spec.action != action:
            wanted = next((s.name for s in specs.values() if s.action == action), action)
            raise ConfigurationError(f"{self.name} needs the {wanted}, but the {name} is mounted")
        if self.rig.state()[0][2] < self.rig.port().inside_depth:
            raise ConfigurationError(f"{self.name}: the {name} is not inserted (insert it first)")
        return spec

    def structure(self, name: str) -> "Structure":
        if not isinstance(name, str) or name not in self.rig.structures():
            raise ConfigurationError(f"unknown structure {name!r}: choose one of {', '.join(self.rig.structures())}")
        return self.rig.structure(name)

    def aim(self, target_point, jaw_axis=None) -> np.ndarray:
        """Trocar coordinates that put the tip at ``target_point`` with the jaws opening along ``jaw_axis``."""
        return trocar_coordinates(self.rig.port().point, target_point, jaw_axis)

    def across(self, vessel: Structure, s: float, jaw_length: float) -> tuple[np.ndarray, float]:
        """Coordinates that put the middle of the jaws on the vessel's axis at ``s``, the jaws across
        it; and the standoff depth (the jaws' tips just short of the vessel)."""
        c = np.asarray(self.rig.port().point, float)
        p = vessel.point(s)
        d = (p - c) / np.linalg.norm(p - c)
        axis = np.cross(d, vessel.direction)  # closing across the vessel: perpendicular to it and the shaft
        n = float(np.linalg.norm(axis))
        if n < 1e-6:
            raise ConfigurationError(f"the shaft runs along {vessel.name}: its jaws cannot close across it")
        goal = self.aim(p + 0.5 * jaw_length * d, axis / n)
        standoff = float(np.linalg.norm(p - c)) - vessel.radius - STANDOFF
        return goal, standoff

    # -- life ----------------------------------------------------------------------------------
    def step(self) -> SkillResult:
        fault = self.rig.fault()
        if fault:
            return SkillResult.failure(fault)
        now = self.rig.time()
        while True:
            if self._current is None:
                if not self._queue:
                    return self.finish()
                self._current = self._queue.pop(0)
                self._since = now
                kind = self._current[0]
                try:
                    if kind == "move":
                        path = self._plan(self._current[1], self._current[2])
                        self.rig.follow(path)
                        self._path_duration = float(path.duration)
                    elif kind == "jaws":
                        self.rig.set_jaws(self._current[1])
                    elif kind == "call":
                        out = self._current[1]()
                        self._current = None
                        if isinstance(out, SkillResult):
                            return out
                        continue
                except MotionError as exc:
                    self._queue.clear()
                    return SkillResult.failure(f"{self.name}: no trocar motion there: {exc}")
            kind = self._current[0]
            elapsed = now - self._since
            if kind == "move":
                if elapsed + 1e-9 < self._path_duration:
                    return SkillResult.running(self.doing())
            elif kind == "jaws":
                opening = self.rig.jaw_opening()
                done = opening <= JAWS_CLOSED if self._current[1] else opening >= JAWS_OPEN
                if not done:
                    if elapsed > JAW_TIMEOUT:
                        return SkillResult.failure(f"{self.name}: the jaws did not "
                                                   f"{'close' if self._current[1] else 'open'} in {JAW_TIMEOUT:g} s")
                    return SkillResult.running(self.doing())
            elif kind == "wait":
                if elapsed + 1e-9 < self._current[1]:
                    return SkillResult.running(self.doing())
            self._current = None

    def doing(self) -> str:
        return f"{self.name}: {self._current[0] if self._current else 'starting'}"

    def finish(self) -> SkillResult:
        return SkillResult.success(None, f"{self.name} done")

    def cancel(self) -> None:
        """Brake smoothly in trocar coordinates (the shaft stays in the trocar)."""
        self._queue.clear()
        self._current = None
        if self.rig.fault():
            return
        p, v, a = self.rig.state()
        if np.linalg.norm(v) > 1e-9 or np.linalg.norm(a) > 1e-9:
            lim = self.rig.limits()
            self.rig.follow(plan_stop(p, np.clip(v, -lim.max_velocity, lim.max_velocity),
                                      np.clip(a, -lim.max_acceleration, lim.max_acceleration), lim))
        self.rig.intend_contact(())


class InsertInstrument(ToolSkill):
    """Bring ``instrument`` in through the trocar to the ready pose; a tool change if another is in.

    A tool change releases any tissue, retracts the mounted instrument out of the trocar along
    its shaft, exchanges it outside and inserts the next along the ready axis.  SUCCESS (value:
    the instrument's name) once it waits at the ready pose; at once if it is already inserted.
    """

    name = "InsertInstrument"

    def __init__(self, rig: ToolRig, instrument: str):
        super().__init__(rig)
        if instrument not in rig.instruments():
            raise ConfigurationError(f"unknown instrument {instrument!r}: choose one of "
                                     f"{', '.join(rig.instruments())}")
        self.instrument = instrument
        #: True once started if it moves an instrument in (False: it was in already)
        self.inserted_now = False

    def start(self) -> None:
        port = self.rig.port()
        here = self.rig.state()[0]
        inside = here[2] >= port.inside_depth
        self.inserted_now = not (self.rig.instrument() == self.instrument and inside)
        if not self.inserted_now:
            return  # already in: nothing to do
        ready = np.array(port.ready, dtype=float)
        self.rig.intend_contact(())
        if self.rig.instrument() != self.instrument:
            if here[2] > port.retracted_depth + 1e-6:
                self._withdraw(here)
                self.move([here[0], here[1], port.retracted_depth, here[3]])
            self.call(lambda: self.rig.exchange(self.instrument))
            self.wait(self.rig.exchange_time())
        self.move([ready[0], ready[1], port.retracted_depth, ready[3]])
        self.jaws(True)  # closed jaws pass the trocar
        self.move(ready)

    def doing(self) -> str:
        kind = self._current[0] if self._current else ""
        return {"wait": f"exchanging for the {self.instrument} outside the trocar",
                "move": f"moving the {self.rig.instrument() or 'instrument'} through the trocar"}.get(
                    kind, f"inserting the {self.instrument}")

    def finish(self) -> SkillResult:
        return SkillResult.success(self.instrument, f"the {self.instrument} is inserted")


class RetractInstrument(ToolSkill):
    """Pull the instrument out of the trocar along its shaft (releasing any tissue first)."""

    name = "RetractInstrument"

    def start(self) -> None:
        port = self.rig.port()
        here = self.rig.state()[0]
        self.rig.intend_contact(())
        if here[2] > port.retracted_depth + 1e-6:
            self._withdraw(here)
            self.move([here[0], here[1], port.retracted_depth, here[3]])

    def finish(self) -> SkillResult:
        return SkillResult.success(self.rig.instrument(), f"the {self.rig.instrument()} is out of the trocar")


class GraspTissue(ToolSkill):
    """Grasp ``target`` (a structure's name) with the forceps at the middle of its upper surface."""

    name = "GraspTissue"

    def __init__(self, rig: ToolRig, target: str):
        super().__init__(rig)
        self.target = target

    def start(self) -> None:
        self.need_instrument("grasp")
        tissue = self.structure(self.target)
        point = tissue.point(0.5) + np.array([0.0, 0.0, tissue.radius - GRASP_BITE])
        goal = self.aim(point)
        goal[3] = self.rig.state()[0][3]
        standoff = goal[2] - STANDOFF
        self.approach(goal, standoff)
        last = self._queue.pop()  # the slow advance: jaws open and the contact declared before it
        self.jaws(False)
        self.call(lambda: self.rig.intend_contact((self.target,)))
        self._queue.append(last)
        self.jaws(True)
        self.call(self._check)

    def _check(self):
        held = self.rig.grasped()
        if held != self.target:
            return SkillResult.failure(f"GraspTissue: the forceps closed on {held or 'nothing'}, not on the {self.target}")
        return None

    def finish(self) -> SkillResult:
        return SkillResult.success(self.target, f"holding the {self.target}")


class RetractTissue(ToolSkill):
    """Pull the tissue the forceps hold back along the shaft by :data:`TISSUE_RETRACTION` and hold it."""

    name = "RetractTissue"

    def start(self) -> None:
        self.need_instrument("grasp")
        held = self.rig.grasped()
        if held is None:
            raise ConfigurationError("RetractTissue: the forceps hold no tissue (grasp it first)")
        self.held = held
        here = self.rig.state()[0]
        self.move([here[0], here[1], here[2] - TISSUE_RETRACTION, here[3]], slow=True)
        self.call(self._check)

    def _check(self):
        if self.rig.grasped() != self.held:
            return SkillResult.failure(f"RetractTissue: the {self.held} slipped from the forceps")
        return None

    def finish(self) -> SkillResult:
        return SkillResult.success(self.held, f"holding the {self.held} retracted")


class Clip(ToolSkill):
    """Put a clip across ``vessel`` at ``position`` with the clip applier; retry one that does not hold.

    The jaws come in across the vessel (the vessel in the middle of the jaws, their opening
    axis perpendicular to it and to the shaft), close, and the skill looks whether a new clip holds
    there.  If not, it backs off to the standoff and tries again, :data:`MAX_CLIP_ATTEMPTS` in all.
    SUCCESS (value: the clip's place ``s``) once a clip holds; it ends at the standoff.
    """

    name = "Clip"

    def __init__(self, rig: ToolRig, vessel: str, position="patient"):
        super().__init__(rig)
        self.vessel_name, self.position = vessel, position
        self.attempts = 0
        self.s = math.nan

    def start(self) -> None:
        spec = self.need_instrument("clip")
        self.vessel = self.structure(self.vessel_name)
        if self.rig.cuts(self.vessel_name):
            raise ConfigurationError(f"Clip: {self.vessel_name} is already cut")
        self.s = clip_position(self.position, self.rig.clips(self.vessel_name))
        self.goal, self.standoff = self.across(self.vessel, self.s, spec.jaw_length)
        self._attempt()

    def _attempt(self) -> None:
        self.attempts += 1
        self._before = len(self.rig.clips(self.vessel_name))
        self.approach(self.goal, self.standoff)
        last = self._queue.pop()
        self.jaws(False)
        self.call(lambda: self.rig.intend_contact((self.vessel_name,)))
        self._queue.append(last)
        self.jaws(True)
        self.jaws(False)
        self.move([self.goal[0], self.goal[1], self.standoff, self.goal[3]], slow=True)
        self.call(self._check)

    def _check(self):
        self.rig.intend_contact(())
        held = [s for s in self.rig.clips(self.vessel_name) if abs(s - self.s) <= PLACE_TAKEN]
        if len(self.rig.clips(self.vessel_name)) > self._before and held:
            self.s = held[-1]
            return None
        if self.attempts >= MAX_CLIP_ATTEMPTS:
            return SkillResult.failure(f"Clip: no clip held on {self.vessel_name} at {self.s:.2f} after "
                                       f"{self.attempts} attempts")
        self._attempt()
        return None

    def doing(self) -> str:
        return f"clipping {self.vessel_name} at {self.s:.2f} (attempt {self.attempts})"

    def finish(self) -> SkillResult:
        return SkillResult.success(self.s, f"a clip holds on {self.vessel_name} at {self.s:.2f}"
                                   + (f" (attempt {self.attempts})" if self.attempts > 1 else ""))


class Cut(ToolSkill):
    """Cut ``vessel`` with the scissors between its clips — only if the safety rule allows it.

    The cut goes midway between the specimen-side and patient-side clips; the rule
    (:func:`cut_permitted`) is checked when the skill starts and again just before the blades
    close.  SUCCESS (value: where it was cut) once the vessel is cut; it ends at the standoff.
    """

    name = "Cut"

    def __init__(self, rig: ToolRig, vessel: str):
        super().__init__(rig)
        self.vessel_name = vessel
        self.s = math.nan

    def _rule(self) -> str:
        clips = self.rig.clips(self.vessel_name)
        s = cut_position(clips)
        if s is None:
            return (f"refusing to cut {self.vessel_name}: it holds {len(clips)} clip{'s' if len(clips) != 1 else ''} "
                    f"(at least {PATIENT_CLIPS_NEEDED} on the patient's side and {SPECIMEN_CLIPS_NEEDED} on the "
                    "specimen's side needed)")
        ok, counts = cut_permitted(clips, s)
        if not ok:
            return f"refusing to cut {self.vessel_name}: {counts}"
        if abs(s - self.s) > 1e-9 and not math.isnan(self.s):
            return f"refusing to cut {self.vessel_name}: its clips moved since the cut was aimed"
        self.s = s
        return ""

    def start(self) -> None:
        spec = self.need_instrument("cut")
        self.vessel = self.structure(self.vessel_name)
        if self.rig.cuts(self.vessel_name):
            raise ConfigurationError(f"Cut: {self.vessel_name} is already cut")
        problem = self._rule()
        if problem:
            raise ConfigurationError(problem)
        self.goal, self.standoff = self.across(self.vessel, self.s, spec.jaw_length)
        self.approach(self.goal, self.standoff)
        last = self._queue.pop()
        self.jaws(False)
        self.call(lambda: self.rig.intend_contact((self.vessel_name,)))
        self._queue.append(last)
        self.call(self._check_rule)  # again, just before the blades close
        self.jaws(True)
        self.jaws(False)
        self.move([self.goal[0], self.goal[1], self.standoff, self.goal[3]], slow=True)
        self.call(self._check_cut)

    def _check_rule(self):
        problem = self._rule()
        if problem:
            self._queue.clear()
            self.jaws(False)
            self.move([self.goal[0], self.goal[1], self.standoff, self.goal[3]], slow=True)
            self.call(lambda: SkillResult.failure(problem))
        return None

    def _check_cut(self):
        self.rig.intend_contact(())
        if not self.rig.cuts(self.vessel_name):
            return SkillResult.failure(f"Cut: the scissors closed but {self.vessel_name} is not cut")
        return None

    def doing(self) -> str:
        return f"cutting {self.vessel_name} at {self.s:.2f}"

    def finish(self) -> SkillResult:
        return SkillResult.success(self.s, f"{self.vessel_name} cut at {self.s:.2f} between its clips")
