"""Compile a therblig program into a py_trees behaviour tree with search, checks and repair inserted.

A teacher shows only TE, G, TL and R.  Following seed 004 §5.4 the compiler inserts the
unobservable searches: every pick becomes ``SH x, TE x, SHP x, G x`` (the camera above finds
the cube, the hand moves over it, the wrist camera refines the estimate, the hand grasps) and
every place becomes ``SH y, TL x->y, SHP y, R x on y`` followed by a check ``SHP x, On(x, y)``.
Before anything moves, the tree looks at the table once (SH of every cube in the program,
as the robot of §5.4 "searched the red, green, and blue cubes" first).

The placements are goal-directed (postcondition, precondition, action): placement k of a tower
puts x at level k on the tower's base, and becomes ``Fallback[level k already there?, put x on y]``.
Every attempt at the towers first asks how high each one stands, with fresh looks
(``SearchClear``: a sighting now, never a remembered estimate) and ``AtLevel``: from above only a
tower's top face shows, so a level is there when the cube on it, or any cube the program stacks
higher on it, is seen at its own level over the base.  The looks go down the tower from its top
and the first cube seen in place gives the height (a ``Script`` writes ``@tower_<base>``); a
level's "already there?" is then ``ScriptCondition @tower_<base> >= k``.  One look per level and
tower, one condition per level: the program's size grows linearly with the number of cubes
(it grew quadratically while each level looked at every cube above it).  Then the levels run in
a Sequence, and last, once the towers have had ``settle_time`` to come to rest, a look at each
tower's top, all inside ``RetryUntilSuccessful`` (``max_repairs`` + 1 attempts): when a placement
fails or a check finds a level broken, the next attempt looks again and starts from the lowest
missing level; intact levels pass by the look alone, broken ones are placed again.

For ``blue, red`` (``TE red, G red, TL red->blue, R red on blue``), as ``ascii_tree`` prints it::

    {-} stack red on blue                                   Sequence (with memory)
        {-} look at the table                               SH of every cube before anything moves
            --> SH red (survey)
            --> SH blue (survey)
        -^- build (up to 2 repairs)                         RetryUntilSuccessful: the repair loop
            {-} build
                {o} how high is the tower on blue?          Fallback (with memory), top first
                    {-} look: red at level 1?
                        --> SH red (look)                   SearchClear
                        --> red at level 1 on blue?         AtLevel
                        --> blue tower 1 high               Script @tower_blue := 1
                    --> nothing stands on blue yet          Script @tower_blue := 0
                {o} 1 red on blue                           Fallback (with memory)
                    --> 1 red on blue already?              ScriptCondition @tower_blue >= 1
                    {-} 1 put red on blue
                        -^- 1 carry red to blue (2 attempts)
                            {-} 1 carry red to blue
                                {o} 1 red in hand
                                    --> holding red         Holding
                                    -^- 1 pick red (3 attempts)
                                        {-} 1 pick red
                                            --> SH red
                                            --> TE red
                                            --> SHP red
                                            {o} G red or let red settle
                                                --> G red
                                                -^- then fail (red)       ForceFailure
                                                    --> let red settle    Sleep
                                --> SH blue
                                {o} TL red->blue or let red settle ...
                        {o} SHP blue or put red back        precondition of R, looked at last
                            --> SHP blue
                            -^- then fail (red put back)
                                --> put red back            PutDown (not a Release)
                        --> R red on blue
                        --> SHP red (check)
                        {o} red on blue? or let red settle ...            On
                {-} tower intact?                           the top, looked at now, at rest
                    --> let the towers come to rest         Sleep (settle_time)
                    --> SH red (look)
                    --> red at level 1 on blue?

On a higher level the precondition also checks the target's level:
``Fallback[Sequence[SHP y, AtLevel(y, base, k-1)], ForceFailure[PutDown x]]`` ("y still at level
k-1? or put x back").  A cube the program moves again later has no "already there?": its move is
made on every attempt.

Why the last look waits: the judge looks at the world at rest, and a tall tower the last release
left swaying can show its top in place for a moment and fall after the tree has ended believing
it (the likeliest cause of a six-cube run of stop 9 where "the tree believed it succeeded, but
the physics shows a different stack"; that run has not been reproduced since).  After ``settle_time`` on the robot's clock the look sees what will be judged,
and a fallen tower is repaired.

Recovery:

* G fails (``missed``/``not held``): the pick sequence fails and its retry searches again
  (SH, TE, SHP) and grasps again, at most ``max_grasp_attempts`` times.
* TL fails with ``dropped``: the carry retry runs again; ``holding x`` now fails, so x is found
  again, picked and carried, at most ``max_replace_attempts`` times.
* The target is not where the tower needs it when the hand arrives (knocked away: the wrist
  camera does not see it, or sees it below its level), or the wrist camera sees only part of its
  top face (less than :data:`skills.pick_place.TARGET_FULL_VIEW`: a cube held low or tilted,
  picked where it fell, hides the near part, and the centre of what shows is off): x is not
  released onto it but put back on the table where it was picked (``{cubes/x}`` still holds the
  pick estimate), and the placement fails.
* A cube to be picked shows less than half its top face to the wrist camera
  (:data:`skills.pick_place.PICK_FULL_VIEW`): another cube stands on it, and grasping it would
  pull it from under that one; the pick fails rather than grasp it.  Nothing takes the other
  cube off (there is no clearing step), so its retries fail the same way and the run then fails
  with that reason ("x shows only N% of its top face ...").
* A check's look (``SearchClear``) trusts a sighting's centre only with the whole top face in
  view (:data:`skills.pick_place.CHECK_FULL_VIEW`): with part of it, it looks on (the other
  camera, then the arm parked) and takes the fullest partial sighting only if none sees it all
  (after parking, only the park look's: the park move may have knocked the tower).
* A placement fails (any of the above gave up, or after R the wrist camera does not see x on y),
  or the last look finds the top missing: the repair loop starts again from level 1, at most
  ``max_repairs`` times.

After a failed G, TL or placement check the tree waits ``settle_time`` on the robot's clock
(``Fallback[G x, ForceFailure[Sleep]]``) so that the cube has come to rest before it is searched
for again.

Why SHP of the target before R: the top camera is far from the cubes, and the arm standing
over the table can hide the target from it (SH then falls back on an older estimate), while R
lowers the cube blind.  Looking at the target with the wrist camera from the pre-place pose
fixes that.  Measured on the UR3 scene (3 orders x 4 seeds, 24 releases): the horizontal error
of the target estimate used by R was 2.8 mm mean / 24 mm max from SH alone and 0.24 mm mean /
1.3 mm max after SHP; 24 mm would miss the 1 cm stacking tolerance.  ``refine_target=False``
leaves it out, and with it the check that the target is still in place.

The checks' looks cost little when nothing goes wrong: SearchClear tries the top camera, then
the wrist camera (which sees the tower's top from the retreat pose after R, where the hand hides
it from the top camera), and only if both miss does it move the arm to its park pose (where it
was when the tree was set up) and look again.  On the UR3 scene an undisturbed run took
0.07-0.12 s more simulation time than without the checks (all six orders x seeds 1-3; e.g. blue,
green, red: 17.80 / 17.82 / 17.40 s against 17.73 / 17.72 / 17.32 s).

Places and several towers (issue 15): a target may be a pad (``R x on pad:A``: ``LocatePad``
writes the pad's place from the bench's map, ``{places/pad_A}``, in the first look at the table)
or the table (``R x on table``: ``FindFreeSpot`` chooses a spot clear of every cube seen,
``{places/table_x}``).  A place is given to TL, R, ``On`` and ``AtLevel`` as a virtual cube sunk
into the table, so it is simply the level-0 base of its tower and every tower keeps the checks
and repairs above; towers may be built in any interleaving (each level is checked against its
own tower's base).  With ``subtrees=True`` each level — its "already?" and its placement — is a
``SubTree`` of its own (``<SubTree ID="Level<n>" _autoremap="true">``, issue 10); by default
levels are SubTrees once the XML exporter writes them (:func:`exporter_writes_subtrees`).

The arm is not in the tree: bind it with :func:`bind` (or ``BehaviourTree(root).setup(arm=arm)``).
Failure messages say why: each retry's feedback names the attempt and the leaf that failed, and
:func:`failure_reason` follows a failed tree down to its failing leaf.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

import py_trees

from behaviours.control import ForceFailure, ReactiveFallback, ReactiveSequence, RetryUntilSuccessful, failure_reason
from behaviours.bt.blackboard import ROOT
from behaviours.bt.subtree import SubTree, subtree_scope
from behaviours.pick_place import Release
from behaviours.places import PLACES_NAMESPACE
from behaviours.registry import REGISTRY
from behaviours.skill_behaviour import CUBES_NAMESPACE, HELD_KEY
from skills.base import Skill
from skills.pick_place import PICK_FULL_VIEW, TARGET_FULL_VIEW  # SHP's full_view for a pick and for a place target
from skills.workcell import TABLE, is_pad, pad_name, pad_target

from .therbligs import ProgramError, Therblig, TherbligKind, validate

__all__ = [
    "compile",
    "bind",
    "forget_world_state",
    "make_node",
    "placements",
    "level_subtrees",
    "exporter_writes_subtrees",
    "failure_reason",
    "RetryUntilSuccessful",
    "ReactiveSequence",
    "ReactiveFallback",
    "ForceFailure",
]


def make_node(tag: str, name: str | None = None, *, children: Sequence[py_trees.behaviour.Behaviour] = (),
              **attributes: Any) -> py_trees.behaviour.Behaviour:
    """Build a node from its XML tag and attributes, exactly as the XML loader would.

    The node types are those of :data:`behaviours.registry.REGISTRY`.  Port attributes are
    direct values (``colour="red"``) or blackboard references (``estimate="{cubes/red}"``);
    static ports are constructor arguments (``num_attempts=3``).  ``Sequence``/``Fallback``
    are py_trees composites with memory.  Names may not contain dots (the XML loader scopes
    names with them).
    """
    name = name or tag
    if "." in name:
        raise ProgramError(f"node name {name!r}: dots are reserved by the XML loader's name scoping")
    return REGISTRY.create(tag, name, children=children, **attributes)


# -- the compiler ----------------------------------------------------------------------------
_TABLE_SPOT = "table_"  # internal name of the spot where a cube is set down on the table: table_<cube>


def _key(name: str) -> str:
    """The blackboard entry of a cube (``{cubes/red}``), a pad (``{places/pad_A}``) or a table spot."""
    if is_pad(name):
        return "{" + PLACES_NAMESPACE.lstrip("/") + "/pad_" + pad_name(name) + "}"
    if name.startswith(_TABLE_SPOT):
        return "{" + PLACES_NAMESPACE.lstrip("/") + "/" + name + "}"
    return "{cubes/" + name + "}"


def _is_place(name: str) -> bool:
    return is_pad(name) or name.startswith(_TABLE_SPOT)


def _label(name: str) -> str:
    return TABLE if name.startswith(_TABLE_SPOT) else name


def _find_target(x: str, y: str) -> py_trees.behaviour.Behaviour:
    """SH of a target: a cube is searched for; a pad is read from the bench's map; a table spot is chosen."""
    if is_pad(y):
        return make_node("LocatePad", f"locate {y}", pad=pad_name(y), place=_key(y))
    if y.startswith(_TABLE_SPOT):
        return make_node("FindFreeSpot", f"free spot for {x}", cube=x, spot=_key(y))
    return make_node("Search", f"SH {y}", colour=y, estimate=_key(y))


