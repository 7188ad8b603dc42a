"""The stacking bench in one place: the cubes' colours (as rendered and as found) and the marked pads.

Every part that draws, finds or names a cube or a pad reads this module: the robot's world and
the demonstration desk render the cubes with :data:`CUBE_COLOURS`, the robot cameras' detector
(:func:`skills.perception.colour_mask`) and the demonstration camera's cube finder (given the
colours by the demonstration file) tell them apart, and the grammar names them.

Colours.  Six saturated colours, about 55-70 degrees of hue apart (red 0, yellow 56, green 120,
cyan 184, blue 233, purple 289), so that a hue window of +-22 degrees (the demonstration finder's)
never holds two of them, and none is near the hue of skin (10-40 degrees, and far less saturated).
The first three are the original bench's, in its order: a world of three cubes is the same as
before.  ``tests/test_workcell.py`` renders all six under both lights and checks that the project's
own finders keep them apart.

Pads.  Marked places on the table (blue-grey tape squares, unsaturated so no colour finder sees a
cube there, nor the skin model a hand) that a therblig can name as a target, ``R red on pad:A``.  They are fixtures of the
bench: their positions are the robot's calibrated map (as a real cell's marked places are taught
once), not something the robot searches for, and the world draws them from the same table.
"""

from __future__ import annotations

__all__ = ["CUBE_COLOURS", "MAX_CUBES", "PADS", "PAD_SIZE", "PAD_RGB", "PAD_PREFIX", "TABLE",
           "pad_target", "pad_name", "is_pad", "colours_for"]

#: name -> rendering RGB in [0, 1]; the first three are the original bench's (green, red, blue).
CUBE_COLOURS: dict[str, tuple[float, float, float]] = {
    "green": (0.05, 0.80, 0.05),
    "red": (0.85, 0.05, 0.05),
    "blue": (0.05, 0.15, 0.90),
    "yellow": (0.85, 0.80, 0.05),
    "purple": (0.70, 0.05, 0.85),
    "cyan": (0.05, 0.75, 0.80),
}
MAX_CUBES = len(CUBE_COLOURS)

#: The table as a target: ``R red on table`` sets the cube down on a free spot of the table.
TABLE = "table"
PAD_PREFIX = "pad:"
#: pad letter -> (x, y) of its centre on the table [m], in the robot's base frame.
PADS: dict[str, tuple[float, float]] = {
    "A": (0.25, -0.22),
    "B": (0.33, 0.0),
    "C": (0.25, 0.22),
}
PAD_SIZE = 0.07  # m, edge of a pad's square
#: blue-grey tape: saturation 0.2, far below a cube colour's; dark grey or black tape is read as
#: (dark) skin under the warm lamp, white as light skin, so neither would do
PAD_RGB = (0.60, 0.66, 0.75)


def colours_for(n: int) -> dict[str, tuple[float, float, float]]:
    """The first ``n`` cube colours (1 <= n <= MAX_CUBES)."""
    if isinstance(n, bool) or int(n) != n or not 1 <= n <= MAX_CUBES:
        raise ValueError(f"the bench holds 1 to {MAX_CUBES} cubes, got {n!r}")
    return dict(list(CUBE_COLOURS.items())[: int(n)])


def is_pad(name: str) -> bool:
    return str(name).startswith(PAD_PREFIX)


def pad_target(letter: str) -> str:
    """``"A"`` -> ``"pad:A"``: how a program names the pad."""
    return PAD_PREFIX + str(letter).upper()


def pad_name(target: str) -> str:
    """``"pad:A"`` -> ``"A"``."""
    return str(target)[len(PAD_PREFIX):].upper()
