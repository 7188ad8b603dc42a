"""Therbligs: Gilbreth's elements of motion, and the grammar a pick-and-place program obeys.

A program is a sequence of therbligs such as ``TE green, G green, TL green->blue,
R green on blue``.  Only the four observable therbligs (TE, G, TL, R) are shown by a teacher;
SH and SHP cannot be seen in a demonstration and are inserted by the compiler (seed 004 §5.4).

The grammar is a state machine over the hand (seed 004 §5.3, temporal rules: G cannot jump
to TE)::

    empty ──TE x──▶ reaching x ──G x──▶ holding x ──TL x->y──▶ over y with x ──R x on y──▶ empty

:func:`validate` walks that machine and refuses the first therblig that does not fit, naming
its 1-based position and the rule it breaks (:class:`GrammarError`, whose ``position`` says
which therblig).  Every source of programs speaks this one vocabulary: the text parser, the
stacking orders (:func:`order_to_therbligs`) and the demonstration planner
(:mod:`planners.demonstration`, whose therbligs also carry the frames they were seen in);
:func:`stack_order_from_therbligs` is the one way to read a stack order back from therbligs.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from enum import Enum
from typing import Iterable, Sequence

from behaviours.errors import ProgramError
from skills.workcell import PAD_PREFIX, PADS, TABLE, is_pad, pad_name

__all__ = [
    "ProgramError",
    "GrammarError",
    "TherbligKind",
    "Therblig",
    "parse_therbligs",
    "validate",
    "order_to_therbligs",
    "placements_to_therbligs",
    "stack_order_from_therbligs",
    "Tower",
    "parse_task",
    "task_to_therbligs",
    "towers_from_therbligs",
    "is_place",
]


class GrammarError(ProgramError):
    """A therblig sequence that breaks the grammar; ``position`` is the 1-based index of the therblig."""

    def __init__(self, message: str, position: int) -> None:
        super().__init__(message)
        self.position = position


class TherbligKind(str, Enum):
    """The therbligs a pick-and-place program is made of; ``kind.description`` gives Gilbreth's meaning."""

    SH = "SH"
    SHP = "SHP"
    TE = "TE"
    G = "G"
    TL = "TL"
    R = "R"

    @property
    def description(self) -> str:
        return _DESCRIPTIONS[self.value]

    def __str__(self) -> str:  # "TE", not "TherbligKind.TE"
        return self.value


_DESCRIPTIONS = {
    "SH": "search: the eyes or hands hunt for an object (here: the camera above the table)",
    "SHP": "search precisely: look again, close up, to locate the object exactly (the wrist camera)",
    "TE": "transport empty: move the empty hand to reach for an object",
    "G": "grasp: take hold of an object, closing the fingers around it",
    "TL": "transport loaded: carry an object from one place to another",
    "R": "release: let go of the object at its destination",
}
for _kind in TherbligKind:
    _kind.__doc__ = _DESCRIPTIONS[_kind.value]


@dataclass(frozen=True)
class Therblig:
    """One element of motion applied to an object ``obj`` (and, for TL and R, a ``target``).

    A therblig read from a demonstration also says where it was seen: ``first_frame`` and
    ``last_frame`` (inclusive); they do not take part in comparisons.
    """

    kind: TherbligKind
    obj: str
    target: str | None = None
    first_frame: int | None = field(default=None, compare=False)
    last_frame: int | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", TherbligKind(self.kind))

    def __str__(self) -> str:
        if self.kind is TherbligKind.TL:
            return f"TL {self.obj}->{self.target}"
        if self.kind is TherbligKind.R:
            return f"R {self.obj} on {self.target}"
        return f"{self.kind.value} {self.obj}"


# "TE green" | "TL green->blue" | "TL green→blue" | "R green on blue" (also "R green->blue").
# A target may also be a place: "R red on pad:A", "R red on table".
_NAME = r"[A-Za-z][A-Za-z0-9_]*(?::[A-Za-z0-9_]+)?"
_ITEM = re.compile(
    rf"^(?P<kind>[A-Za-z]+)\s+(?P<obj>{_NAME})"
    rf"(?:\s*(?:->|→|\s+on\s+|\s+onto\s+)\s*(?P<target>{_NAME}))?$",
    re.IGNORECASE,
)
_NEEDS_TARGET = {TherbligKind.TL, TherbligKind.R}