def _or_settle(node: py_trees.behaviour.Behaviour, x: str, settle_ms: int) -> py_trees.behaviour.Behaviour:
    """``node``; if it fails, let ``x`` come to rest, then fail: ``Fallback[node, ForceFailure[Sleep]]``.

    A cube that slipped, was dropped or slid off is still moving when the failure is noticed;
    searching for it at once would find it in mid-air.
    """
    if settle_ms <= 0:
        return node
    return make_node("Fallback", f"{node.name} or let {x} settle", children=[
        node,
        make_node("ForceFailure", f"then fail ({x})", children=[
            make_node("Sleep", f"let {x} settle", msec=str(settle_ms))]),
    ])


def _pick(n: int, x: str, max_grasp_attempts: int, settle_ms: int) -> py_trees.behaviour.Behaviour:
    attempt = make_node("Sequence", f"{n} pick {x}", children=[
        make_node("Search", f"SH {x}", colour=x, estimate=_key(x)),
        make_node("TransportEmpty", f"TE {x}", estimate=_key(x)),
        # x must show at least half its top face: a cube with another standing on it shows none,
        # and grasping it would pull it from under the other (PICK_FULL_VIEW)
        make_node("SearchPrecisely", f"SHP {x}", colour=x, estimate=_key(x), refined=_key(x),
                  full_view=str(PICK_FULL_VIEW)),
        _or_settle(make_node("Grasp", f"G {x}", colour=x, estimate=_key(x)), x, settle_ms),
    ])
    return make_node("RetryUntilSuccessful", f"{n} pick {x} ({max_grasp_attempts} attempts)",
                     children=[attempt], num_attempts=max_grasp_attempts)


