"""Class codes, default radii and tolerances shared by the stages."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class Label(IntEnum):
    """Point classes, with the thesis's codes (section 3.2) plus Railing."""

    UNCLASSIFIED = 0
    WALL = 11
    CEILING = 22
    FLOOR = 33
    FURNITURE = 44
    STAIR = 55
    COLUMN = 66
    RAILING = 77


#: labels of points that belong to a staircase instance
STAIR_LABELS = (Label.STAIR, Label.RAILING)

#: IfcStairTypeEnum names the extraction and the templates use
STAIR_TYPES = (
    "STRAIGHT_RUN_STAIR",
    "TWO_STRAIGHT_RUN_STAIR",
    "QUARTER_TURN_STAIR",
    "HALF_TURN_STAIR",
    "TWO_QUARTER_TURN_STAIR",
    "THREE_QUARTER_TURN_STAIR",
    "QUARTER_WINDING_STAIR",
    "HALF_WINDING_STAIR",
    "SPIRAL_STAIR",
    "NOTDEFINED",
)


@dataclass(frozen=True)
class Tolerances:
    """Geometric tolerances, in metres unless named otherwise."""

    #: two horizontal patches closer than this in z are one level
    level_merge: float = 0.03
    #: a horizontal patch's normal may lean this much (radians) from +z
    horizontal_angle: float = 0.17
    #: storey height = sum of risers within this
    storey_height: float = 0.01
    #: equal parameters within this count as equal
    equality: float = 1e-4


DEFAULT_TOLERANCES = Tolerances()