def parse_therbligs(text: str) -> list[Therblig]:
    """Read a comma- (or semicolon-, or newline-) separated therblig program.

    >>> [str(t) for t in parse_therbligs("TE green, G green, TL green→blue, R green on blue")]
    ['TE green', 'G green', 'TL green->blue', 'R green on blue']

    Only the syntax is checked here; :func:`validate` checks the grammar.
    """
    if not isinstance(text, str):
        raise ProgramError(f"a therblig program is text, got {type(text).__name__}")
    items = [part.strip() for part in re.split(r"[,;\n]", text)]
    if not any(items):
        raise ProgramError("empty therblig program: expected e.g. 'TE green, G green, TL green->blue, R green on blue'")
    out: list[Therblig] = []
    for position, item in enumerate(items, start=1):
        if not item:
            raise ProgramError(f"therblig {position}: empty item (two separators in a row?)")
        match = _ITEM.match(item)
        if match is None:
            raise ProgramError(f"therblig {position} ({item!r}): cannot read it; expected 'KIND object', "
                               "'TL object->target' or 'R object on target'")
        word = match["kind"].upper()
        try:
            kind = TherbligKind(word)
        except ValueError:
            known = ", ".join(k.value for k in TherbligKind)
            raise ProgramError(f"therblig {position} ({item!r}): unknown therblig {word!r}; known: {known}") from None
        obj, target = match["obj"].lower(), (_place_case(match["target"]) if match["target"] else None)
        if kind in _NEEDS_TARGET and target is None:
            example = f"TL {obj}->blue" if kind is TherbligKind.TL else f"R {obj} on blue"
            raise ProgramError(f"therblig {position} ({item!r}): {kind.value} needs a target, e.g. {example!r}")
        if kind not in _NEEDS_TARGET and target is not None:
            raise ProgramError(f"therblig {position} ({item!r}): {kind.value} takes one object, not a target")
        out.append(Therblig(kind, obj, target))
    return out


def _place_case(name: str) -> str:
    """Cube names are lower case, pad letters upper case: ``PAD:a`` -> ``pad:A``."""
    name = name.lower()
    return PAD_PREFIX + name[len(PAD_PREFIX):].upper() if name.startswith(PAD_PREFIX) else name


def is_place(name: str | None) -> bool:
    """Whether a target names a place on the table (``pad:A`` or ``table``) rather than a cube."""
    return name is not None and (name == TABLE or is_pad(name))


def _refuse(position: int, t: Therblig, problem: str, rule: str) -> GrammarError:
    return GrammarError(f"therblig {position} ({t}): {problem} (rule: {rule})", position)


def validate(seq: Sequence[Therblig], known_objects: Iterable[str] | None = None,
             known_pads: Iterable[str] | None = None) -> list[Therblig]:
    """Check ``seq`` against the hand-state grammar; return it as a list, or raise :class:`GrammarError`.

    Rules (SH and SHP may appear anywhere and do not change the hand):

    * ``TE x`` needs an empty hand;
    * ``G x`` follows ``TE x`` (the hand must have reached x);
    * ``TL x->y`` follows ``G x``, with ``y`` not ``x`` and ``y`` free (not under another cube);
    * ``R x on y`` follows ``TL x->y``;
    * a program ends with an empty hand (every grasped cube is released);
    * a target may be a place: ``pad:X`` (one cube per pad: a pad is covered like a cube) or
      ``table`` (any free spot; never covered); a place is never picked;
    * with ``known_objects``, every object and cube target is one of them; with ``known_pads``
      (letters; default the bench's, :data:`skills.workcell.PADS`) every pad is one of them.
    """
    seq = list(seq)
    if not seq:
        raise ProgramError("empty therblig program: nothing to do")
    known = None if known_objects is None else {str(k).lower() for k in known_objects}
    pads = {str(k).upper() for k in (PADS if known_pads is None else known_pads)}
    state, item = "empty", None  # states: empty | reaching | holding | over
    target = None
    covered: set[str] = set()  # cubes with another cube on top
    under: dict[str, str] = {}  # placed cube -> the cube it rests on
    for position, t in enumerate(seq, start=1):
        if not isinstance(t, Therblig):
            raise GrammarError(f"therblig {position}: expected a Therblig, got {type(t).__name__} {t!r}", position)
        if is_place(t.obj):
            raise _refuse(position, t, f"{t.obj} is a place, not a cube", "only cubes are picked and carried")
        if t.target is not None and is_pad(t.target) and pad_name(t.target) not in pads:
            raise _refuse(position, t, f"unknown pad {t.target!r}",
                          f"pads are {', '.join(PAD_PREFIX + p for p in sorted(pads)) or 'none'}")
        if known is not None:
            for name in (t.obj, t.target):
                if name is not None and not is_place(name) and name not in known:
                    raise _refuse(position, t, f"unknown object {name!r}",
                                  f"objects are one of {', '.join(sorted(known))}")
        k = t.kind
        if k in (TherbligKind.SH, TherbligKind.SHP):
            continue
        if k is TherbligKind.TE:
            if state in ("holding", "over"):
                raise _refuse(position, t, f"the hand still holds {item}",
                              f"TE needs an empty hand; release {item} first")
            if t.obj in covered:
                raise _refuse(position, t, f"{t.obj} has a cube on top of it", "only a free cube can be picked")
            state, item = "reaching", t.obj
        elif k is TherbligKind.G:
            if state == "empty":
                raise _refuse(position, t, f"the hand has not reached {t.obj}", "G follows TE of the same object")
            if state in ("holding", "over"):
                raise _refuse(position, t, f"the hand already holds {item}", "G needs an empty hand")
            if item != t.obj:
                raise _refuse(position, t, f"the hand reached {item}, not {t.obj}", "G follows TE of the same object")
            state = "holding"
            if t.obj in under:  # lifting a placed cube frees the cube it stood on
                covered.discard(under.pop(t.obj))
        elif k is TherbligKind.TL:
            if state != "holding" or item != t.obj:
                problem = (f"TL needs the hand to hold {t.obj}" if state != "holding"
                           else f"the hand holds {item}, not {t.obj}")
                if state == "over":
                    problem = f"{item} was already carried to {target}"
                raise _refuse(position, t, problem, "TL follows G of the same object")
            if t.target == t.obj:
                raise _refuse(position, t, f"{t.obj} cannot be carried onto itself", "TL x->y needs y different from x")
            if t.target in covered:
                raise _refuse(position, t, f"{t.target} already has a cube on top of it",
                              "a cube is placed only on a free cube or pad")
            state, target = "over", t.target
        elif k is TherbligKind.R:
            if state != "over" or item != t.obj:
                problem = (f"the hand holds {item}, not {t.obj}" if state in ("holding", "over") and item != t.obj
                           else f"{t.obj} has not been carried to {t.target}")
                raise _refuse(position, t, problem, "R follows TL of the same object")
            if t.target != target:
                raise _refuse(position, t, f"{t.obj} was carried to {target}, not {t.target}",
                              "R x on y follows TL x->y with the same y")
            under[t.obj] = t.target
            if t.target != TABLE:
                covered.add(t.target)
            state, item, target = "empty", None, None
    if state != "empty":
        last = len(seq)
        problem = (f"{item} grasped but never released" if state in ("holding", "over")
                   else f"the hand reached for {item} but never grasped it")
        raise GrammarError(f"therblig {last} ({seq[-1]}): {problem} (rule: a program ends with an empty hand)", last)
    return seq