def _look(c: str, level: int, base: str) -> py_trees.behaviour.Behaviour:
    """``c`` seen now (never from memory) at ``level`` of the tower on ``base``?"""
    return make_node("Sequence", f"look: {c} at level {level}?", children=[
        make_node("SearchClear", f"SH {c} (look)", colour=c, estimate=_key(c)),
        make_node("AtLevel", f"{c} at level {level} on {_label(base)}?", cube=_key(c), base=_key(base),
                  level=str(level)),
    ])


def _height_key(base: str) -> str:
    """The script entry of how many levels of the tower on ``base`` stand: ``@tower_blue``, ``@tower_pad_A``."""
    return "@tower_" + base.replace(":", "_")


def _how_high(base: str, chain: Sequence[tuple[str, int]]) -> py_trees.behaviour.Behaviour:
    """Look down the tower on ``base`` from its top, once: the first cube seen at its own level says how high it is.

    ``chain`` is the (cube, level) pairs the program ends with on ``base``, top first.  From above
    only a tower's top face shows, so a level is intact when the cube on it, or any cube the
    program stacks higher on it, is seen at its own level; looking top first, the first such
    sighting gives the height, and the looks below it are not needed.  One look per level and
    tower, so the program grows linearly with the number of cubes.
    """
    key = _height_key(base)
    looks = [make_node("Sequence", f"look: {c} at level {level}?", children=[
        make_node("SearchClear", f"SH {c} (look)", colour=c, estimate=_key(c)),
        make_node("AtLevel", f"{c} at level {level} on {_label(base)}?", cube=_key(c), base=_key(base),
                  level=str(level)),
        make_node("Script", f"{_label(base)} tower {level} high", code=f"{key} := {level}"),
    ]) for c, level in chain]
    return make_node("Fallback", f"how high is the tower on {_label(base)}?", children=[
        *looks, make_node("Script", f"nothing stands on {_label(base)} yet", code=f"{key} := 0")])


