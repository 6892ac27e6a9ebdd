"""A 2.5D elevation map of a staircase, as a legged robot builds one: one height per cell
of a regular plan grid (the top surface under the cell), so riser faces never appear.

The map is sampled top-down: one vertical ray per cell, cast from a little above the
walking line (so the slab over the floor in front of the stair and the ceiling stay out
of it), and the first surface it meets gives the cell's height, with a little noise.
"""

from __future__ import annotations

import numpy as np

from ..constants import Label
from ..errors import check_param
from ..types import PointCloud
from .scanner import _Caster, class_colors


def _walk_height(f, a: np.ndarray) -> np.ndarray:
    """Height of a flight's walking line at ``a`` metres along it (the floor before it,
    the arrival beyond it)."""
    run = float(np.sum(f.goings))
    rise = float(np.sum(f.riser_heights))
    return f.start[2] + np.clip(a / max(run, 1e-6), 0.0, 1.0) * rise


def _grid_cells(st, origin: np.ndarray, *, cell: float, margin: float, side_margin: float) -> np.ndarray:
    """(n, 2) world plan positions of the centres of the grid's cells: a ``cell`` grid in the
    scene's frame over the flights (with their margins) and the landings."""
    corners = []
    for f in st.flights:
        d = np.asarray(f.direction, float)
        left = np.array([-d[1], d[0]])
        run = float(np.sum(f.goings))
        h = f.width.value / 2 + side_margin
        s = np.asarray(f.start[:2], float)
        for a in (-margin, run + margin):
            for c in (-h, h):
                corners.append(s + d * a + left * c)
    for lnd in st.landings:
        corners += [np.asarray(p, float) for p in lnd.outline]
    corners = np.asarray(corners) - origin[:2]
    lo = np.floor(corners.min(axis=0) / cell) * cell
    hi = np.ceil(corners.max(axis=0) / cell) * cell
    gx = np.arange(lo[0] + cell / 2, hi[0], cell)
    gy = np.arange(lo[1] + cell / 2, hi[1], cell)
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel()]) + origin[:2]


def _ray_start_heights(st, P: np.ndarray, *, margin: float, side_margin: float, clearance: float) -> np.ndarray:
    """(n,) the height each cell's ray starts from: ``clearance`` above the highest walking
    line (flight or landing) over the cell; -inf where none is."""
    start = np.full(len(P), -np.inf)
    for f in st.flights:
        d = np.asarray(f.direction, float)
        left = np.array([-d[1], d[0]])
        rel = P - np.asarray(f.start[:2], float)
        a, c = rel @ d, rel @ left
        run = float(np.sum(f.goings))
        inside = (a >= -margin) & (a <= run + margin) & (np.abs(c) <= f.width.value / 2 + side_margin)
        start[inside] = np.maximum(start[inside], _walk_height(f, a[inside]) + clearance)
    for lnd in st.landings:
        poly = np.asarray(lnd.outline, float)
        inside = np.ones(len(P), bool)
        for i in range(len(poly)):
            e = poly[(i + 1) % len(poly)] - poly[i]
            r = P - poly[i]
            inside &= (e[0] * r[:, 1] - e[1] * r[:, 0]) >= -1e-9  # counter-clockwise outline
        start[inside] = np.maximum(start[inside], lnd.elevation.value + clearance)
    return start


def _cast_down(scene, P: np.ndarray, start: np.ndarray, origin: np.ndarray):
    """The distance ``t`` (float32, inf for a miss) and the triangle ``tri`` (int64) of one
    vertical ray per cell, cast straight down from ``start``."""
    caster = _Caster(scene.vertices - origin, scene.triangles)
    org = np.column_stack([P - origin[:2], start - origin[2]]).astype(np.float32)
    # one ray per cell, straight down: cast them as rays from their own origins
    t = np.empty(len(P), np.float32)
    tri = np.empty(len(P), np.int64)
    o3d = caster._o3d
    rays = np.zeros((len(P), 6), np.float32)
    rays[:, :3] = org
    rays[:, 5] = -1.0
    ans = caster.scene.cast_rays(o3d.core.Tensor(rays))
    t[:] = ans["t_hit"].numpy()
    tri[:] = ans["primitive_ids"].numpy().astype(np.int64)
    return t, tri


def elevation_map(scene, *, stair: int = 0, cell: float = 0.02, margin: float = 0.6, side_margin: float = 0.15,
                  clearance: float = 0.6, noise: float = 0.003, seed: int = 0,
                  source: str = "synth:elevation") -> PointCloud:
    """The elevation map (one point per cell of a ``cell`` metre grid) over one staircase.

    Parameters
    ----------
    scene : a :class:`scan2ifc.synth.Scene`
    stair : which staircase of the scene
    cell : grid step, metres (the cells are squares in the scene's world axes)
    margin : the map reaches this far before each flight's foot and beyond its top
    side_margin : and this far beside each flight
    clearance : each cell's ray starts this high above the walking line
    noise : 1 sigma height noise, metres

    Returns
    -------
    PointCloud
        one point per cell that saw a surface, at the cell's centre and the surface's
        height; attributes ``label``, ``instance``, ``rgb``, ``intensity``, ``scan_index``
        and ``triangle``; ``offset`` is the scene's origin.
    """
    check_param(cell > 0, "cell", "elevation_map", "a float in (0, inf)", cell)
    check_param(0 <= stair < len(scene.stairs), "stair", "elevation_map",
                f"an index below {len(scene.stairs)}", stair)
    st = scene.stairs[stair]
    origin = np.asarray(scene.origin, float)
    P = _grid_cells(st, origin, cell=cell, margin=margin, side_margin=side_margin)
    start = _ray_start_heights(st, P, margin=margin, side_margin=side_margin, clearance=clearance)
    keep = np.isfinite(start)
    P, start = P[keep], start[keep]
    t, tri = _cast_down(scene, P, start, origin)
    # a ray that started inside a slab meets its underside: a robot's map has no ceiling
    hit = np.isfinite(t) & (scene.triangle_label[np.maximum(tri, 0)] != int(Label.CEILING))
    rng = np.random.default_rng([int(seed), 0xE1E7])
    z = start[hit] - t[hit].astype(np.float64) + rng.normal(0.0, noise, int(hit.sum()))
    xyz = np.column_stack([P[hit], z])
    tri = tri[hit]
    colors = class_colors(scene.triangle_label) if scene.triangle_color is None else scene.triangle_color
    attrs = {
        "label": scene.triangle_label[tri].astype(np.uint8),
        "instance": scene.triangle_instance[tri].astype(np.int32),
        "rgb": np.asarray(colors, np.uint8)[tri],
        "intensity": np.full(len(tri), 0.5, np.float32),
        "scan_index": np.zeros(len(tri), np.int32),
        "triangle": tri.astype(np.int32),
    }
    return PointCloud(xyz, attrs, offset=origin.copy(), source=source)
