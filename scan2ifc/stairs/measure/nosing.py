"""A flight's nosing: how far the treads' front edges stand proud of the riser faces below them.

Measured where a riser's face was seen low down (the riser itself, not a
nosing bar's front) and the tread above it was seen well enough to give its
front edge: the nosing is the median, over those risers, of the face's position
minus the front edge's, along the run. The top riser is left out (its tread is
the landing or floor above, whose edge the stair's design does not project).
"""

from __future__ import annotations

import math

import numpy as np

from ...types import Measured
from .patches import PatchSet
from .risers import EDGE_MIN_SUPPORT, EDGE_SIGMA, RiserFaces

#: the median of n values errs by this factor more than their mean (normal errors)
MEDIAN_EFFICIENCY = math.sqrt(math.pi / 2)


def measure_nosing(faces: RiserFaces, fronts: np.ndarray, tread_patch: list, ps: PatchSet) -> Measured | None:
    """The flight's nosing (metres, + over the riser) from every riser that shows both its face
    and its tread's front edge; None when none does.

    faces : the riser faces of the flight's final pass; fronts : (r,) the front edge of tread
    ``i + 1`` along the run above riser ``i`` (NaN where not seen); tread_patch : per level the
    tread's patch index (None where missing) into ``ps``.
    """
    risers = len(faces.pos)
    values, sigmas = [], []
    for i in range(risers - 1):
        tread = tread_patch[i + 1] if i + 1 < len(tread_patch) else None
        lower = faces.support[i] > 0 and not faces.upper[i]
        if lower and tread is not None and ps[tread].support >= EDGE_MIN_SUPPORT and np.isfinite(fronts[i]):
            values.append(float(faces.pos[i] - fronts[i]))
            sigmas.append(math.hypot(float(faces.sigma[i]), EDGE_SIGMA))
    if not values:
        return None
    v = np.asarray(values)
    value = float(np.median(v))
    # the steps' own scatter where there are enough of them, else what each value is good for
    if len(v) >= 3:
        spread = float(1.4826 * np.median(np.abs(v - value)))
        spread = max(spread, float(np.min(sigmas)) / 2)
    else:
        spread = float(np.sqrt(np.mean(np.square(sigmas))))
    uncertainty = MEDIAN_EFFICIENCY * spread / math.sqrt(len(v))
    residual = float(np.sqrt(np.mean((v - value) ** 2)))
    return Measured(value, uncertainty, len(v), residual)


__all__ = ["measure_nosing"]