def order_to_therbligs(order: Sequence[str]) -> list[Therblig]:
    """The program that stacks ``order`` bottom-to-top: ``[blue, red, green]`` puts red on blue, then green on red."""
    order = [str(c).lower() for c in order]
    if len(order) < 2:
        raise ProgramError(f"a stacking order needs at least two cubes, got {order}")
    if len(set(order)) != len(order):
        raise ProgramError(f"a stacking order names each cube once, got {', '.join(order)}")
    return placements_to_therbligs([(cube, below) for below, cube in zip(order, order[1:])])


def placements_to_therbligs(moves: Sequence[tuple[str, str]]) -> list[Therblig]:
    """The program that puts each ``cube`` on ``onto`` in turn: TE, G, TL and R for each pair."""
    seq: list[Therblig] = []
    for cube, onto in moves:
        seq += [Therblig(TherbligKind.TE, cube), Therblig(TherbligKind.G, cube),
                Therblig(TherbligKind.TL, cube, onto), Therblig(TherbligKind.R, cube, onto)]
    return seq


def stack_order_from_therbligs(seq: Sequence[Therblig]) -> list[str]:
    """The bottom-to-top order of the single stack a valid program builds.

    Raises :class:`ProgramError` when the releases do not build one tower (e.g. two separate stacks,
    or a tower on a pad: use :func:`towers_from_therbligs`).
    """
    seq = validate(seq)
    if any(t.kind is TherbligKind.R and is_place(t.target) for t in seq):
        raise ProgramError("the program puts cubes on places (pads or the table): it is not one plain stack")
    on: dict[str, str] = {}
    for t in seq:
        if t.kind is TherbligKind.R:
            on[t.obj] = t.target  # a later release of the same cube wins
    if not on:
        raise ProgramError("the program releases no cube onto another: it builds no stack")
    supports = set(on.values())
    tops = [c for c in on if c not in supports]
    bottoms = {b for b in supports if b not in on}
    if len(tops) != 1 or len(bottoms) != 1:
        raise ProgramError(f"the program builds {max(len(tops), len(bottoms))} stacks, not one")
    order = [tops[0]]
    while order[-1] in on:
        order.append(on[order[-1]])
        if len(order) > len(on) + 1:  # pragma: no cover - validate() forbids cycles via `covered`
            raise ProgramError("the releases form a cycle")
    if len(order) != len(on) + 1:
        raise ProgramError("the program builds more than one stack")
    return order[::-1]