def _already(name: str, level: int, base: str) -> py_trees.behaviour.Behaviour:
    """Is the tower on ``base`` at least ``level`` high (as its look at the start of this pass found)?"""
    return make_node("ScriptCondition", name, code=f"{_height_key(base)} >= {level}")


def _place(n: int, x: str, y: str, level: int, base: str, *, max_grasp_attempts: int, max_replace_attempts: int,
           refine_target: bool, check_placement: bool, settle_ms: int) -> py_trees.behaviour.Behaviour:
    """Put ``x`` on ``y`` (``x`` becomes ``level`` of the tower on ``base``); FAILURE sends the tree to repair."""
    in_hand = make_node("Fallback", f"{n} {x} in hand", children=[
        make_node("Holding", f"holding {x}", cube=x),
        _pick(n, x, max_grasp_attempts, settle_ms),
    ])
    carry = make_node("Sequence", f"{n} carry {x} to {_label(y)}", children=[
        in_hand,
        _find_target(x, y),
        _or_settle(make_node("TransportLoaded", f"TL {x}->{_label(y)}", colour=x, onto=_key(y)), x, settle_ms),
    ])
    steps: list[py_trees.behaviour.Behaviour] = [
        make_node("RetryUntilSuccessful", f"{n} carry {x} to {_label(y)} ({max_replace_attempts} attempts)",
                  children=[carry], num_attempts=max_replace_attempts)]
    if refine_target and not _is_place(y):
        # The last look before R: y must still be where the tower needs it.  If it is not (knocked
        # away while x was carried), x goes back where it was picked ({cubes/x} still says where)
        # rather than onto the displaced y, and the failure sends the tree to repair the tower.
        # y must show its whole top face: past a held cube that hangs low or tilted the near part of
        # y is hidden and the centre of what shows is off (TARGET_FULL_VIEW); then x goes back too.
        shp = make_node("SearchPrecisely", f"SHP {y}", colour=y, estimate=_key(y), refined=_key(y),
                        full_view=str(TARGET_FULL_VIEW))
        if level > 1:
            shp = make_node("Sequence", f"{y} still at level {level - 1}?", children=[
                shp, make_node("AtLevel", f"{y} at level {level - 1} on {base}?", cube=_key(y), base=_key(base),
                               level=str(level - 1))])
        steps.append(make_node("Fallback", f"{shp.name} or put {x} back", children=[
            shp,
            make_node("ForceFailure", f"then fail ({x} put back)", children=[
                make_node("PutDown", f"put {x} back", colour=x, at=_key(x))]),
        ]))
    steps.append(make_node("Release", f"R {x} on {_label(y)}", colour=x, onto=_key(y)))
    if check_placement:
        # Look down at the placed cube from the retreat pose; it should sit on y's estimate.
        steps += [
            make_node("SearchPrecisely", f"SHP {x} (check)", colour=x, estimate=_key(y), refined=_key(x)),
            _or_settle(make_node("On", f"{x} on {_label(y)}?", a=_key(x), b=_key(y)), x, settle_ms),
        ]
    return make_node("Sequence", f"{n} put {x} on {_label(y)}", children=steps)


