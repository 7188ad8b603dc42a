"""From a recognised demonstration to a therblig program (seed 004, §5.3, §5.4).

Per frame, the *spatial rules* (our reading of Table 13, whose body is lost) turn the hand
shape and two spatial properties — is the hand near a cube, does a cube move with the
hand — into the set of therbligs the frame could show.  The *temporal state machine*
(Fig. 19) then picks, frame by frame, the candidate consistent with the state so far:

    TE -> TE | G        G -> G | TL | R        TL -> TL | R        R -> R | TE

so a grasp is never followed by a reach ("G cannot jump to TE"), a carry never by a grasp.
The machine keeps its state while the state is a candidate, switches to the allowed
successor when it is not (after ``min_run`` agreeing frames, against short misreadings), and
holds through undetermined frames.  Runs of equal states become therbligs — the same
:class:`planners.therbligs.Therblig` objects every program is made of, with the frames they
were seen in — and each gets its cube from the images: the cube that moves with the hand
during the carry is the one grasped, the cube it comes to rest on is the target of TL and R.
The therbligs read are checked against the one therblig grammar
(:func:`planners.therbligs.validate`), and the stack they build is read with
:func:`planners.therbligs.stack_order_from_therbligs`.

A demonstration that does not add up is refused with a :class:`DemonstrationError` whose
``problems`` say where (frames, seconds) and why: a run of frames no rule explains, a grasp
never released, a cube that moved while no carry was seen (an undetermined stretch hid a
pick), a cube released on the desk instead of on a cube, a final layout that differs from
the program's.  A wrong program is never returned silently.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from numbers import Real

import numpy as np

from gestures.hand_images.classes import HAND_SHAPES
from gestures.hand_images.recogniser import Observations
from skills.errors import TherbligError
from skills.perception import CUBE_SIZE

from .therbligs import (GrammarError, ProgramError, Therblig, TherbligKind, is_place, stack_order_from_therbligs,
                        towers_from_therbligs, validate)

TE, G, TL, R = TherbligKind.TE, TherbligKind.G, TherbligKind.TL, TherbligKind.R
ALLOWED_NEXT = {None: {TE}, TE: {TE, G}, G: {G, TL, R}, TL: {TL, R}, R: {R, TE}}
PREFERRED_NEXT = {None: TE, TE: G, G: TL, TL: R, R: TE}
CYCLE = (TE, G, TL, R)

# Table 13 (our reading): candidates by hand shape and the spatial situation.
#   "moving": a cube moves with the hand; "near": a still cube is near the hand;
#   "unknown": a cube is near but hidden, so whether it moves is not seen; "free": no cube near;
#   "carried": the cube near the hand is still but lies ``displaced_m`` or more from where it last
#   rested (the hand holds it still over its place, or has just let it go there).
SPATIAL_RULES: dict[str, dict[str, frozenset]] = {
    "open":     dict(moving={TE, R}, near={TE, R}, carried={TE, R}, unknown={TE, R}, free={TE}),
    "reach":    dict(moving={TE}, near={TE}, carried={TE, TL}, unknown={TE}, free={TE}),
    "point":    dict(moving={TE}, near={TE}, carried={TE}, unknown={TE}, free={TE}),
    "pregrasp": dict(moving={TE, G}, near={TE, G}, carried={TE, G}, unknown={TE, G}, free={TE}),
    "pinch":    dict(moving={TL}, near={G}, carried={G}, unknown={G, TL}, free={G, TL}),
    "hold":     dict(moving={TL}, near={G, R}, carried={G, R}, unknown={G, TL, R}, free={TL}),
    "release":  dict(moving={TL, R}, near={R, TE}, carried={R, TE}, unknown={R, TE}, free={R, TE}),
}
# "carried" is "near" but for a reach, which may also be the carry going on: a hold over a tall
# tower (the hand high, near the camera) read as reach for 1.5 s while the teacher set red on it
# (development demonstration 6 cubes one tower, seed 26: "'reach' with the hand near allows only
# TE, which cannot follow TL").  The empty hand reaching for a cube finds it where it rested, so
# its reach stays TE; after a release, R -> TE is read as before (Fig. 19 has no R -> TL).
# An opening hand near a cube is R only after a grasp; with the hand empty (TE) it is the claw
# opening for the next grasp, which the CNN confuses with release (a pregrasp dwell read as
# release for 0.8 s refused the demonstration: "'release' with the hand near allows only R,
# which cannot follow TE").  Fig. 19 keeps R after G or TL, as for an open hand.
SPATIAL_RULES = {k: {s: frozenset(v) for s, v in d.items()} for k, d in SPATIAL_RULES.items()}
assert set(SPATIAL_RULES) == set(HAND_SHAPES)


class DemonstrationError(TherbligError, ValueError):
    """The demonstration cannot be turned into a program; ``problems`` says where and why."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        head = self.problems[0] if self.problems else "inconsistent demonstration"
        more = f" (+{len(self.problems) - 1} more problem(s))" if len(self.problems) > 1 else ""
        super().__init__(f"demonstration refused: {head}{more}")


@dataclass
class DemonstrationReading:
    """What the planner read from a demonstration, frame by frame and therblig by therblig."""

    states: list                       # (N,) therblig per frame (None before the first)
    candidates: list                   # (N,) frozenset or None (undetermined frame)
    situations: list                   # (N,) spatial situation per frame
    therbligs: list[Therblig]         # with first_frame/last_frame: where each was seen
    observed_order: list[str]          # the (tallest) stack seen in the last frames, bottom first
    warnings: list[str] = field(default_factory=list)
    observed_towers: list[list[str]] = field(default_factory=list)  # every tower seen at the end


