"""The thesis's own parameter extraction (section 3.3.1, Table 3), kept as the
``method="thesis"`` baseline so that the benchmark can show both side by side.

1. a plan grid of ``cell`` metres; every cell takes the highest z of its points
   ("shifting the staircase upwards": only the top surfaces remain);
2. the cell elevations are grouped at the peaks of their histogram (the most
   frequent z values, at least ``group_gap`` apart); groups much bigger than the
   typical one are the landings;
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

Deviations from the thesis, all in its favour: railings are removed by their
label instead of by inspecting DBSCAN clusters by hand, the run axis of a part
is chosen automatically (the thesis fixed it per dataset), and the step groups
are histogram peaks rather than the thesis's 0.1625 m band (which merges risers
lower than that, and which the scattered riser-top cells of a TLS scan bridge).
"""

from __future__ import annotations

import math

import numpy as np

from ..constants import Label
from ..errors import ExtractionError
from ..types import Flight, Landing, Measured, PointCloud, StairParameters
from .geometry import cell_keys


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
    landing_ratio: float = 2.0,
    min_group_cells: int = 3,
    name: str = "",
) -> StairParameters:
    """Measure a staircase the thesis's way (axis-aligned, min/max formulas).

    Parameters
    ----------
    cloud, labels, index : as :func:`scan2ifc.stairs.extract_stair`.
    cell : grid cell of the max-z grid (metres).
    group_gap : smallest distance between two step levels (metres).
    landing_ratio : a group with this many times the median group's cells is a landing.
    min_group_cells : smaller groups are noise.
    """
    index = np.asarray(index)
    src = cloud.source or "cloud"
    if labels is not None:
        index = index[np.asarray(labels)[index] != int(Label.RAILING)]
    if len(index) < 20:
        raise ExtractionError(f"{src}: too few stair points for the thesis method")
    origin = cloud.offset + np.round(np.median(cloud.xyz[index] - cloud.offset, axis=0))
    local = cloud.xyz[index] - origin
    xy, zc, _ = _grid_max_z(local[:, :2], local[:, 2], cell)
    # step levels: the peaks of the histogram of cell elevations (the most
    # frequent z values); each cell joins the nearest peak within half the gap
    from scipy.ndimage import gaussian_filter1d
    from scipy.signal import find_peaks

    bin_ = 0.01
    lo = zc.min() - bin_
    hist = np.bincount(((zc - lo) / bin_).astype(int)).astype(float)
    peaks, _ = find_peaks(gaussian_filter1d(hist, 0.7), height=min_group_cells, distance=max(1, int(group_gap / bin_)))
    levels = lo + (peaks + 0.5) * bin_
    groups = []
    if len(levels):
        nearest = np.abs(zc[:, None] - levels[None, :]).argmin(axis=1)
        close = np.abs(zc - levels[nearest]) <= group_gap / 2
        for k in range(len(levels)):
            g = np.flatnonzero(close & (nearest == k))
            if len(g) >= min_group_cells:
                groups.append(g)
    if len(groups) < 2:
        raise ExtractionError(f"{src}: fewer than two step levels in the max-z grid")
    sizes = np.array([len(g) for g in groups])
    gz = np.array([float(zc[g].mean()) for g in groups])
    landing_groups = [i for i in range(len(groups) - 1) if sizes[i] >= landing_ratio * np.median(sizes)]
    # parts: a = up to and including landing 1, b = up to landing 2, ..., last = above the last landing
    cuts = landing_groups + [len(groups) - 1]
    parts, lo = [], 0
    for c in cuts:
        if c >= lo:
            parts.append(list(range(lo, c + 1)))
        lo = c + 1
    flights, frames = [], []
    for pi, part in enumerate(parts):
        ends_on_landing = pi < len(parts) - 1
        cells = np.concatenate([groups[i] for i in part])
        steps = [i for i in part if not (ends_on_landing and i == part[-1])]
        tcells = np.concatenate([groups[i] for i in steps]) if steps else cells
        # run axis: the plan axis the step elevations rise along
        cx = np.corrcoef(xy[tcells, 0], zc[tcells])[0, 1] if len(tcells) > 2 else 0.0
        cy = np.corrcoef(xy[tcells, 1], zc[tcells])[0, 1] if len(tcells) > 2 else 0.0
        cx, cy = np.nan_to_num(cx), np.nan_to_num(cy)
        axis = 0 if abs(cx) >= abs(cy) else 1
        sign = 1.0 if (cx if axis == 0 else cy) >= 0 else -1.0
        lat = 1 - axis
        width = float(xy[cells, lat].max() - xy[cells, lat].min())
        length = float(xy[cells, axis].max() - xy[cells, axis].min())
        if ends_on_landing:
            length -= width
        n = len(part)
        zmin, zmax = float(zc[cells].min()), float(zc[cells].max())
        # Height = max - min + tread height with tread height = Height / steps
        height = (zmax - zmin) * n / (n - 1) if n > 1 else zmax - zmin
        riser = height / n
        going = length / n
        direction = np.zeros(2)
        direction[axis] = sign
        start = np.zeros(2)
        start[axis] = xy[tcells, axis].min() if sign > 0 else xy[tcells, axis].max()
        start[lat] = 0.5 * (xy[cells, lat].max() + xy[cells, lat].min())
        z0 = zmin - riser
        end = start + direction * going * (n - 1)
        o = origin
        unc = cell / math.sqrt(12)
        flights.append(
            Flight(
                risers=n,
                treads=n - 1,
                riser_heights=tuple([riser] * n),
                goings=tuple([going] * (n - 1)),
                riser_height=Measured(riser, unc / n, n, 0.0),
                going=Measured(going, unc / max(n, 1), max(n - 1, 0), 0.0),
                width=Measured(width, unc, len(cells), 0.0),
                direction=(float(direction[0]), float(direction[1])),
                start=(float(start[0] + o[0]), float(start[1] + o[1]), float(z0 + o[2])),
                end=(float(end[0] + o[0]), float(end[1] + o[1]), float(z0 + height + o[2])),
            )
        )
    landings = []
    for k, gi in enumerate(landing_groups[: len(flights) - 1]):
        g = groups[gi]
        x0, y0 = xy[g].min(axis=0)
        x1, y1 = xy[g].max(axis=0)
        o = origin
        landings.append(
            Landing(
                elevation=Measured(float(gz[gi] + o[2]), float(zc[g].std() / math.sqrt(len(g))), len(g), float(zc[g].std())),
                outline=((x0 + o[0], y0 + o[1]), (x1 + o[0], y0 + o[1]), (x1 + o[0], y1 + o[1]), (x0 + o[0], y1 + o[1])),
                flight_below=k,
                flight_above=k + 1,
            )
        )
    from .extract import classify_stair

    stair_type, turn = classify_stair(flights, landings)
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
