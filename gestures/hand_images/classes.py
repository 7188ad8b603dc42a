"""The seven hand shapes the recogniser tells apart, in class-index order.

==========  ====================================================  ==================
name        what the hand does                                    therbligs it shows
==========  ====================================================  ==================
open        flat, fingers spread: resting, leaving after a place  TE, R
reach       fingers together, slightly flexed: moving to a cube   TE
pregrasp    claw, fingers spread and curled over a cube           TE, G
pinch       thumb against index and middle on a cube's sides      G
hold        all fingers closed round the cube: carrying           TL, G, R
release     fingers half open, letting the cube go                R, TE (hand empty)
point       index extended, the rest curled: picking out a cube   TE (search)
==========  ====================================================  ==================

The seventh class, *point*, is the gesture a teacher makes naturally to show which cube
comes next (Gilbreth's *search*, which the robot performs with its camera, SH).  It also
keeps the classifier honest: seen from above it resembles *reach* (an extended finger
along the hand's axis), so the two must be told apart by finger count, not silhouette
length.
"""

HAND_SHAPES: tuple[str, ...] = ("open", "reach", "pregrasp", "pinch", "hold", "release", "point")
UNDETERMINED = "undetermined"
N_CLASSES = len(HAND_SHAPES)


def class_index(name: str) -> int:
    try:
        return HAND_SHAPES.index(name)
    except ValueError:
        from gestures.errors import GestureError

        raise GestureError(f"unknown hand shape {name!r}; known: {', '.join(HAND_SHAPES)}") from None