def resting_on_limit(cube_m: float) -> float:
    """Centre distance (desk plane) below which one cube of edge ``cube_m`` rests on another.

    A cube stays on another only with its centre of mass over the other's top face: its
    centre at most ``cube_m / sqrt(2)`` (a corner) from the other's.  Two cubes side by side
    on the desk cannot overlap: their centres are at least ``cube_m`` apart.  No true layout
    falls between the two, so the measured distance is split at their midpoint, which leaves
    the widest margin for the error of centres measured in the image (perspective, the
    visible sides of a cube, the last occlusion).  0.854 * cube_m: 4.3 cm for 5 cm cubes.
    """
    return 0.5 * (cube_m / np.sqrt(2.0) + cube_m)


@dataclass
class SpatialRules:
    """Distances (metres) of §5.3's spatial properties, measured in the desk plane."""

    near_m: float = 0.03      # hand pixel within this of a cube's centre: "near"
    move_m: float = 0.015     # a cube that shifts less than this has settled
    window: int = 3           # frames of slack round a carry when checking for hidden moves
    place_m: float | None = None  # a released cube this close to another rests on it (None: from cube_m)
    displaced_m: float = 0.04  # a well-seen cube this far from where it was has been moved (carried)
    cube_m: float = CUBE_SIZE  # edge of the cubes (the cube-stacking world's)
    settle_frames: int = 5    # frames, with the hand away, whose median is where a cube rests
    pad_m: float = 0.035      # a cube released on the desk this close to a pad's centre is on the pad

    def __post_init__(self):
        # a NaN or negative distance would silently make every comparison false (nothing near,
        # nothing moved); displaced_m at or below move_m would read a settling cube as carried
        for name in ("near_m", "move_m", "displaced_m", "cube_m", "pad_m", "place_m"):
            value = getattr(self, name)
            if name == "place_m" and value is None:
                continue
            if not (isinstance(value, Real) and np.isfinite(value) and value > 0):
                raise ValueError(f"SpatialRules.{name} must be a finite distance > 0 (metres), not {value!r}")
        if self.displaced_m <= self.move_m:
            raise ValueError(f"SpatialRules.displaced_m ({self.displaced_m}) must exceed move_m ({self.move_m}): "
                             "a cube displaced has moved more than one that settles")

    @property
    def resting_m(self) -> float:
        """The distance within which a released cube rests on another: ``place_m`` if given,
        else :func:`resting_on_limit` of ``cube_m``."""
        return resting_on_limit(self.cube_m) if self.place_m is None else self.place_m

    def situations(self, obs: Observations) -> tuple[list[str], list[str | None]]:
        """Per frame: the situation key and the cube it concerns (moving, hidden or nearest).

        A cube "moves with the hand" while the hand moves (``move_m`` over ``window`` frames)
        and the cube, near the hand, moves along and is at least ``displaced_m`` from where it
        last rested (a well-seen sighting with the hand away from it); or, hidden under the
        hand, the hand has gone that far since the cube was last seen.  Requiring the
        displacement from the resting place keeps the partial occlusion of a cube by the
        approaching hand — which shifts the centre of its visible part — from looking like
        motion; requiring present motion ends "moving" when the cube is set down.
        """
        n = len(obs.shapes)
        mpp = obs.metres_per_pixel
        names = list(obs.cube_centre)
        rest = {k: None for k in names}
        last = {k: None for k in names}        # (frame, hand centre then) of the last sighting
        good = {k: _well_seen(obs, k) for k in names}
        out, which = [], []
        for t in range(n):
            moving, nearest, hidden, best_gap = None, None, None, np.inf
            hand = obs.hand_centre[t]
            has_hand = not np.isnan(hand).any()
            s0 = t - self.window
            before = obs.hand_centre[s0] if s0 >= 0 else np.full(2, np.nan)
            hand_moving = has_hand and not np.isnan(before).any() and \
                np.linalg.norm(hand - before) * mpp >= self.move_m
            for name in names:
                c = obs.cube_centre[name][t]
                if np.isnan(c).any():
                    if has_hand and not self.under_a_cube(obs, t, name, last):
                        hidden = name      # not under another cube: under the hand
                        seen_at = last[name]
                        if hand_moving and seen_at is not None and not np.isnan(seen_at[1]).any() and \
                                np.linalg.norm(hand - seen_at[1]) * mpp >= self.displaced_m:
                            moving = name
                    continue
                gap = obs.cube_gap_px[name][t] * mpp
                last[name] = (t, hand.copy(), c.copy())
                if good[name][t] and not (gap <= self.near_m):
                    rest[name] = c.copy()
                if gap <= self.near_m:
                    if gap < best_gap:
                        best_gap, nearest = gap, name
                    prev = obs.cube_centre[name][s0] if s0 >= 0 else np.full(2, np.nan)
                    along = not np.isnan(prev).any() and np.linalg.norm(c - prev) * mpp >= self.move_m
                    if hand_moving and along and rest[name] is not None and \
                            np.linalg.norm(c - rest[name]) * mpp >= self.displaced_m:
                        moving = name
            if moving is not None:
                out.append("moving"), which.append(moving)
            elif hidden is not None:
                out.append("unknown"), which.append(hidden)
            elif nearest is not None:
                away = rest[nearest] is not None and np.linalg.norm(
                    obs.cube_centre[nearest][t] - rest[nearest]) * mpp >= self.displaced_m
                out.append("carried" if away else "near"), which.append(nearest)
            else:
                out.append("free"), which.append(None)
        return out, which

    def under_a_cube(self, obs: Observations, t: int, name: str, last: dict, visited=()) -> bool:
        """Is the unseen cube ``name`` covered by another cube where it was last seen?

        Covered by a cube seen there now, or by a cube last seen there after it that is itself
        covered (``last``: every cube's last sighting).  The chain matters for a tall tower: seen
        from above, each level shifts its cube outwards by perspective, so the top cube of five
        can lie farther than :attr:`resting_m` from the bottom one while each cube lies within
        it of the one below (development demonstration 5 cubes one tower, seed 20: green at the
        bottom was taken for a cube hidden in the hand and "moving" with it while the teacher
        carried blue to the top).
        """
        mine = last.get(name)
        if mine is None:
            return False
        visited = (*visited, name)
        for other, c in obs.cube_centre.items():
            if other in visited:
                continue
            if not np.isnan(c[t]).any():
                if np.linalg.norm(c[t] - mine[2]) * obs.metres_per_pixel <= self.resting_m:
                    return True
                continue
            theirs = last.get(other)
            if theirs is not None and theirs[0] > mine[0] and \
                    np.linalg.norm(theirs[2] - mine[2]) * obs.metres_per_pixel <= self.resting_m and \
                    self.under_a_cube(obs, t, other, last, visited):
                return True
        return False


