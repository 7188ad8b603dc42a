"""A scripted surgeon: seeded, varied motions of the hand and of the laparoscopic tool's tip.

Each of the two moves through a sequence of *acts* drawn from a seed: reaching to a new point,
pulling tissue (small back-and-forth strokes), pausing, and quick moves.  Every act is a
minimum-jerk move (or, for pulling, strokes about a point), so the motion is smooth and human.
The difficulty is fixed in :data:`SURGEON_DIFFICULTY` and documented; benchmarks never tune it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from skills.errors import ConfigurationError

__all__ = ["SurgeonDifficulty", "SURGEON_DIFFICULTY", "Act", "ScriptedSurgeon", "ACT_KINDS"]

ACT_KINDS = ("reach", "pull", "pause", "quick")


@dataclass(frozen=True)
class SurgeonDifficulty:
    """How the scripted surgeon moves (metres, seconds).  Fixed; see the module docstring.

    ``*_duration``: range of an act's length; ``*_distance``: range of a move's length;
    ``pull_amplitude`` and ``pull_period``: the strokes of a pull; ``act_weights``: how often
    each act (reach, pull, pause, quick) is drawn.  Tool-tip and hand workspaces are boxes
    inside the cavity ((xmin, xmax), (ymin, ymax), (zmin, zmax)), around the kidney.
    """

    reach_duration: tuple[float, float] = (1.2, 2.5)
    reach_distance: tuple[float, float] = (0.03, 0.09)
    quick_duration: tuple[float, float] = (0.35, 0.6)
    quick_distance: tuple[float, float] = (0.04, 0.07)
    pause_duration: tuple[float, float] = (0.5, 2.0)
    pull_duration: tuple[float, float] = (1.5, 3.0)
    pull_amplitude: tuple[float, float] = (0.008, 0.02)
    pull_period: tuple[float, float] = (0.6, 1.0)
    act_weights: tuple[float, float, float, float] = (0.35, 0.25, 0.25, 0.15)
    tool_workspace: tuple[tuple[float, float], ...] = ((-0.14, 0.10), (-0.10, 0.12), (0.05, 0.12))
    hand_workspace: tuple[tuple[float, float], ...] = ((-0.04, 0.17), (-0.12, 0.08), (0.06, 0.12))


#: The one difficulty every scenario and benchmark uses.
SURGEON_DIFFICULTY = SurgeonDifficulty()


@dataclass(frozen=True)
class Act:
    """One act: ``kind`` from ``t0`` to ``t1`` [s], from ``start`` to ``end`` (pull: strokes about start)."""

    kind: str
    t0: float
    t1: float
    start: np.ndarray
    end: np.ndarray
    amplitude: float = 0.0
    period: float = 1.0
    direction: np.ndarray | None = None


def _min_jerk(s: float) -> float:
    s = min(1.0, max(0.0, s))
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


class ScriptedSurgeon:
    """The surgeon's hand and tool tip over ``duration`` seconds, drawn from ``seed``.

    ``hand(t)`` and ``tool_tip(t)`` give world positions [m]; ``acts`` lists what each does.
    """

    def __init__(self, seed: int, duration: float, difficulty: SurgeonDifficulty = SURGEON_DIFFICULTY,
                 hand_start=None, tool_start=None):
        if not (isinstance(seed, (int, np.integer)) and seed >= 0):
            raise ConfigurationError(f"the surgeon's seed must be a non-negative integer, got {seed!r}")
        if not (math.isfinite(duration) and duration > 0):
            raise ConfigurationError(f"the surgeon's duration must be positive, got {duration!r}")
        self.seed, self.duration, self.difficulty = int(seed), float(duration), difficulty
        rng = np.random.default_rng(self.seed)
        self.tool_acts = self._script(rng, difficulty.tool_workspace, tool_start)
        self.hand_acts = self._script(rng, difficulty.hand_workspace, hand_start)

    def _script(self, rng: np.random.Generator, box, start) -> list[Act]:
        d = self.difficulty
        lo, hi = np.array([b[0] for b in box]), np.array([b[1] for b in box])
        here = (lo + hi) / 2.0 if start is None else np.clip(np.asarray(start, dtype=float), lo, hi)
        t, acts = 0.0, []
        weights = np.array(d.act_weights) / sum(d.act_weights)
        while t < self.duration + 1.0:
            kind = ACT_KINDS[int(rng.choice(4, p=weights))]
            if kind in ("reach", "quick"):
                length = rng.uniform(*(d.reach_distance if kind == "reach" else d.quick_distance))
                span = rng.uniform(*(d.reach_duration if kind == "reach" else d.quick_duration))
                for _ in range(20):  # a direction that stays inside the workspace
                    u = rng.normal(size=3)
                    u[2] *= 0.4
                    u /= np.linalg.norm(u)
                    goal = here + length * u
                    if np.all(goal >= lo) and np.all(goal <= hi):
                        break
                else:
                    goal = np.clip(here + length * u, lo, hi)
                acts.append(Act(kind, t, t + span, here.copy(), goal))
                here = goal
            elif kind == "pause":
                span = rng.uniform(*d.pause_duration)
                acts.append(Act(kind, t, t + span, here.copy(), here.copy()))
            else:
                span = rng.uniform(*d.pull_duration)
                u = rng.normal(size=3)
                u /= np.linalg.norm(u)
                acts.append(Act(kind, t, t + span, here.copy(), here.copy(), rng.uniform(*d.pull_amplitude),
                                rng.uniform(*d.pull_period), u))
            t += span
        return acts

    @staticmethod
    def _at(acts: list[Act], t: float) -> np.ndarray:
        lo, hi = 0, len(acts) - 1
        while lo < hi:  # binary search for the act that covers t
            mid = (lo + hi) // 2
            if acts[mid].t1 <= t:
                lo = mid + 1
            else:
                hi = mid
        a = acts[lo]
        s = (t - a.t0) / (a.t1 - a.t0)
        if a.kind == "pull":
            # strokes that start and end at rest: a raised-cosine envelope times a sine
            envelope = math.sin(math.pi * min(1.0, max(0.0, s))) ** 2
            return a.start + a.direction * a.amplitude * envelope * math.sin(2 * math.pi * (t - a.t0) / a.period)
        return a.start + (a.end - a.start) * _min_jerk(s)

    def tool_tip(self, t: float) -> np.ndarray:
        return self._at(self.tool_acts, t)

    def hand(self, t: float) -> np.ndarray:
        return self._at(self.hand_acts, t)

    def act_at(self, which: str, t: float) -> str:
        acts = self.tool_acts if which == "tool" else self.hand_acts
        return next((a.kind for a in acts if a.t0 <= t < a.t1), acts[-1].kind)
