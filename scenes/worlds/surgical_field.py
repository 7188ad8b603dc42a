"""The patient's side of the tool arm: what the instrument does to the tissue, judged at every physics step.

:class:`SurgicalField` is told, once per physics step, where the instrument's tip is (the pose the
physics measured), which instrument is mounted and how far its jaws are open.  From that alone —
never from what a skill believes — it decides

* **grasps**: the forceps' jaws close with a structure's surface within reach of the tip;
* **clips**: the clip applier's jaws close; the clip holds only if a vessel lies fully inside the
  jaws and roughly perpendicular to them (:data:`scenes.robots.instruments.CLIP_TOLERANCES`), else
  it falls into the cavity (a *dropped* clip, which the skill sees as no new clip);
* **cuts**: the scissors close across a vessel; the safety rule (at least two clips on the
  patient's side and one on the specimen's) is checked at that moment, and again for every cut
  vessel at every step (a clip lost after the cut breaks it too);
* **contacts**: the shaft's part inside the cavity (a capsule of the shaft's radius) against the
  hilum's structures, the kidney, the bowel loops and the floor.  Each contact that begins is
  counted; it is *unintended* unless the running skill declared that structure
  (``intend_contact``).

Simplifications (documented): tissue does not move or deform (a grasped or retracted structure
stays where it is drawn), the jaws' own width is not part of the contact capsule, clips are drawn
as small boxes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Mapping

import numpy as np
import pybullet as p

from scenes.robots.instruments import CLIP_TOLERANCES, SHAFT_DIAMETER, ClipTolerances
from skills.laparoscopy import InstrumentSpec, Structure, cut_permitted

__all__ = ["SurgicalField", "ContactEvent", "jaw_capture", "segment_distance", "segment_distances"]

#: The jaws count as closed (a clip fires, the blades meet, the forceps hold) below this opening.
FIRE_OPENING = 0.15
#: The forceps let go above this opening.
RELEASE_OPENING = 0.5


@dataclass(frozen=True)
class ContactEvent:
    """A contact of the shaft with a structure that began at ``time``; ``intended`` by the skill or not."""

    time: float
    body: str
    intended: bool
    instrument: str | None


def segment_distances(p0: np.ndarray, p1: np.ndarray, a: np.ndarray, b: np.ndarray,
                      d2: np.ndarray | None = None, ee: np.ndarray | None = None) -> np.ndarray:
    """Shortest distances between the segment ``p0 → p1`` and each segment ``a[i] → b[i]`` (N, 3).

    ``d2 = b - a`` and ``ee = |d2|²`` may be passed precomputed (fixed obstacles).
    """
    d1 = p1 - p0
    if d2 is None:
        d2 = b - a
        ee = np.einsum("ij,ij->i", d2, d2)
    r = p0 - a
    aa = float(d1 @ d1)
    ff = np.einsum("ij,ij->i", d2, r)
    cc = r @ d1
    bb = d2 @ d1
    denom = aa * ee - bb * bb
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-12, np.clip((bb * ff - cc * ee) / denom, 0.0, 1.0), 0.0)
        t = np.where(ee > 1e-12, (bb * s + ff) / ee, 0.0)
        s = np.where(t < 0.0, np.clip(-cc / aa, 0.0, 1.0), np.where(t > 1.0, np.clip((bb - cc) / aa, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    diff = (p0 + s[:, None] * d1) - (a + t[:, None] * d2)
    return np.sqrt(np.einsum("ij,ij->i", diff, diff))


def segment_distance(p0, p1, a, d2, ee: float) -> float:
    """:func:`segment_distances` for one segment ``a → a + d2`` (``ee = |d2|²``), all in plain floats:
    the same formulas, for the tissue judge's few fixed capsules at every physics step (numpy's
    per-call overhead on 3-vectors was most of its cost)."""
    d1 = (p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2])
    r = (p0[0] - a[0], p0[1] - a[1], p0[2] - a[2])
    aa = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]
    ff = d2[0] * r[0] + d2[1] * r[1] + d2[2] * r[2]
    cc = r[0] * d1[0] + r[1] * d1[1] + r[2] * d1[2]
    bb = d2[0] * d1[0] + d2[1] * d1[1] + d2[2] * d1[2]
    denom = aa * ee - bb * bb
    s = min(max((bb * ff - cc * ee) / denom, 0.0), 1.0) if denom > 1e-12 else 0.0
    t = (bb * s + ff) / ee if ee > 1e-12 else 0.0
    if t < 0.0:
        s = min(max(-cc / aa, 0.0), 1.0)
    elif t > 1.0:
        s = min(max((bb - cc) / aa, 0.0), 1.0)
    t = min(max(t, 0.0), 1.0)
    x, y, z = (p0[0] + s * d1[0] - a[0] - t * d2[0], p0[1] + s * d1[1] - a[1] - t * d2[1],
               p0[2] + s * d1[2] - a[2] - t * d2[2])
    return math.sqrt(x * x + y * y + z * z)


def jaw_capture(rotation: np.ndarray, tip: np.ndarray, spec: InstrumentSpec, tube: Structure, min_alignment: float,
                margin: float) -> tuple[bool, float, str]:
    """Does ``tube`` lie fully inside the open jaws (``rotation``: instrument frame; ``tip``: its tip)?

    Returns (inside, the place ``s`` along the tube where the jaws' axis crosses it, why not).
    """
    z, y = rotation[:, 2], rotation[:, 1]
    a = np.asarray(tube.start, float)
    ab = np.asarray(tube.end, float) - a
    length = float(np.linalg.norm(ab))
    u = ab / length
    alignment = abs(float(u @ y))
    b = float(z @ u)
    w0 = tip - a
    d, e = float(z @ w0), float(u @ w0)
    denom = 1.0 - b * b
    if denom < 1e-9:
        return False, math.nan, "runs along the shaft"
    mu = (b * e - d) / denom  # along the jaws' axis from the tip (negative: behind it)
    lam = (e - b * d) / denom  # along the tube from its start
    s = lam / length
    offset = float(np.linalg.norm(tip + mu * z - (a + lam * u)))
    r = tube.radius
    if not 0.0 <= s <= 1.0:
        return False, s, "the jaws are not on it"
    if alignment < min_alignment:
        return False, s, f"tilted {math.degrees(math.acos(min(1.0, alignment))):.0f} deg from across the jaws"
    if not (-spec.jaw_length + r + margin <= mu <= -(r + margin)):
        return False, s, "not fully between hinge and tip"
    if offset > spec.jaw_opening / 2 - r - margin or 2 * r + 2 * margin > spec.jaw_opening:
        return False, s, "not within the jaws' gap"
    return True, s, ""


@dataclass
class _ClipMark:
    s: float
    time: float
    body: int = -1


class SurgicalField:
    """Tissue, clips, cuts and contacts (see the module docstring).

    Parameters
    ----------
    world:
        The world (for drawing clips); ``None`` draws nothing.
    structures:
        Every structure the instrument may touch, by name (capsules); ``vessels`` names those that
        take clips and cuts.
    spheres:
        Further obstacles as ``(name, centre, radius)`` (bowel loops).
    floor_z:
        The tissue floor's height [m].
    """

    def __init__(self, world, structures: Mapping[str, Structure], vessels: Iterable[str],
                 spheres: Iterable[tuple[str, tuple[float, float, float], float]] = (), floor_z: float = 0.0,
                 tolerances: ClipTolerances = CLIP_TOLERANCES):
        self.world = world
        self.structures = dict(structures)
        self.vessels = tuple(vessels)
        self.tol = tolerances
        self.floor_z = float(floor_z)
        names = list(self.structures)
        self._a = np.array([self.structures[n].start for n in names], dtype=float)
        self._b = np.array([self.structures[n].end for n in names], dtype=float)
        self._r = np.array([self.structures[n].radius for n in names], dtype=float)
        self._d2 = self._b - self._a
        self._ee = np.einsum("ij,ij->i", self._d2, self._d2)
        spheres = list(spheres)
        self._sphere_names = [n for n, _, _ in spheres]
        self._sc = np.array([c for _, c, _ in spheres], dtype=float).reshape(-1, 3)
        self._sr = np.array([r for _, _, r in spheres], dtype=float)
        #: nothing reaches above this height [m]: a shaft whose lowest point is higher touches nothing
        self._top = max([float(np.max(self._a[:, 2] + self._r)) if len(names) else -np.inf,
                         float(np.max(self._b[:, 2] + self._r)) if len(names) else -np.inf,
                         float(np.max(self._sc[:, 2] + self._sr)) if len(spheres) else -np.inf, self.floor_z])
        # the same obstacles as floats, for the per-step contact test (segment_distance)
        self._capsules = [(n, tuple(self._a[i].tolist()), tuple(self._d2[i].tolist()), float(self._ee[i]),
                           float(self._r[i])) for i, n in enumerate(names)]
        self._spheres = [(n, tuple(self._sc[i].tolist()), float(self._sr[i])) for i, n in enumerate(self._sphere_names)]
        self._touching: set[str] = set()
        self.intended: frozenset[str] = frozenset()
        self.contacts: list[ContactEvent] = []
        self.clips: dict[str, list[_ClipMark]] = {v: [] for v in self.vessels}
        self.cuts: dict[str, list[float]] = {v: [] for v in self.vessels}
        self.clips_fired = 0
        self.clips_dropped = 0
        self.log: list[tuple[float, str]] = []  # (time, what happened), for the run's report
        self.unsafe_cuts: list[tuple[float, str, str]] = []
        self.breaches: set[tuple[str, float]] = set()  # cut places whose clips stopped meeting the rule
        self.grasped: str | None = None
        self._opening_before: float | None = None  # none before the first step: no phantom closing
        self._fail_next_clip = False

    # -- what skills and the scene ask -----------------------------------------------------------
    def held_clips(self, vessel: str) -> tuple[float, ...]:
        return tuple(sorted(m.s for m in self.clips[vessel]))

    def intend(self, names: Iterable[str]) -> None:
        self.intended = frozenset(names)

    @property
    def unintended_contacts(self) -> int:
        return sum(1 for c in self.contacts if not c.intended)

    # -- faults ---------------------------------------------------------------------------------
    def drop_clip(self, vessel: str | None = None, time: float = 0.0) -> str:
        """The fault "clip dropped": the latest clip (on ``vessel``) comes off; with none on, the next
        clip fired will not hold.  Returns what happened."""
        marks = [(m.time, v, m) for v, ms in self.clips.items() for m in ms if vessel in (None, v)]
        if not marks:
            self._fail_next_clip = True
            return "no clip on yet: the next clip fired will slip off"
        _, v, mark = max(marks, key=lambda x: x[0])
        self.clips[v].remove(mark)
        self.clips_dropped += 1
        if mark.body >= 0 and self.world is not None:
            p.removeBody(mark.body, physicsClientId=self.world.client)
        self.log.append((time, f"clip dropped off {v} at {mark.s:.2f}"))
        return f"the clip on {v} at {mark.s:.2f} came off"

    # -- the per-step judgement ------------------------------------------------------------------
    def step(self, time: float, spec: InstrumentSpec | None, rotation: np.ndarray, tip: np.ndarray,
             inside_length: float, opening: float) -> None:
        """One physics step: contacts, and what closing jaws do (see the module docstring)."""
        if inside_length > 0.0:
            self._contacts(time, spec, rotation[:, 2], tip, inside_length)
        elif self._touching:
            self._touching.clear()
        if spec is not None:
            closing = (self._opening_before is not None and self._opening_before > FIRE_OPENING >= opening
                       and inside_length > 0.0)
            if closing:
                if spec.action == "clip":
                    self._fire_clip(time, spec, rotation, tip)
                elif spec.action == "cut":
                    self._close_blades(time, spec, rotation, tip)
                elif spec.action == "grasp":
                    self._close_forceps(time, tip)
            if self.grasped is not None and (opening > RELEASE_OPENING or spec.action != "grasp"):
                self.log.append((time, f"released the {self.grasped}"))
                self.grasped = None
        self._opening_before = opening
        self._check_rule(time)

    def _contacts(self, time, spec, axis, tip, inside_length) -> None:
        tx, ty, tz = (float(v) for v in tip)
        ax, ay, az = (float(v) for v in axis)
        back = (tx - inside_length * ax, ty - inside_length * ay, tz - inside_length * az)
        radius = SHAFT_DIAMETER / 2
        touching = set()
        if min(tz, back[2]) - radius > self._top:  # above everything: no contact possible
            if self._touching:
                self._touching = touching
            return
        tip_ = (tx, ty, tz)
        for name, a, d2, ee, r in self._capsules:
            if segment_distance(tip_, back, a, d2, ee) - r - radius < 0.0:
                touching.add(name)
        if self._spheres:
            d1 = (back[0] - tx, back[1] - ty, back[2] - tz)
            length2 = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]
            for name, (cx, cy, cz), r in self._spheres:
                t = min(max(((cx - tx) * d1[0] + (cy - ty) * d1[1] + (cz - tz) * d1[2]) / length2, 0.0), 1.0)
                x, y, z = cx - (tx + t * d1[0]), cy - (ty + t * d1[1]), cz - (tz + t * d1[2])
                if math.sqrt(x * x + y * y + z * z) - r - radius < 0.0:
                    touching.add(name)
        if min(tz, back[2]) - radius < self.floor_z:
            touching.add("floor")
        for body in touching - self._touching:
            self.contacts.append(ContactEvent(time, body, body in self.intended, spec.name if spec else None))
        self._touching = touching

    def _fire_clip(self, time, spec, rotation, tip) -> None:
        self.clips_fired += 1
        why = []
        for v in self.vessels:
            if self.cuts[v]:
                continue
            inside, s, reason = jaw_capture(rotation, tip, spec, self.structures[v], self.tol.min_alignment,
                                            self.tol.margin)
            if inside:
                if self._fail_next_clip:
                    self._fail_next_clip = False
                    break
                mark = _ClipMark(float(s), time, self._draw_clip(v, s, rotation))
                self.clips[v].append(mark)
                self.log.append((time, f"clip holds on {v} at {s:.2f}"))
                return
            if reason != "the jaws are not on it":
                why.append(f"{v}: {reason}")
        self.clips_dropped += 1
        self.log.append((time, "clip did not hold" + (f" ({'; '.join(why)})" if why else "")))

    def _close_blades(self, time, spec, rotation, tip) -> None:
        for v in self.vessels:
            inside, s, _ = jaw_capture(rotation, tip, spec, self.structures[v], self.tol.cut_min_alignment, 0.0)
            if not inside or self.cuts[v]:
                continue
            self.cuts[v].append(float(s))
            ok, counts = cut_permitted(self.held_clips(v), s)
            self.log.append((time, f"{v} cut at {s:.2f} ({counts})"))
            if not ok:
                self.unsafe_cuts.append((time, v, counts))

    def _close_forceps(self, time, tip) -> None:
        best, best_d = None, math.inf
        for name, tube in self.structures.items():
            a = np.asarray(tube.start, float)
            ab = np.asarray(tube.end, float) - a
            t = float(np.clip((tip - a) @ ab / (ab @ ab), 0.0, 1.0))
            d = float(np.linalg.norm(tip - (a + t * ab))) - tube.radius
            if d < best_d:
                best, best_d = name, d
        if best is not None and -2 * self.tol.grasp_reach - 0.004 <= best_d <= self.tol.grasp_reach:
            self.grasped = best
            self.log.append((time, f"the forceps hold the {best}"))

    def _check_rule(self, time) -> None:
        for v, places in self.cuts.items():
            for s in places:
                if (v, s) in self.breaches:
                    continue
                ok, counts = cut_permitted(self.held_clips(v), s)
                if not ok:
                    self.breaches.add((v, s))
                    self.log.append((time, f"{v}'s cut at {s:.2f} is no longer safe: {counts}"))

    def _draw_clip(self, vessel: str, s: float, rotation) -> int:
        if self.world is None:
            return -1
        c = self.world.client
        tube = self.structures[vessel]
        at = tube.point(s)
        half = [0.0012, tube.radius + 0.0015, tube.radius + 0.0015]
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=(0.75, 0.75, 0.8, 1.0), physicsClientId=c)
        # the clip's thin side along the vessel
        u = tube.direction
        v2 = np.cross([0.0, 0.0, 1.0], u)
        v2 = v2 / (np.linalg.norm(v2) + 1e-12)
        rot = np.column_stack([u, v2, np.cross(u, v2)])
        from scenes.robots.kinematics import pose_from_matrix

        m = np.eye(4)
        m[:3, :3] = rot
        quat = pose_from_matrix(m).orientation
        return p.createMultiBody(0.0, -1, vis, basePosition=at.tolist(), baseOrientation=quat.tolist(),
                                 physicsClientId=c)