class DemonstrationPlanner:
    """Observations of a demonstration -> therbligs with their cubes, or a refusal.

    ``min_run``: frames that must agree before the state machine moves on (one-frame noise
    does not switch it); ``max_unexplained``: consecutive frames whose candidates cannot
    follow the current state (Fig. 19) that refuse the demonstration (shorter bursts are
    misrecognitions the later checks still guard); ``keep_final_transport``: keep a last TE
    that grasps nothing (the teacher's retreat), which the program grammar does not need.

    Defaults (chosen on 20 development demonstrations of seed 5, recogniser trained on the
    development subjects, never on the benchmark's): ``min_run`` 3 (0.2 s at 15 fps) — two
    confidently misread transitive frames (open -> point read as pinch near a cube) no
    longer switch TE to G, which nothing could undo; ``max_unexplained`` 12 (0.8 s, one key
    shape misread through its dwell and a transition: pinch read as release for 8 frames).
    Development: 16/20 demonstrations with (2, 8), 19/20 with (3, 12), none wrong with either;
    a longer burst is still refused, and a pick hidden by it is caught by the cube-motion check.
    """

    def __init__(self, rules: SpatialRules | None = None, min_run: int = 3, max_unexplained: int = 12,
                 keep_final_transport: bool = False):
        self.rules = rules or SpatialRules()
        self.min_run = min_run
        self.max_unexplained = max_unexplained
        self.keep_final_transport = keep_final_transport

    # -- the temporal state machine -------------------------------------------------------
    def track(self, obs: Observations, situations: list[str]) -> tuple[list, list, list[str]]:
        n = len(obs.shapes)
        states: list = [None] * n
        cands: list = [None] * n
        problems: list[str] = []
        state = None
        pending, pending_count = None, 0
        bad_start = None
        for t in range(n):
            shape = obs.shapes[t]
            if shape < 0:
                states[t] = state
                continue
            c = SPATIAL_RULES[HAND_SHAPES[shape]][situations[t]]
            cands[t] = c
            if state in c:
                if pending not in c:
                    # a frame that allows the state and the switch under way (a cube hidden
                    # in the hand mid-carry: G, TL or R) decides nothing: it neither confirms
                    # nor cancels the switch (a 12 cm carry showed "moving" only in frames
                    # 41, 43, 44, with 42 hidden, and G went on to R with no carry)
                    pending, pending_count = None, 0
                bad_start = None
            else:
                options = c & ALLOWED_NEXT[state]
                if options:
                    bad_start = None
                    nxt = PREFERRED_NEXT[state] if PREFERRED_NEXT[state] in options else sorted(options)[0]
                    pending_count = pending_count + 1 if pending == nxt else 1
                    pending = nxt
                    if pending_count >= self.min_run or state is None:
                        state, pending, pending_count = nxt, None, 0
                else:
                    if state is None:
                        states[t] = None
                        continue
                    bad_start = t if bad_start is None else bad_start
                    if t - bad_start + 1 == self.max_unexplained:
                        problems.append(
                            f"frames {bad_start}-{t} ({obs.timestamps[bad_start]:.2f}-{obs.timestamps[t]:.2f} s): "
                            f"hand shape {HAND_SHAPES[shape]!r} with the hand {situations[t]} allows only "
                            f"{'/'.join(sorted(c))}, which cannot follow {state} (Fig. 19)")
            states[t] = state
        return states, cands, problems

    def decode(self, obs: Observations, situations: list[str]) -> tuple[list, list, list[str]]:
        """The therblig of every frame: the path through Fig. 19 that the frames explain best.

        Of all the state sequences Fig. 19 allows (TE, G, TL, R, TE, ... with G -> R allowed,
        every state lasting at least ``min_run`` determined frames), the one whose states are
        candidates of the fewest frames' hand shape and situation; among those, the one that
        moves on as late as the frames allow.  Undetermined frames keep the state of the frame
        before.  Decoding the whole demonstration at once, not frame by frame, matters when a
        key shape is misread for longer than ``min_run``: a hold at the image's edge read as
        release and then reach for 0.3 s switched a frame-by-frame machine on to TE, from which
        the carry that went on "could not follow" (Fig. 19 never goes back).  (When the
        misreading comes just before the true release, that release, an opening hand near a
        cube, now allows TE and is read as the empty hand's TE, with the place read at the
        misread release; before, it "could not follow" TE either.)  A run of
        ``max_unexplained`` frames or more that the best path leaves unexplained refuses the
        demonstration, as before.
        """
        n = len(obs.shapes)
        states: list = [None] * n
        cands: list = [None] * n
        det = [t for t in range(n) if obs.shapes[t] >= 0]
        for t in det:
            cands[t] = SPATIAL_RULES[HAND_SHAPES[obs.shapes[t]]][situations[t]]
        if not det:
            return states, cands, []
        m = max(1, int(self.min_run))
        phases = len(det) // m + 2            # phase 0: before the first therblig; then TE, G, TL, R, TE, ...
        kind = [None] + [CYCLE[(p - 1) % 4] for p in range(1, phases)]
        big = (len(det) + 1) * phases         # one unexplained frame outweighs any lateness
        inf = np.iinfo(np.int64).max // 4
        p_index = np.arange(phases)
        is_g = np.array([k == G for k in kind])

        def frame_cost(c):
            """(phases, m + 1): the cost of this frame in each phase, d + 1 frames into it; a
            therblig's first ``min_run`` frames must agree with it (they are what switched to it)."""
            fit = np.array([(k in c) if k is not None else (TE not in c) for k in kind])
            cost = np.repeat((np.where(fit, 0, big) + p_index)[:, None], m + 1, axis=1)
            cost[1:, :m][~fit[1:]] = inf
            if not fit[0]:
                cost[0] = inf     # the first frame a reach explains starts the first TE
            return cost

        # cost[p, d]: best cost with the frame in phase p, d + 1 frames into it (d = m: more than m)
        cost = np.full((phases, m + 1), inf, np.int64)
        first = frame_cost(cands[det[0]])
        cost[0, 0], cost[1, 0] = first[0, 0], first[1, 0]
        back = []                              # per frame: (phase, d) of the frame before
        for t in det[1:]:
            new = np.full((phases, m + 1), inf, np.int64)
            src = np.zeros((phases, m + 1, 2), np.int64)
            # stay in the phase
            for d in range(m + 1):
                d2 = min(d + 1, m)
                better = cost[:, d] < new[:, d2]
                new[better, d2] = cost[better, d]
                src[better, d2] = np.stack([p_index[better], np.full(better.sum(), d)], axis=1)
            # move on: from a phase that has lasted m frames (from phase 0 at once); G may skip to R
            ready_d = np.where(cost[:, m - 1] <= cost[:, m], m - 1, m)
            ready = np.minimum(cost[:, m - 1], cost[:, m])
            ready[0] = cost[0].min()
            ready_d[0] = int(cost[0].argmin())
            for step, allowed in ((1, np.ones(phases, bool)), (2, is_g)):
                frm = p_index[:-step][allowed[:-step]]
                to = frm + step
                better = ready[frm] < new[to, 0]
                new[to[better], 0] = ready[frm[better]]
                src[to[better], 0] = np.stack([frm[better], ready_d[frm[better]]], axis=1)
            add = frame_cost(cands[t])
            new = np.where((new < inf) & (add < inf), new + add, inf)
            cost = new
            back.append(src)
        p, d = np.unravel_index(int(np.argmin(cost)), cost.shape)
        path = [int(p)]
        for src in reversed(back):
            p, d = src[p, d]
            path.append(int(p))
        path.reverse()
        for t, p in zip(det, path):
            states[t] = kind[p]
        held = None
        for t in range(n):                     # undetermined frames keep the state before
            if obs.shapes[t] >= 0:
                held = states[t]
            else:
                states[t] = held
        problems: list[str] = []
        bad_start = None
        for i, t in enumerate(det):
            state, c = states[t], cands[t]
            explained = state in c if state is not None else TE not in c
            if explained:
                bad_start = None
                continue
            bad_start = t if bad_start is None else bad_start
            if t - bad_start + 1 >= self.max_unexplained and (i + 1 == len(det) or _explained(states, cands,
                                                                                          det[i + 1])):
                problems.append(
                    f"frames {bad_start}-{t} ({obs.timestamps[bad_start]:.2f}-{obs.timestamps[t]:.2f} s): "
                    f"hand shape {HAND_SHAPES[obs.shapes[t]]!r} with the hand {situations[t]} allows only "
                    f"{'/'.join(sorted(c))}, which cannot follow {state} (Fig. 19)")
        return states, cands, problems

    # -- the whole reading ----------------------------------------------------------------
    def read(self, obs: Observations) -> DemonstrationReading:
        """The therbligs of the demonstration, or a :class:`DemonstrationError` saying why not.

        The frames are read by the frame-by-frame machine (:meth:`track`).  Only when it meets a
        burst of frames that cannot follow its state are they read again by the whole-demonstration
        decoding (:meth:`decode`); that reading is kept if it passes every check a reading must
        pass (grammar, cube motion, the towers of the last frames), else the first refusal stands.
        """
        situations, which = self.rules.situations(obs)
        states, cands, problems = self.track(obs, situations)
        try:
            return self._read_states(obs, situations, which, states, cands, problems)
        except DemonstrationError as first:
            if not problems:
                raise
            states, cands, again = self.decode(obs, situations)
            if again:
                raise first from None
            try:
                return self._read_states(obs, situations, which, states, cands, [])
            except DemonstrationError:
                raise first from None

    def _read_states(self, obs: Observations, situations, which, states, cands, problems) -> DemonstrationReading:
        """The therbligs of the frames' ``states``, checked (raises with ``problems`` and the checks')."""
        problems = list(problems)
        warnings: list[str] = []
        states = self._carries_between(obs, states)
        runs = _runs(states)
        therbligs: list[Therblig] = []
        held = None
        covered_by: dict[str, str] = {}   # cube -> the cube placed on it
        for i, (kind, a, b) in enumerate(runs):
            if kind is None:
                continue
            if kind == G:
                held = self._grasped(obs, runs, i, which)
                if held is None:
                    problems.append(f"frames {a}-{b} ({obs.timestamps[a]:.2f} s): a grasp, but of no cube seen")
            if kind == TE:
                nxt = runs[i + 1] if i + 1 < len(runs) else None
                obj = None
                if nxt and nxt[0] == G:
                    obj = self._grasped(obs, runs, i + 1, which)
                elif not self.keep_final_transport:
                    warnings.append(f"frames {a}-{b}: hand moves empty to no grasp (retreat), left out")
                    continue
                therbligs.append(Therblig(TE, obj, None, a, b))
            elif kind == G:
                therbligs.append(Therblig(G, held, None, a, b))
            elif kind in (TL, R):
                target = self._target(obs, runs, i, held, problems) if held else None
                while target in covered_by and covered_by[target] != held:
                    target = covered_by[target]   # cubes seen at one place form a stack: its top
                therbligs.append(Therblig(kind, held, target, a, b))
                if kind == R:
                    if target is not None:
                        covered_by[target] = held
                    held = None
        # the one therblig grammar (planners.therbligs), its refusal placed in the frames
        problems += _grammar_problems(therbligs, obs)
        problems += self._hidden_moves(obs, states, therbligs)
        towers = self.observed_towers(obs)
        order = max(towers, key=len) if towers else []
        if not problems:
            layout = _layout_problems(therbligs, order, towers)
            problems += [p + _unseen_after_release(obs, therbligs, self.rules.near_m) for p in layout]
        if problems:
            raise DemonstrationError(problems)
        return DemonstrationReading(states, cands, situations, therbligs, order, warnings, towers)

    def _carries_between(self, obs: Observations, states: list) -> list:
        """A grasp released with no carry between, though the hand went ``displaced_m`` or more
        from where it grasped: the frames from there on were a carry (TL).

        The carried cube, hidden in the hand but for slivers, may never show "moving" (a
        5-cube tower, development seed 25: green carried 18 cm showed only a sliver's centre
        near the hand), and G -> R is allowed (Fig. 19) but builds no program.  The carry read
        here is checked like any other: the cube must be the one grasped, rest where released
        and leave the towers the last frames show."""
        states = list(states)
        runs = _runs(states)
        mpp = obs.metres_per_pixel
        for i, (kind, a, b) in enumerate(runs[:-1]):
            if kind != G or runs[i + 1][0] != R:
                continue
            hand = obs.hand_centre
            start = next((t for t in range(a, b + 1) if not np.isnan(hand[t]).any()), None)
            if start is None:
                continue
            away = [t for t in range(start, b + 1) if not np.isnan(hand[t]).any()
                    and np.linalg.norm(hand[t] - hand[start]) * mpp >= self.rules.displaced_m]
            if away and away[0] - a >= self.min_run:
                for t in range(away[0], b + 1):
                    states[t] = TL
        return states

    def _grasped(self, obs: Observations, runs, i: int, which: list) -> str | None:
        """The cube that moves with the hand after this grasp, else the one nearest it.

        A cube the hand was near (or hid) during the grasp is looked for first: the centre of a
        cube the carry passes over jumps as the hand and the carried cube hide parts of it,
        which looks like motion (a stack's lower cube, seen only as slivers beside the cube on
        it, "moved" 3.6 cm while the hidden grasped cube could not be measured at all).  Without
        any such cube, every cube is a candidate, as before.

        "Near" is every cube a hand pixel touched (within ``near_m``) during the grasp, not only
        the one the frame's situation names: a large hand's palm and wrist hide a second cube
        ("unknown", which outranks "near") while its fingers pinch the grasped one, seen beside
        them (development stream 6 no. 13, hand x1.21: blue, 11 cm behind the pinched green,
        was named in every grasp frame and green's 27 cm carry was not counted).

        When no touched cube was carried ``displaced_m`` (the grasp read late, its pinch misread,
        so the grasped cube was not touched in the frames read as G), the cube the carry took that
        far is named, but only one the hand came to in the grasp or the carry (:meth:`_by_the_hand`:
        near it, hiding it, or naming it): a cube seen well away from the hand all through is not
        the one carried, whatever moved it (a forearm knocking it onto a pad while the pinched cube
        was carried and put back is refused, not read as a pick of the knocked cube)."""
        a, b = runs[i][1], runs[i][2]
        votes = [which[t] for t in range(a, b + 1) if which[t] is not None]
        touched = set(votes) | {name for name, gap in obs.cube_gap_px.items()
                                if (np.asarray(gap[a:b + 1]) * obs.metres_per_pixel <= self.rules.near_m).any()}
        after = runs[i + 1] if i + 1 < len(runs) else None
        if after and after[0] == TL:
            regrasp = _next_grasp(runs, i + 2, len(obs.shapes))
            every = _displacements(obs, after[1], after[2], until=regrasp)
            moved = {k: d for k, d in every.items() if k in touched} if touched else every
            best = max(moved.items(), key=lambda kv: kv[1]) if moved else (None, 0.0)
            # a measure that ends on a sliver (the cube not seen whole from the carry's end to the
            # next grasp) gives way to one that ends on a whole view: development 5 cubes one tower,
            # seed 53 (hand x0.76): purple, the tower's top, covered by the hand and then by red,
            # "moved" 4.1 cm as slivers, red, carried onto it and seen whole there, 3.7 cm; purple
            # was taken as grasped and the demonstration refused.  It gives way only where a sliver
            # could explain it and the other cube was put on the sliver's cube: a sliver's visible
            # part lies inside the cube's image, so its centre is off by less than about an edge
            # (``cube_m``, the sides in perspective), and the other cube's first whole view after
            # the carry lies within ``resting_m`` of where the sliver's cube lay before it.  Without
            # these, a touched neighbour the fingers nudged 1.6 cm was taken for a cube carried
            # 20 cm onto a tower seen only as slivers after it, and a wrong program was read.  The
            # other cube's measure may still start on a sliver: red's in seed 53 starts in the
            # hand (the grasp read late), and its desk views, 380 pixels against 690 on the
            # tower, are not "well seen", so no whole view before the carry exists.  And only a
            # cube the hand let go of in the release after the carry can be the one carried: a
            # neighbour 5 cm from a cube carried a short way onto the cube beside it needs a nudge
            # of under a centimetre to end within ``resting_m`` of the carried cube's old place
            # (a second review's counter-example, read as a wrong program without this)
            if (best[0] is not None and best[1] <= self.rules.cube_m
                    and not _seen_whole(obs, best[0], after[2] + 1, regrasp)):
                base = _last_seen(obs, best[0], 0, after[1] + 1)
                rel = runs[i + 2] if i + 2 < len(runs) and runs[i + 2][0] == R else None
                let_go = self._by_the_hand(obs, rel[1], rel[2], which) if rel else set()
                sure = {}
                for k, d in moved.items():
                    if k not in let_go:
                        continue
                    end = _first_whole(obs, k, after[2] + 1, regrasp)
                    if d >= self.rules.move_m and end is not None and base is not None and \
                            np.linalg.norm(end - base) * obs.metres_per_pixel <= self.rules.resting_m:
                        sure[k] = d
                if sure:
                    return max(sure.items(), key=lambda kv: kv[1])[0]
            if best[1] >= self.rules.displaced_m:
                return best[0]
            # no touched cube was carried away, only jittered: the grasp was read late (its pinch
            # misread as a point, G begun by the hold of the lift) and the grasped cube, hidden in
            # the hand since, was not touched in the frames read as G.  A cube the carry took
            # ``displaced_m`` or more, and the hand came to it, is the one carried (naming the
            # touched cube, whose centre the passing hand pulled 2.6 cm, made "red moved but no
            # carry of red was recognised")
            reached = self._by_the_hand(obs, a, after[2], which)
            far = {k: d for k, d in every.items() if d >= self.rules.displaced_m and k in reached}
            if far:
                return max(far.items(), key=lambda kv: kv[1])[0]
            if best[1] >= self.rules.move_m:
                return best[0]
        # the most-named cube; a tie goes to the one named first (a set's order would change
        # with PYTHONHASHSEED from one process, or Ray worker, to the next)
        return Counter(votes).most_common(1)[0][0] if votes else None

    def _by_the_hand(self, obs: Observations, a: int, b: int, which: list) -> set[str]:
        """The cubes the hand came to in frames ``a``-``b``: a hand pixel within ``near_m`` of it,
        or unseen while the hand is seen and not under another cube (hidden in or by the hand),
        or named by a frame's situation (``which``).

        A cube seen, in every one of those frames, farther than ``near_m`` from the hand cannot
        have been in it."""
        mpp = obs.metres_per_pixel
        out = {which[t] for t in range(a, b + 1) if which[t] is not None}
        last: dict = {}                        # (frame, hand centre then, cube centre) of the last sighting
        for t in range(b + 1):
            hand = obs.hand_centre[t]
            unseen = []
            for name, c in obs.cube_centre.items():
                if np.isnan(c[t]).any():
                    unseen.append(name)
                    continue
                last[name] = (t, hand.copy(), c[t].copy())
                if t >= a and obs.cube_gap_px[name][t] * mpp <= self.rules.near_m:
                    out.add(name)
            if t >= a and not np.isnan(hand).any():
                out |= {name for name in unseen if not self.rules.under_a_cube(obs, t, name, last)}
        return out

    def _target(self, obs: Observations, runs, i: int, held: str, problems: list) -> str | None:
        """The cube under ``held`` once it is released after run ``i``."""
        j = i
        while j < len(runs) and runs[j][0] != R:
            j += 1
        if j >= len(runs):
            return None
        end = runs[j][2]
        # Both cubes are measured where they rest with the hand away from them: the released
        # one after the hand has let go and left (until the next grasp), the one below before
        # this cube was grasped.  In between, the hand and the carried cube hide parts of
        # them and pull the centres of their visible parts.
        grasped = next((runs[k][1] for k in range(i, -1, -1) if runs[k][0] == G), runs[i][1])
        regrasp = _next_grasp(runs, j + 1, len(obs.shapes))
        # the cube below may itself have been placed by the previous pick: look only after it
        placed = next((runs[k][2] + 1 for k in range(i - 1, -1, -1) if runs[k][0] == R), 0)
        pos = self._resting(obs, held, end, regrasp, first=True)
        if pos is None:
            pos = _first_seen(obs, held, end, len(obs.shapes))
        if pos is None:
            pos = _last_seen(obs, held, runs[j][1], end + 1)
        if pos is None:
            problems.append(f"frame {end}: where {held} was released is not seen")
            return None
        best, best_d = None, np.inf
        for name in obs.cube_centre:
            if name == held:
                continue
            q = self._resting(obs, name, placed, grasped, first=False)
            if q is None:
                q = _last_seen(obs, name, 0, runs[j][1] + 1)
            if q is None:
                continue
            d = np.linalg.norm(pos - q) * obs.metres_per_pixel
            if d < best_d:
                best, best_d = name, d
        if best is None or best_d > self.rules.resting_m:
            pad, pad_d = self._nearest_pad(obs, pos)
            if pad is not None and pad_d <= self.rules.pad_m:
                return pad
            if runs[i][0] == R:
                problems.append(f"frames {runs[j][1]}-{end} ({obs.timestamps[end]:.2f} s): {held} released "
                                f"on the desk, not on a cube (nearest cube {best_d:.3f} m away)")
            return None
        return best

    @staticmethod
    def _nearest_pad(obs: Observations, pos: np.ndarray) -> tuple[str | None, float]:
        """The marked place nearest ``pos`` (pixels) and its distance in metres."""
        pads = getattr(obs, "pads", None) or {}
        if not pads:
            return None, np.inf
        name = min(pads, key=lambda k: np.linalg.norm(pos - pads[k]))
        return name, float(np.linalg.norm(pos - pads[name]) * obs.metres_per_pixel)

    def _resting(self, obs: Observations, name: str, a: int, b: int, first: bool) -> np.ndarray | None:
        """Median centre of ``name`` over the first (or last) ``settle_frames`` frames in [a, b)
        where it is well seen and no hand pixel is within ``near_m`` of it; None if none."""
        c = obs.cube_centre[name]
        gap = obs.cube_gap_px[name] * obs.metres_per_pixel
        good = _whole(obs, name)[a:b] & ~(gap[a:b] <= self.rules.near_m)
        frames = np.flatnonzero(good) + a
        if len(frames) == 0:
            return None
        k = self.rules.settle_frames
        chosen = frames[:k] if first else frames[-k:]
        return np.median(c[chosen], axis=0)

    def _hidden_moves(self, obs: Observations, states: list, therbligs) -> list[str]:
        """Cubes that moved while no carry of them was recognised."""
        problems = []
        carried = {}
        for tb in therbligs:
            if tb.kind in (TL, R):
                carried.setdefault(tb.obj, []).append((tb.first_frame, tb.last_frame))
        for name, c in obs.cube_centre.items():
            windows = carried.get(name, [])
            anchor = None
            for t in np.flatnonzero(_whole(obs, name)):
                if any(a - self.rules.window <= t <= b + self.rules.window for a, b in windows):
                    anchor = None
                    continue
                if anchor is None or any(anchor < a - self.rules.window <= t for a, _ in windows):
                    # a recognised carry lies between: the cube may have moved (it was not well
                    # seen while carried: hidden in the hand, or on a tower at the image's edge)
                    anchor = t
                    continue
                d = np.linalg.norm(c[t] - c[anchor]) * obs.metres_per_pixel
                if d < self.rules.displaced_m:
                    continue
                undet = [k for k in range(anchor, t + 1) if obs.shapes[k] < 0]
                where = (f"; frames {undet[0]}-{undet[-1]} were undetermined" if undet else "")
                problems.append(f"{name} moved {d:.2f} m between frames {anchor} and {t} "
                                f"({obs.timestamps[anchor]:.2f}-{obs.timestamps[t]:.2f} s) but no carry of "
                                f"{name} was recognised there{where}")
                break
        return problems

    def observed_order(self, obs: Observations) -> list[str]:
        """The (tallest) stack at the end of the demonstration, bottom first, from cube positions."""
        towers = self.observed_towers(obs)
        return max(towers, key=len) if towers else []

    def observed_towers(self, obs: Observations) -> list[list[str]]:
        """Every tower at the end of the demonstration, bottom first, from cube positions.

        Cubes that lie within ``resting_m`` of each other form a stack; its order is the order in
        which they came to rest there (a cube placed later lies on top).  A stack of two or more
        is a tower, and so is a single cube resting on a pad; towers are listed tallest first.
        """
        names = list(obs.cube_centre)
        n = len(obs.shapes)
        # where each cube was last well seen: a cube covered by the one above shows only slivers
        # of its sides, whose centre perspective pulls away from the stack's axis
        final = {k: _last_seen(obs, k, 0, n) for k in names}
        arrival = {}
        for k in names:
            c = obs.cube_centre[k]
            seen = np.flatnonzero(_well_seen(obs, k) & ~np.isnan(c).any(axis=1))
            if final[k] is None or len(seen) == 0:
                continue
            settled = seen[-1]
            for t in seen[::-1]:
                if np.linalg.norm(c[t] - final[k]) * obs.metres_per_pixel > self.rules.move_m:
                    break
                settled = t
            arrival[k] = settled
        groups: list[list[str]] = []
        for k in sorted(arrival, key=lambda k: arrival[k]):
            for g in groups:   # compared with the group's top: perspective shifts each level a little
                if np.linalg.norm(final[k] - final[g[-1]]) * obs.metres_per_pixel <= self.rules.resting_m:
                    g.append(k)
                    break
            else:
                groups.append([k])
        groups.sort(key=len, reverse=True)
        return [g for g in groups if len(g) > 1 or self._nearest_pad(obs, final[g[0]])[1] <= self.rules.pad_m]


