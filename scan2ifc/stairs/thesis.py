"""The thesis's own parameter extraction (section 3.3.1, Table 3), kept as the
``method="thesis"`` baseline so that the benchmark can show both side by side.

1. a plan grid of ``cell`` metres; every point takes the highest z of its cell
   ("shifting the staircase upwards": only the top surfaces remain), keeping
   its own plan position;
2. the step levels are the most frequent elevations: the peaks of the
   histogram of the cells' elevations, at least ``group_gap`` apart; the
   landings are the levels that hold a patch much bigger than a tread;
3. the stair is cut at the landings into parts a, b, c...; per part, with its
   run along the plan axis (x or y) its elevations rise along:

   ==========  ================================================
   width       max - min across the run
   length      max - min along the run (minus the width when the part ends on a landing)
   height      max(z) - min(z) + tread height
   steps       number of elevation groups
   riser       height / steps
   going       length / steps
   ==========  ================================================

What the thesis left to inspection by eye is automated here, each in the way
closest to its text: railings are removed by their label instead of by
picking DBSCAN clusters by hand; the run axis of a part is the plan axis its
elevations rise along (the thesis fixed it per dataset); a level counts as a
step when it holds a planar surface (at least ``min_share`` of the cells a
well-seen level holds: a few cells topped by a riser face or a stringer are
not a step; the thesis's groups are "planar surfaces", its Figure 12); a
level is a landing when its cells spread at least ``landing_depth`` across
their narrower principal direction (the thesis read the landings off its
histogram as the highest peaks, which on a scan with uneven cover are just
as often the best-seen treads). The histogram counts cells, not points, so
that the scanner's uneven density does not pick the levels. The thesis's
0.1625 m band for the step groups is not used: it merges risers lower than
that, and nothing in the text says how it was anchored.

Convention: the thesis counts the step groups of a part; a part that ends on
a landing has as many risers as groups (the landing is the top one's
arrival), the last part one more: it arrives on the floor above, which is not
among the stair points. Its riser height and going are the thesis's formulas
unchanged.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ..constants import Label
from ..errors import ExtractionError
from ..types import Flight, Landing, Measured, PointCloud, StairParameters
from .geometry import cell_keys
from .stair_type import ifc_stair_type

#: fewer (non-railing) points than this cannot be measured
MIN_POINTS = 20
#: bin of the histogram of cell elevations and its smoothing (metres, bins)
LEVEL_BIN, LEVEL_SMOOTH = 0.01, 0.7


def _grid_max_z(xy: np.ndarray, z: np.ndarray, cell: float):
    keys = cell_keys(xy, cell)
    order = np.lexsort((z, keys))
    k_sorted = keys[order]
    last = np.r_[k_sorted[1:] != k_sorted[:-1], True]
    top = order[last]  # highest point of each cell
    centres = (np.floor(xy[top] / cell) + 0.5) * cell
    counts = np.diff(np.r_[0, np.flatnonzero(last) + 1])
    return centres, z[top], counts


def extract_stair_thesis(
    cloud: PointCloud,
    labels: np.ndarray | None,
    index: np.ndarray,
    *,
    cell: float = 0.05,
    group_gap: float = 0.05,
    min_group_cells: int = 3,
    min_share: float = 0.25,
    landing_depth: float = 0.6,
    name: str = "",
) -> StairParameters:
    """Measure a staircase the thesis's way (axis-aligned, min/max formulas).

    Parameters
    ----------
    cloud, labels, index : as :func:`scan2ifc.stairs.extract_stair`.
    cell : grid cell of the max-z grid (metres).
    group_gap : smallest distance between two step levels (metres).
    min_group_cells : smaller groups are noise.
    min_share : a step level holds at least this share of the cells of a well-seen
        level (the 75th percentile of the levels' cell counts).
    landing_depth : a level whose cells spread this far (metres) across their
        narrower principal direction is a landing, not a tread.
    """
    index = np.asarray(index)
    src = cloud.source or "cloud"
    if labels is not None:
        index = index[np.asarray(labels)[index] != int(Label.RAILING)]
    if len(index) < MIN_POINTS:
        raise ExtractionError(f"{src}: too few stair points for the thesis method")
    origin = cloud.offset + np.round(np.median(cloud.xyz[index] - cloud.offset, axis=0))
    local = cloud.xyz[index] - origin
    pxy = local[:, :2]
    keys = cell_keys(pxy, cell)
    _, cell_of = np.unique(keys, return_inverse=True)
    xy, zc, _ = _grid_max_z(pxy, local[:, 2], cell)  # one row per cell, in the order of np.unique(keys)
    groups = _step_groups(zc, group_gap, min_group_cells, min_share)
    if len(groups) < 2:
        raise ExtractionError(f"{src}: fewer than two step levels in the max-z grid")
    # the points of each group's cells, at the cell's max z (their own plan position)
    members = [np.flatnonzero(np.isin(cell_of, g)) for g in groups]
    gz = np.array([float(zc[g].mean()) for g in groups])
    landing_groups = [i for i in range(len(groups) - 1) if _narrow_spread(pxy[members[i]]) >= landing_depth]
    parts = _parts(landing_groups, len(groups))
    flights = [_part_flight(pxy, members, gz, part, pi < len(parts) - 1, origin, cell) for pi, part in enumerate(parts)]
    landings = []
    for k, gi in enumerate(landing_groups[: len(flights) - 1]):
        g = groups[gi]
        x0, y0 = pxy[members[gi]].min(axis=0)
        x1, y1 = pxy[members[gi]].max(axis=0)
        o = origin
        landings.append(
            Landing(
                elevation=Measured(float(gz[gi] + o[2]), float(zc[g].std() / math.sqrt(len(g))), len(g), float(zc[g].std())),
                outline=((x0 + o[0], y0 + o[1]), (x1 + o[0], y0 + o[1]), (x1 + o[0], y1 + o[1]), (x0 + o[0], y1 + o[1])),
                flight_below=k,
                flight_above=k + 1,
            )
        )
    stair_type, turn = ifc_stair_type(flights, landings)
    return StairParameters(
        flights=tuple(flights),
        landings=tuple(landings),
        bottom_elevation=Measured(flights[0].start[2], flights[0].riser_height.uncertainty, 0, 0.0),
        top_elevation=Measured(flights[-1].end[2], flights[-1].riser_height.uncertainty, 0, 0.0),
        stair_type=stair_type,
        turn=turn,
        point_count=int(len(index)),
        method="thesis",
        name=name,
    )


def _step_groups(zc: np.ndarray, group_gap: float, min_group_cells: int, min_share: float) -> list[np.ndarray]:
    """The step levels: the peaks of the histogram of cell elevations (the most
    frequent z values); each cell joins the nearest peak within half the gap.
    Each group is the cells of one level, bottom to top."""
    # (imported here: scipy.signal costs some 35 MB and 360 modules, and only this baseline needs it)
    from scipy.signal import find_peaks

    lo = zc.min() - LEVEL_BIN
    hist = np.bincount(((zc - lo) / LEVEL_BIN).astype(int)).astype(float)
    peaks, _ = find_peaks(gaussian_filter1d(hist, LEVEL_SMOOTH), height=min_group_cells,
                          distance=max(1, int(group_gap / LEVEL_BIN)))
    levels = lo + (peaks + 0.5) * LEVEL_BIN
    groups = []
    if len(levels):
        nearest = np.abs(zc[:, None] - levels[None, :]).argmin(axis=1)
        close = np.abs(zc - levels[nearest]) <= group_gap / 2
        for k in range(len(levels)):
            g = np.flatnonzero(close & (nearest == k))
            if len(g) >= min_group_cells:
                groups.append(g)
    if groups:
        big = float(np.quantile([len(g) for g in groups], 0.75))
        groups = [g for g in groups if len(g) >= min_share * big]
    return groups


def _narrow_spread(xy: np.ndarray) -> float:
    """Spread of plan points across their narrower principal direction: the 5-95 %
    range scaled to the whole (a few stray cells at the same level must not make
    a tread a landing)."""
    p = xy - xy.mean(axis=0)
    _, v = np.linalg.eigh(p.T @ p)
    lo_, hi_ = np.quantile(p @ v[:, 0], [0.05, 0.95])
    return float(hi_ - lo_) / 0.9


def _parts(landing_groups: list[int], n_groups: int) -> list[list[int]]:
    """The parts a, b, ...: the levels up to and including landing 1, up to landing 2,
    ..., and above the last landing. A part needs two levels for its height
    formula: a lone level (two landings in a row, a landing at the top) belongs to the part below."""
    cuts = landing_groups + [n_groups - 1]
    parts, lo = [], 0
    for c in cuts:
        if c >= lo:
            parts.append(list(range(lo, c + 1)))
        lo = c + 1
    merged = []
    for part in parts:
        if merged and len(part) < 2:
            merged[-1] = merged[-1] + part
        else:
            merged.append(part)
    return merged


def _run_axis(pxy: np.ndarray, tpts: np.ndarray, zp: np.ndarray, several: bool) -> tuple[int, float]:
    """The plan axis (0: x, 1: y) the step elevations rise along, and the sense (+1, -1)."""
    cx = np.corrcoef(pxy[tpts, 0], zp)[0, 1] if several else 0.0
    cy = np.corrcoef(pxy[tpts, 1], zp)[0, 1] if several else 0.0
    cx, cy = np.nan_to_num(cx), np.nan_to_num(cy)
    axis = 0 if abs(cx) >= abs(cy) else 1
    return axis, 1.0 if (cx if axis == 0 else cy) >= 0 else -1.0


def _part_flight(pxy, members, gz, part: list[int], ends_on_landing: bool, origin, cell: float) -> Flight:
    """One part measured by the thesis's formulas (see the module docstring)."""
    pts = np.concatenate([members[i] for i in part])
    steps = [i for i in part if not (ends_on_landing and i == part[-1])]
    tpts = np.concatenate([members[i] for i in steps]) if steps else pts
    zp = np.concatenate([np.full(len(members[i]), gz[i]) for i in steps]) if steps else np.full(len(pts), gz[part[0]])
    axis, sign = _run_axis(pxy, tpts, zp, len(steps) > 1)
    lat = 1 - axis
    width = float(pxy[pts, lat].max() - pxy[pts, lat].min())
    length = float(pxy[pts, axis].max() - pxy[pts, axis].min())
    if ends_on_landing:
        length -= width
    n = len(part)
    zmin, zmax = float(gz[part].min()), float(gz[part].max())
    # Height = max - min + tread height with tread height = Height / steps
    height = (zmax - zmin) * n / (n - 1) if n > 1 else zmax - zmin
    riser = height / n
    going = length / n
    # our convention counts the riser onto the floor above (see the module docstring)
    risers = n if ends_on_landing else n + 1
    direction = np.zeros(2)
    direction[axis] = sign
    start = np.zeros(2)
    start[axis] = pxy[tpts, axis].min() if sign > 0 else pxy[tpts, axis].max()
    start[lat] = 0.5 * (pxy[pts, lat].max() + pxy[pts, lat].min())
    z0 = zmin - riser
    end = start + direction * going * (risers - 1)
    o = origin
    unc = cell / math.sqrt(12)
    return Flight(
        risers=risers,
        treads=risers - 1,
        riser_heights=tuple([riser] * risers),
        goings=tuple([going] * (risers - 1)),
        riser_height=Measured(riser, unc / n, n, 0.0),
        going=Measured(going, unc / max(n, 1), max(risers - 1, 0), 0.0),
        width=Measured(width, unc, len(pts), 0.0),
        direction=(float(direction[0]), float(direction[1])),
        start=(float(start[0] + o[0]), float(start[1] + o[1]), float(z0 + o[2])),
        end=(float(end[0] + o[0]), float(end[1] + o[1]), float(z0 + riser * risers + o[2])),
    )