def _towers(moves: Sequence[tuple[str, str]]) -> tuple[list[tuple[int, str, bool]], dict[str, list[tuple[str, int]]],
                                                        list[tuple[str, int, str]]]:
    """Where each move puts its cube, what each tower ends as, and which cubes end on top.

    Returns, per move, ``(level, base, final)``: the level ``x`` takes in the tower on ``base``, and
    whether it stays there (``x`` is not moved again later); per base, the (cube, level) pairs it
    ends with, top first; and the final tops ``(cube, level, base)``.
    """
    where: dict[str, tuple[str, int]] = {}  # cube -> (base, level) after the moves so far
    last = {x: i for i, (x, _) in enumerate(moves)}
    per_move = []
    for i, (x, y) in enumerate(moves):
        base, level_y = where.get(y, (y, 0))
        where[x] = (base, level_y + 1)
        per_move.append((level_y + 1, base, last[x] == i))
    chains: dict[str, list[tuple[str, int]]] = {}
    for (x, _), (level, base, final) in zip(moves, per_move):
        if final:
            chains.setdefault(base, []).append((x, level))
    chains = {base: sorted(chain, key=lambda cl: -cl[1]) for base, chain in chains.items()}
    # a cube is a top if it was placed and nothing ends on it
    final_below = {x: y for x, y in moves}
    supporting = set(final_below.values())
    tops = [(c, where[c][1], where[c][0]) for c in dict.fromkeys(x for x, _ in moves) if c not in supporting]
    return per_move, chains, tops