def _explained(states: list, cands: list, t: int) -> bool:
    return states[t] in cands[t] if states[t] is not None else TE not in cands[t]


def _runs(states: list) -> list[tuple]:
    runs = []
    for t, s in enumerate(states):
        if runs and runs[-1][0] == s:
            runs[-1] = (s, runs[-1][1], t)
        else:
            runs.append((s, t, t))
    return runs


def _unseen_after_release(obs, therbligs: list[Therblig], near_m: float | None = None) -> str:
    """Why the last frames may not show a tower the program builds: a cube released and never
    seen whole afterwards (a hand or arm over it at the end) has its end place from an earlier
    frame, so the tower it tops cannot be checked.

    With ``near_m``, a cube a grasp touched (a hand pixel within ``near_m``) and never seen whole
    after that grasp is named too, released or not: the fingers may have moved it while taking
    another, so where it rests is not known either (a reviewer's counter-example, stop 16)."""
    last_release, last_touch = {}, {}
    for t in therbligs:
        if t.first_frame is None or t.last_frame is None:
            continue
        if t.kind == R and t.obj is not None:
            last_release[t.obj] = t
        if t.kind == G and near_m is not None:
            for name, gap in obs.cube_gap_px.items():
                if (np.asarray(gap[t.first_frame:t.last_frame + 1]) * obs.metres_per_pixel <= near_m).any():
                    last_touch[name] = t

    def unseen_after(name, t):
        return name in obs.cube_centre and not _seen_whole(obs, name, t.last_frame + 1, len(obs.shapes))

    unseen = [f"{name} (released at frames {t.first_frame}-{t.last_frame}, "
              f"{obs.timestamps[t.first_frame]:.2f}-{obs.timestamps[t.last_frame]:.2f} s)"
              for name, t in last_release.items() if unseen_after(name, t)]
    touched = [f"{name} (touched by the grasp at frames {t.first_frame}-{t.last_frame}, "
               f"{obs.timestamps[t.first_frame]:.2f}-{obs.timestamps[t.last_frame]:.2f} s)"
               for name, t in last_touch.items()
               if unseen_after(name, t) and not (name in last_release and unseen_after(name, last_release[name]))]
    if not unseen and not touched:
        return ""
    out = ""
    if unseen:
        out += "; not seen whole after its release, so where it rests is not known: " + ", ".join(unseen)
    if touched:
        out += "; not seen whole after a grasp touched it, so where it rests is not known: " + ", ".join(touched)
    return out + " (demonstrate again with the hand leaving the tower in view at the end)"


