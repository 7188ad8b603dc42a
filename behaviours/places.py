"""Places on the table as targets: the marked pads and a free spot, for ``R x on pad:A`` / ``R x on table``.

A target of TL and R is a :class:`~skills.perception.CubeEstimate`; a place is given to them as a
*virtual cube sunk into the table* (its centre half a cube below the top), so that "one cube above
it" is a cube standing on the table there, and TL, R, ``On`` and ``AtLevel`` treat a place exactly
as the level-0 base of a tower.

* :class:`LocatePad` — writes pad ``pad``'s place from the bench's map (:data:`skills.workcell.PADS`:
  pads are fixtures whose positions are calibrated once, as a real cell's marked places are).
* :class:`FindFreeSpot` — picks a spot of the table clear of every cube the tree has seen (the
  ``/cubes/*`` estimates) and of the pads, for a cube to be set down on the table.

Life: no set-up; ``update`` answers in one tick; FAILURE says why (unknown pad, no free spot).
Blackboard: places live under ``/places`` (``{places/pad_A}``, ``{places/table_red}``).
"""

from __future__ import annotations

import math

import numpy as np
import py_trees
from py_trees.common import Status
from py_trees.ports import PortInformation

from skills.perception import CUBE_SIZE, CubeEstimate
from skills.workcell import PADS, pad_target

from .ports import PortSpecMixin
from .registry import NodeKind, register
from .skill_behaviour import CUBES_NAMESPACE

__all__ = ["LocatePad", "FindFreeSpot", "PLACES_NAMESPACE", "place_estimate", "FREE_SPOT_RADIUS",
           "FREE_SPOT_BEARING", "FREE_SPOT_CLEARANCE"]

PLACES_NAMESPACE = "/places"
#: Where a free spot is looked for: radius from the base axis [m], bearing [rad], and how far it
#: must stay from every cube seen and every pad [m].
FREE_SPOT_RADIUS = (0.20, 0.28)
FREE_SPOT_BEARING = (-math.radians(90.0), math.radians(90.0))
FREE_SPOT_CLEARANCE = 0.10


def place_estimate(name: str, xy, time: float = 0.0) -> CubeEstimate:
    """A place at ``xy`` as a target estimate: a virtual cube whose top face is the table top."""
    return CubeEstimate(name, np.array([float(xy[0]), float(xy[1]), -CUBE_SIZE / 2.0]), 0.0, "map", time, 0)


def _estimate_port(what: str) -> PortInformation:
    return PortInformation(data_type=CubeEstimate, description=what)


class LocatePad(PortSpecMixin, py_trees.behaviour.Behaviour):
    """Write the place of pad ``pad`` (a letter) from the bench's map; FAILURE for an unknown pad."""

    INPUT_PORTS = {"pad": PortInformation(data_type=str, description="the pad's letter, e.g. A")}
    OUTPUT_PORTS = {"place": _estimate_port("the pad as a target (a virtual cube sunk into the table)")}

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name or "LocatePad", behaviour_class_name=behaviour_class_name)

    def update(self) -> Status:
        letter = str(self.get_input("pad")).upper()
        if letter not in PADS:
            self.feedback_message = f"no pad {letter!r} on this bench (pads: {', '.join(sorted(PADS))})"
            return Status.FAILURE
        self._set_output("place", place_estimate(pad_target(letter), PADS[letter]))
        self.feedback_message = f"pad {letter} at ({PADS[letter][0]:.2f}, {PADS[letter][1]:.2f}) m"
        return Status.SUCCESS


class FindFreeSpot(PortSpecMixin, py_trees.behaviour.Behaviour):
    """Choose where on the table ``cube`` may be set down: the spot farthest from every cube seen.

    The spot is kept once chosen (a retry sets the cube down at the same spot) unless a cube
    seen since stands too close to it.  Candidates lie on a 2 cm grid of the reachable sector;
    FAILURE when none keeps ``FREE_SPOT_CLEARANCE`` from every other cube and every pad.
    """

    INPUT_PORTS = {"cube": PortInformation(data_type=str, description="colour of the cube to set down")}
    OUTPUT_PORTS = {"spot": _estimate_port("the free spot as a target (a virtual cube sunk into the table)")}

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name or "FindFreeSpot", behaviour_class_name=behaviour_class_name)

    @staticmethod
    def _obstacles(cube: str) -> list[np.ndarray]:
        storage = py_trees.blackboard.Blackboard.storage
        out = [np.asarray(xy, dtype=float) for xy in PADS.values()]
        for key, value in storage.items():
            if key.startswith(CUBES_NAMESPACE + "/") and isinstance(value, CubeEstimate) and value.colour != cube:
                out.append(np.asarray(value.position[:2], dtype=float))
        return out

    def update(self) -> Status:
        cube = str(self.get_input("cube"))
        obstacles = self._obstacles(cube)
        try:
            previous = self.get_last_output("spot")
        except Exception:  # noqa: BLE001 - py_trees raises NoDataAvailable or KeyError before a first write
            previous = None
        if isinstance(previous, CubeEstimate) and all(
                np.linalg.norm(previous.position[:2] - o) >= FREE_SPOT_CLEARANCE for o in obstacles):
            self.feedback_message = f"{cube} goes where chosen before"
            return Status.SUCCESS
        best, best_gap = None, -1.0
        for r in np.arange(FREE_SPOT_RADIUS[0], FREE_SPOT_RADIUS[1] + 1e-9, 0.02):
            for b in np.arange(FREE_SPOT_BEARING[0], FREE_SPOT_BEARING[1] + 1e-9, 0.02 / r):
                xy = np.array([r * math.cos(b), r * math.sin(b)])
                gap = min((float(np.linalg.norm(xy - o)) for o in obstacles), default=np.inf)
                if gap > best_gap:
                    best, best_gap = xy, gap
        if best is None or best_gap < FREE_SPOT_CLEARANCE:
            self.feedback_message = (f"no free spot for {cube}: the best is {best_gap * 100:.0f} cm from a cube or "
                                     f"pad, {FREE_SPOT_CLEARANCE * 100:.0f} cm needed")
            return Status.FAILURE
        self._set_output("spot", place_estimate("table", best))
        self.feedback_message = f"{cube} goes to ({best[0]:.2f}, {best[1]:.2f}) m, {best_gap * 100:.0f} cm clear"
        return Status.SUCCESS


for _behaviour in (LocatePad, FindFreeSpot):
    register(_behaviour, kind=NodeKind.ACTION)