def compile(therbligs: Sequence[Therblig], *, max_grasp_attempts: int = 3, max_replace_attempts: int = 2,
            max_repairs: int = 2, refine_target: bool = True, check_placement: bool = True, survey: bool = True,
            settle_time: float = 1.0, known_objects: Sequence[str] | None = None,
            subtrees: bool | None = None) -> py_trees.behaviour.Behaviour:
    """The behaviour tree (its root, unbound to any arm) that carries out ``therbligs``.

    The program is validated first (:func:`planners.therbligs.validate`); SH and SHP in the
    input are accepted and ignored, since the compiler inserts the searches itself.

    Args:
        max_grasp_attempts: how often one pick (SH, TE, SHP, G) may be tried before it fails.
        max_replace_attempts: how often one cube may be carried to its target (picked again after
            it was dropped during TL) within one pass over the tower.
        max_repairs: how often the tower may be rebuilt after a placement failed or a check found
            a level broken; each repair re-checks the levels from the bottom (intact ones cost a
            look) and re-places the broken ones.  0 builds once.
        refine_target: insert ``SHP y`` between TL and R, with the check that y is still where the
            tower needs it (else x is put back and the tower repaired); the module docstring says why.
        check_placement: after R, look at the placed cube and check ``On(x, y)``; a failed check repairs.
        survey: first search every cube of the program with the top camera, before the arm moves
            and can hide any of them: a missing cube stops the program before anything moves, and
            every later SH has a prior to fall back on when the arm is in the camera's way.
        settle_time: seconds (robot clock) to let a cube come to rest after G, TL or the placement
            check failed, before the retry searches for it; 0 leaves the waits out.
        known_objects: if given, refuse programs that name other objects.
        subtrees: wrap each tower level (its "already?" check and its placement) in a
            :class:`behaviours.bt.subtree.SubTree` of its own (issue 10: one subtree per level, exported
            as its own ``<BehaviorTree>``).  ``None`` (the default): when the XML exporter writes SubTree
            nodes (:func:`exporter_writes_subtrees`), so that every compiled program can be saved.

    Targets may be cubes, pads (``pad:A``: read from the bench's map, then treated as the level-0
    base of a tower) and ``table`` (a free spot is chosen when the cube is carried); several towers
    may be built in any interleaving: each level is checked against its own tower's base.
    """
    for label, value, least in (("max_grasp_attempts", max_grasp_attempts, 1),
                                ("max_replace_attempts", max_replace_attempts, 1), ("max_repairs", max_repairs, 0)):
        if isinstance(value, bool) or int(value) != value or value < least:
            raise ProgramError(f"{label} must be a whole number of at least {least}, got {value!r}")
    if not settle_time >= 0:
        raise ProgramError(f"settle_time must be a non-negative number of seconds, got {settle_time!r}")
    settle_ms = int(round(settle_time * 1000))
    seq = validate(therbligs, known_objects=known_objects)
    moves = [(t.obj, _TABLE_SPOT + t.obj if t.target == TABLE else t.target) for t in seq if t.kind is TherbligKind.R]
    if subtrees is None:
        subtrees = exporter_writes_subtrees()
    units: list[py_trees.behaviour.Behaviour] = []
    pads = list(dict.fromkeys(y for _, y in moves if is_pad(y)))
    if survey or pads:
        cubes = list(dict.fromkeys(c for move in moves for c in move if not _is_place(c)))
        looks = [make_node("Search", f"SH {c} (survey)", colour=c, estimate=_key(c)) for c in cubes] if survey else []
        units.append(make_node("Sequence", "look at the table", children=[
            *looks, *(make_node("LocatePad", f"locate {y}", pad=pad_name(y), place=_key(y)) for y in pads)]))
    per_move, chains, tops = _towers(moves)
    heights = [_how_high(base, chain) for base, chain in chains.items()]
    levels = []
    for n, ((x, y), (level, base, final)) in enumerate(zip(moves, per_move), start=1):
        put = _place(n, x, y, level, base, max_grasp_attempts=max_grasp_attempts,
                     max_replace_attempts=max_replace_attempts, refine_target=refine_target,
                     check_placement=check_placement, settle_ms=settle_ms)
        title = f"{n} {x} on {_label(y)}"
        # a cube the program moves on later is not looked for here: its move is made again on every pass
        checks = [_already(f"{title} already?", level, base)] if final else []
        level_node = make_node("Fallback", title, children=[*checks, put])
        levels.append(_as_subtree(level_node, n) if subtrees else level_node)
    finals = [_look(c, level, base) for c, level, base in tops]
    for node, (c, level, base) in zip(finals, tops):
        node.name = f"{c} at level {level} on {_label(base)}, the top?"
    if settle_ms > 0:
        # The last look must see towers at rest: a tall tower the last release left swaying can
        # still show its top in place and fall a moment later (the judge looks at the world at rest).
        finals.insert(0, make_node("Sleep", "let the towers come to rest", msec=str(settle_ms)))
    final = finals[0] if len(finals) == 1 else make_node(
        "Sequence", "every tower intact?" if len(tops) > 1 else "tower intact?", children=finals)
    if len(finals) == 1:
        final.name = "tower intact?"
    survey_towers = heights[0] if len(heights) == 1 else make_node("Sequence", "how high are the towers?",
                                                                   children=heights)
    build = make_node("Sequence", "build", children=[survey_towers, *levels, final])
    units.append(make_node("RetryUntilSuccessful", f"build (up to {max_repairs} repairs)", children=[build],
                           num_attempts=max_repairs + 1))
    title = "stack " + ", ".join(f"{x} on {_label(y)}" for x, y in moves)
    return make_node("Sequence", title, children=units)