def _well_seen(obs, name) -> np.ndarray:
    if getattr(obs, "cube_pixels", None):
        return obs.well_seen(name)
    return ~np.isnan(obs.cube_centre[name]).any(axis=1)


def _whole(obs, name) -> np.ndarray:
    """Frames where the cube is seen whole: seen, and well seen (its centre not pulled by cover)."""
    return _well_seen(obs, name) & ~np.isnan(obs.cube_centre[name]).any(axis=1)


def _seen_whole(obs, name, a, b) -> bool:
    """Is the cube seen whole in some frame of [a, b)?"""
    return bool(_whole(obs, name)[a:b].any())


def _first_whole(obs, name, a, b):
    """Centre of the cube at its first whole view in [a, b), else None."""
    whole = np.flatnonzero(_whole(obs, name)[a:b])
    return obs.cube_centre[name][a + whole[0]] if len(whole) else None


def _next_grasp(runs, k: int, n_frames: int) -> int:
    """First frame of the first grasp (G run) from run ``k`` on; ``n_frames`` if there is none."""
    return next((runs[j][1] for j in range(k, len(runs)) if runs[j][0] == G), n_frames)


def _first_seen(obs, name, a, b):
    """Centre of the cube at the first frame in [a, b) where it is well seen (else seen at all)."""
    c = obs.cube_centre[name]
    good = _well_seen(obs, name)
    for mask in (good, ~np.isnan(c).any(axis=1)):
        for t in range(a, b):
            if mask[t] and not np.isnan(c[t]).any():
                return c[t]
    return None


