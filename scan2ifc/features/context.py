"""Surface-context features: what a point's surface is part of, from its xy
columns and the horizontal surfaces just above and below it.

Two questions the eigenvalue features of a neighbourhood cannot answer:

* how tall is the vertical surface a point lies on (``vertical_run``,
  ``vertical_run_wide``)? A wall runs from floor to ceiling; a slab edge, a
  riser, a cabinet's front or a railing's post stops well short;
* is it sandwiched between horizontal surfaces facing away from it
  (``floor_above`` ... ``ceiling_below``)? The rim of a slab has its top
  (facing up) just above and its underside (facing down) just below; a wall
  under a ceiling has the ceiling above it, facing down; a piece of furniture
  has its top just above.

The settings are fixed here (not per call) so that a model's feature names
pin what they mean.
"""

from __future__ import annotations

import numpy as np

from . import _context as KC
from . import _kernels as K

#: the vertical-run features, in order
RUN_FEATURES = ("vertical_run", "vertical_run_wide")
#: the sandwich features, in order (the share of the points around a point
#: that lie on upward- / downward-facing horizontal surfaces just above / below)
SURFACE_FEATURES = ("floor_above", "floor_below", "ceiling_above", "ceiling_below")
#: (xy column side, largest vertical gap inside a run) in metres, per run feature
RUN_COLUMNS = ((0.1, 0.12), (0.2, 0.2))
#: a point lies on a vertical surface for the runs when its verticality (at the
#: smallest scale) is above this
VERTICAL = 0.7
#: the sandwich boxes: half side in plan, the band around the point's own z
#: that is neither above nor below, the depth of the layers above and below,
#: the grid they are snapped to (plan, height) and the height of the slabs the
#: grid is built for one at a time (metres)
REACH, LIFT, DEPTH = 0.5, 0.03, 0.4
CELL_XY, CELL_Z, SLAB = 0.1, 0.05, 2.0


def vertical_runs(pts: np.ndarray, vertical: np.ndarray) -> np.ndarray:
    """(m, 2) float32: for every point on a vertical surface (``vertical``
    True), the height of the contiguous stretch of vertical-surface points in
    its xy column (:data:`RUN_COLUMNS`); 0 elsewhere."""
    out = np.zeros((len(pts), len(RUN_COLUMNS)), np.float32)
    idx = np.flatnonzero(vertical)
    if len(idx) == 0:
        return out
    p = np.ascontiguousarray(pts[idx])
    z = np.ascontiguousarray(p[:, 2])
    for c, (side, gap) in enumerate(RUN_COLUMNS):
        key, _, _ = K.column_keys(p, 1.0 / side)
        order = K.stable_argsort(key)  # the kernel sorts each column by z itself
        bounds = K.run_bounds(key[order])
        out[idx, c] = KC.column_runs(z, order, bounds, np.float32(gap))
    return out


def surface_sandwich(pts: np.ndarray, upward: np.ndarray, downward: np.ndarray) -> np.ndarray:
    """(m, 4) float32: the share of the points within :data:`REACH` in plan and
    :data:`DEPTH` in height of each point that lie on upward-facing
    (``upward``) and downward-facing (``downward``) horizontal surfaces in the
    layer above it and in the layer below it (:data:`SURFACE_FEATURES`)."""
    pts = np.ascontiguousarray(pts, np.float32)
    kind = np.zeros(len(pts), np.int8)
    kind[upward] = 1
    kind[downward & ~upward] = 2
    return KC.surface_boxes(pts, kind, REACH, LIFT, DEPTH, CELL_XY, CELL_Z, SLAB)