# -- tasks: several towers, on pads or where their bottom cube lies ------------------------------
@dataclass(frozen=True)
class Tower:
    """A tower to build: ``cubes`` bottom to top, standing on ``place`` (``pad:A``), or, with no
    place, on its bottom cube where that cube lies (then it needs at least two cubes)."""

    cubes: tuple[str, ...]
    place: str | None = None

    def __str__(self) -> str:
        return ",".join(([self.place] if self.place else []) + list(self.cubes))

    def moves(self) -> list[tuple[str, str]]:
        """The (cube, onto) releases that build it, bottom first."""
        below = [self.place] if self.place else []
        chain = below + list(self.cubes)
        return list(zip(chain[1:], chain[:-1]))


def parse_task(text: str, known: Sequence[str], known_pads: Iterable[str] | None = None,
               max_height: int | None = None) -> list[Tower]:
    """``"red,blue,green | pad:A,yellow,purple"`` -> two towers (``|`` separates towers, bottom first).

    A tower may start with a pad (``pad:A,red``: red on pad A, the rest on red).  Refused
    (:class:`ProgramError`, naming the problem): an unknown colour or pad, a cube used twice, a pad
    used twice, a tower of one cube not on a pad, a tower taller than ``max_height`` cubes.
    """
    known = [str(k).lower() for k in known]
    pads = {str(k).upper() for k in (PADS if known_pads is None else known_pads)}
    towers: list[Tower] = []
    seen: set[str] = set()
    for part in str(text).split("|"):
        names = [n.strip() for n in part.split(",")]
        if "" in names or not part.strip():
            raise ProgramError(f"--task has an empty entry in {text!r}: write towers like "
                               "'red,blue,green | pad:A,yellow,purple'")
        place = None
        if is_pad(_place_case(names[0])):
            place = _place_case(names[0])
            names = names[1:]
            if pad_name(place) not in pads:
                raise ProgramError(f"unknown pad {place!r} in --task; the pads are "
                                   f"{', '.join(PAD_PREFIX + p for p in sorted(pads)) or 'none (use --pads)'}")
            if place in seen:
                raise ProgramError(f"--task puts two towers on {place}")
            seen.add(place)
        cubes = [n.lower() for n in names]
        for c in cubes:
            if is_place(c) or is_pad(_place_case(c)):
                raise ProgramError(f"{c!r} in --task: a place may only start a tower (e.g. pad:A,red,blue)")
            if c not in known:
                raise ProgramError(f"unknown colour {c!r} in --task; the cubes are {', '.join(known)}")
            if c in seen:
                raise ProgramError(f"--task uses the {c} cube twice")
            seen.add(c)
        if not cubes:
            raise ProgramError(f"the tower {part.strip()!r} in --task has no cubes")
        if place is None and len(cubes) < 2:
            raise ProgramError(f"the tower {part.strip()!r} in --task has one cube and no pad: nothing to build "
                               "(put it on a pad, e.g. pad:A,red, or add a cube)")
        if max_height is not None and len(cubes) > max_height:
            raise ProgramError(f"the tower {part.strip()!r} has {len(cubes)} cubes; the arm reaches the top of "
                               f"towers of at most {max_height}")
        towers.append(Tower(tuple(cubes), place))
    return towers


def task_to_therbligs(towers: Sequence[Tower]) -> list[Therblig]:
    """The program that builds ``towers`` one after the other, each bottom up."""
    moves = [move for tower in towers for move in tower.moves()]
    if not moves:
        raise ProgramError("the task moves no cube")
    return placements_to_therbligs(moves)


def towers_from_therbligs(seq: Sequence[Therblig]) -> list[Tower]:
    """The towers a valid program leaves, in the order their bottoms were first placed on.

    A cube's last release decides where it ends; a chain of cubes resting on one another is a
    tower, on a pad when its bottom cube was released on one.  Cubes put on the table alone are
    not towers.
    """
    seq = validate(seq)
    on: dict[str, str] = {}
    first_use: dict[str, int] = {}
    for i, t in enumerate(seq):
        if t.kind is TherbligKind.R:
            on[t.obj] = t.target
            first_use.setdefault(t.target, i)
            first_use.setdefault(t.obj, i)
    above = {target: cube for cube, target in on.items()}
    bottoms = [c for c in first_use if not is_place(c) and (c not in on or is_pad(on[c]))
               and (c in above or (c in on and is_pad(on[c])))]
    bottoms.sort(key=lambda c: first_use[c])
    towers = []
    for bottom in bottoms:
        chain = [bottom]
        while chain[-1] in above:
            chain.append(above[chain[-1]])
        place = on.get(bottom)
        towers.append(Tower(tuple(chain), place if place is not None and is_pad(place) else None))
    return towers