def _last_seen(obs, name, a, b):
    c = obs.cube_centre[name]
    good = _well_seen(obs, name)
    for mask in (good, ~np.isnan(c).any(axis=1)):
        for t in range(b - 1, a - 1, -1):
            if mask[t] and not np.isnan(c[t]).any():
                return c[t]
    return None


def _displacements(obs, a, b, until: int | None = None) -> dict[str, float]:
    """How far each cube moved from before frame ``a`` to its last sighting in [a, b].

    A cube not seen at all in [a, b] (the carried one, hidden in the hand all the way) is measured
    where it is first seen after ``b``: else a cube whose visible part shrinks as it is covered (the
    base of a tower, seen from above beside the cube put on it) would seem the one that moved most.

    With ``until`` (the next grasp's first frame), a cube is also measured where it is first seen
    whole in (``b``, ``until``), and the farther of the two counts: no cube is carried there, so
    that is where the carry left it.  The carried cube is hidden in the hand but for slivers, and
    its last sighting in the carry may be one from its start, pulled only 3.7 cm (development
    demonstration 5 cubes one tower, seed 26: red carried 14 cm onto the tower, beside it yellow,
    the tower's top, shifted 3.9 cm by the hand over it, was taken as grasped and the demonstration
    refused: "yellow has a cube on top of it").  A cube the carry did not move is seen whole where
    it was, so the farther measure changes nothing for it; a cube covered after the carry (the
    base the carried one is put on) is never seen whole there and keeps its measure.
    """
    out = {}
    for name in obs.cube_centre:
        p0 = _last_seen(obs, name, 0, a + 1)
        p1 = _last_seen(obs, name, a, b + 1)
        if p1 is None:
            p1 = _first_seen(obs, name, b + 1, len(obs.shapes))
        if p0 is None or p1 is None:
            continue
        moved = float(np.linalg.norm(p1 - p0) * obs.metres_per_pixel)
        if until is not None:
            left = _first_whole(obs, name, b + 1, until)
            if left is not None:
                moved = max(moved, float(np.linalg.norm(left - p0) * obs.metres_per_pixel))
        out[name] = moved
    return out