def _as_subtree(level: py_trees.behaviour.Behaviour, n: int) -> SubTree:
    """One tower level as a BT.CPP ``<SubTree ID="Level<n>" _autoremap="true">``.

    ``_autoremap``: the level reads and writes the main tree's entries (``cubes/*``, ``places/*``)
    as they are, so it runs exactly as the same level inlined.
    """
    attributes = {"ID": f"Level{n}", "name": level.name, "_autoremap": "true"}
    node = SubTree(level, attributes, scope=subtree_scope(ROOT, attributes, instance=n))
    # Keep the finished level's statuses (BT.CPP would reset them to IDLE): the repair loop reruns
    # the level anyway, and failure_reason() follows them down to the leaf that failed.
    node.reset_finished_child = False
    return node


def level_subtrees(tree: py_trees.behaviour.Behaviour | py_trees.trees.BehaviourTree) -> list[SubTree]:
    """The tower levels of a compiled program that are SubTrees, in order."""
    root = tree.root if isinstance(tree, py_trees.trees.BehaviourTree) else tree
    return [node for node in root.iterate() if isinstance(node, SubTree)]


_EXPORTER_WRITES_SUBTREES: bool | None = None


def exporter_writes_subtrees() -> bool:
    """Whether :func:`planners.xml_io.to_xml` writes SubTree nodes (asked once, by exporting one).

    The exporter that writes a SubTree as its own ``<BehaviorTree>`` is being made on another
    branch (issue 10); until it lands, compiled levels stay inline so every program can be saved.
    """
    global _EXPORTER_WRITES_SUBTREES
    if _EXPORTER_WRITES_SUBTREES is None:
        from .xml_io import to_xml

        probe = _as_subtree(make_node("Holding", "probe", cube="red"), 0)
        try:
            to_xml(make_node("Sequence", "probe", children=[probe]))
            _EXPORTER_WRITES_SUBTREES = True
        except ProgramError:
            _EXPORTER_WRITES_SUBTREES = False
    return _EXPORTER_WRITES_SUBTREES


def forget_world_state() -> None:
    """Remove the cube estimates (``/cubes/*``) and the hand state (``/held``) from the blackboard.

    py_trees' blackboard is global to the process: a second run in the same process must not
    start from the first run's beliefs.  (Do not ``Blackboard.clear()`` under a built tree: it
    also holds the trees' direct port values.)
    """
    storage = py_trees.blackboard.Blackboard.storage
    for key in [k for k in storage if k == HELD_KEY or k.startswith(CUBES_NAMESPACE + "/")]:
        del storage[key]


def bind(tree: py_trees.behaviour.Behaviour | py_trees.trees.BehaviourTree, arm: Any, *,
         skill_factory: Mapping[str, Callable[..., Skill]] | None = None,
         forget: bool = True) -> py_trees.trees.BehaviourTree:
    """Give every behaviour the arm (and optionally a skill factory); return a ready BehaviourTree.

    Equivalent to ``BehaviourTree(root).setup(arm=arm, skill_factory=...)``, after
    :func:`forget_world_state` unless ``forget=False``.
    """
    if arm is None:
        raise ProgramError("bind: an arm is required")
    if forget:
        forget_world_state()
    bt = tree if isinstance(tree, py_trees.trees.BehaviourTree) else py_trees.trees.BehaviourTree(tree)
    bt.setup(arm=arm, skill_factory=skill_factory)
    return bt


def placements(tree: py_trees.behaviour.Behaviour | py_trees.trees.BehaviourTree) -> list[tuple[str, str]]:
    """The ``(cube, onto)`` pairs of a program's Release nodes, in the order they run.

    Works on compiled and on loaded (XML) trees alike, so a saved program says which stack it
    builds without being run.
    """
    root = tree.root if isinstance(tree, py_trees.trees.BehaviourTree) else tree
    moves: list[tuple[str, str]] = []
    for node in root.iterate():
        if isinstance(node, Release):
            spec = getattr(node, "port_spec", {})
            onto = str(spec.get("onto", "")).strip("{}")
            places = PLACES_NAMESPACE.lstrip("/") + "/"
            if onto.startswith(places + "pad_"):
                target = pad_target(onto[len(places + "pad_"):])
            elif onto.startswith(places + _TABLE_SPOT):
                target = TABLE
            elif onto.startswith(CUBES_NAMESPACE.lstrip("/") + "/"):
                target = onto.split("/", 1)[1]
            else:
                raise ProgramError(f"{node.name}: 'onto' must name a cube estimate like {{cubes/blue}} or a place "
                                   f"like {{places/pad_A}}, got {onto!r}")
            moves.append((str(spec.get("colour")), target))
    return moves