def _when(tb: Therblig, obs) -> str:
    return f"frames {tb.first_frame}-{tb.last_frame} ({obs.timestamps[tb.first_frame]:.2f} s)"


def _grammar_problems(therbligs: list[Therblig], obs) -> list[str]:
    """Where the recognised therbligs break the therblig grammar (:func:`planners.therbligs.validate`)."""
    if not therbligs:
        return ["no therbligs were recognised (no hand seen?)"]
    try:
        validate(therbligs)
    except GrammarError as exc:
        return [f"{_when(therbligs[exc.position - 1], obs)}: {exc}"]
    return []


def _layout_problems(therbligs: list[Therblig], observed: list[str],
                     observed_towers: list[list[str]] | None = None) -> list[str]:
    """The places must build the towers the last frames show: one stack, one cube on the top of it
    after the other (the original task), or, with several towers or pads, each tower the program
    builds standing at the end."""
    placed = [(t.obj, t.target) for t in therbligs if t.kind == R]
    if not placed:
        return []
    several = any(is_place(t) for _, t in placed)
    if not several:
        try:
            stack_order_from_therbligs(therbligs)
        except ProgramError:
            several = True
    if several:
        try:
            towers = [list(t.cubes) for t in towers_from_therbligs(therbligs)]
        except ProgramError as exc:
            return [f"the recognised places do not build towers: {exc}"]
        seen = observed_towers if observed_towers is not None else [observed]
        if sorted(map(tuple, towers)) != sorted(map(tuple, seen)):
            return [f"the recognised places build {' | '.join(','.join(t) for t in towers)} but the last frames "
                    f"show {' | '.join(','.join(t) for t in seen) or 'no tower'}"]
        return []
    try:
        stack = stack_order_from_therbligs(therbligs)
    except ProgramError as exc:
        return [f"the recognised places do not build one stack: {exc}"]
    built = [(top, below) for below, top in zip(stack, stack[1:])]
    if placed != built:
        obj, target = next(p for p, q in zip(placed, built) if p != q)
        return [f"{obj} placed on {target}, but the stack {','.join(stack)} is not built one cube on top of the other"]
    if stack != observed:
        return [f"the recognised places build {stack} but the last frames show "
                + (f"the stack {observed}" if observed else "no tower")]
    return []


def to_program(reading: DemonstrationReading) -> list[Therblig]:
    """The recognised therbligs, validated against the program grammar (which the compiler then
    extends with SH and SHP)."""
    return validate(reading.therbligs)


def program_from_demonstration(demo, recogniser, planner: DemonstrationPlanner | None = None):
    """Recognise a :class:`gestures.hand_images.demo_file.Demonstration` and read its program.

    Returns ``(program, reading, observations)``; raises :class:`DemonstrationError`.
    """
    obs = recogniser.observe(demo)
    reading = (planner or DemonstrationPlanner()).read(obs)
    return to_program(reading), reading, obs
