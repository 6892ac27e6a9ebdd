"""Wider variety of what stands in a scene besides the staircase (``build_scene(props=True)``).

The point classifier learned our own scenes too well: square or round columns of
0.3-0.5 m standing free, five kinds of furniture, walls that are flat and plain. On
another generator's stairwells it called most columns, much furniture and railings wall.
This module adds, from a random stream of its own (so ``props=False`` scenes stay what
they were):

* columns round, square and rectangular, 0.2-0.8 m, free-standing, in rows, and
  against walls (pilasters);
* furniture of more kinds and sizes: sofas, desks, wardrobes, round tables, stools,
  benches, bins, low cabinets, against walls and free;
* wall features that are still Wall: radiators, pipes (vertical and horizontal), door
  frames and skirting boards, so that "flat and vertical" is not the only wall;
* wall-mounted handrails (Railing) along corridor walls, and guard railings around the
  stair opening in every style (:data:`GUARD_STYLES`).

Labels follow the issue's scheme: pipes, radiators and frames belong to the wall they are
fixed to.
"""

from __future__ import annotations

import math

import numpy as np

from ..constants import Label
from ._mesh import MeshBuilder

#: guard railing styles around a stair opening: vertical balusters, horizontal bars,
#: a glass panel, a solid (plate or masonry) panel
GUARD_STYLES = ("balusters", "bars", "glass", "solid")

FURNITURE_KINDS = ("sofa", "desk", "wardrobe", "round_table", "stool", "bench", "bin", "low_cabinet")
_FURN_COLORS = ((120, 82, 50), (60, 70, 90), (200, 200, 196), (140, 30, 30), (40, 40, 44), (170, 150, 110),
                (90, 120, 80), (210, 190, 150))


def props_rng(seed: int, part: int) -> np.random.Generator:
    """The random stream of the props of one part of a scene (0: corridor, 1+: stairwell i)."""
    return np.random.default_rng([int(seed), 0x9A0B5, int(part)])


def _free(rect, taken, gap=0.1) -> bool:
    x0, y0, x1, y1 = rect
    return not any(x0 < r[2] + gap and r[0] < x1 + gap and y0 < r[3] + gap and r[1] < y1 + gap for r in taken)


def _color(rng, palette=_FURN_COLORS):
    base = np.asarray(palette[int(rng.integers(len(palette)))], float)
    return tuple(int(c) for c in np.clip(base + rng.normal(0, 10, 3), 0, 255))


def _column(mb: MeshBuilder, shape: str, cx: float, cy: float, sx: float, sy: float, heights, color) -> None:
    for zb, ht in heights:
        if shape == "round":
            mb.cylinder((cx, cy), sx / 2, zb, zb + ht, Label.COLUMN, 0, color, sides=24)
        else:
            mb.box((cx - sx / 2, cy - sy / 2, zb), (cx + sx / 2, cy + sy / 2, zb + ht), Label.COLUMN, 0, color)


def _column_size(rng) -> tuple[str, float, float]:
    shape = str(rng.choice(["round", "square", "rect"], p=[0.4, 0.35, 0.25]))
    s = float(rng.uniform(0.2, 0.8))
    t = s if shape != "rect" else float(rng.uniform(0.2, 0.8))
    return shape, s, t


def columns(mb: MeshBuilder, rng, room, heights, taken: list, color) -> None:
    """Free-standing columns, a row of them, and pilasters against the walls of ``room``."""
    x0, y0, x1, y1 = room
    for layout in ("free", "row", "wall"):
        if rng.random() < 0.35:
            continue
        shape, sx, sy = _column_size(rng)
        for _try in range(20):
            if layout == "wall":
                side = int(rng.integers(4))
                cx = float(rng.uniform(x0 + sx, x1 - sx)) if side < 2 else (x0 + sx / 2 if side == 2 else x1 - sx / 2)
                cy = (y0 + sy / 2 if side == 0 else y1 - sy / 2) if side < 2 else float(rng.uniform(y0 + sy, y1 - sy))
                centres = [(cx, cy)]
            else:
                n = 1 if layout == "free" else int(rng.integers(2, 5))
                along_y = (y1 - y0) >= (x1 - x0)
                step = float(rng.uniform(1.5, 3.0))
                cx = float(rng.uniform(x0 + 0.6 + sx / 2, x1 - 0.6 - sx / 2))
                cy = float(rng.uniform(y0 + 0.6 + sy / 2, y1 - 0.6 - sy / 2))
                centres = [(cx, cy + k * step) if along_y else (cx + k * step, cy) for k in range(n)]
            rects = [(c[0] - sx / 2, c[1] - sy / 2, c[0] + sx / 2, c[1] + sy / 2) for c in centres]
            inside = all(r[0] >= x0 - 1e-9 and r[2] <= x1 + 1e-9 and r[1] >= y0 - 1e-9 and r[3] <= y1 + 1e-9
                         for r in rects)
            if not inside or not all(_free(r, taken, 0.15 if layout != "wall" else 0.02) for r in rects):
                continue
            for (cx, cy), r in zip(centres, rects):
                taken.append(r)
                _column(mb, shape, cx, cy, sx, sy, heights, color)
            break


def _against_wall(rng, room, w: float, d: float):
    """A plan rectangle of ``w`` along a random wall of ``room``, ``d`` deep, 1-3 cm off it."""
    x0, y0, x1, y1 = room
    side = int(rng.integers(4))
    off = float(rng.uniform(0.01, 0.03))
    if side == 0:
        px = float(rng.uniform(x0, x1 - w))
        return (px, y0 + off, px + w, y0 + off + d)
    if side == 1:
        px = float(rng.uniform(x0, x1 - w))
        return (px, y1 - off - d, px + w, y1 - off)
    if side == 2:
        py = float(rng.uniform(y0, y1 - w))
        return (x0 + off, py, x0 + off + d, py + w)
    py = float(rng.uniform(y0, y1 - w))
    return (x1 - off - d, py, x1 - off, py + w)


_SIZES = {  # kind: (width range, depth range, against a wall)
    "sofa": ((1.4, 2.4), (0.8, 1.0), 0.7), "desk": ((1.0, 1.8), (0.6, 0.8), 0.6),
    "wardrobe": ((0.8, 2.0), (0.5, 0.65), 1.0), "round_table": ((0.6, 1.2), None, 0.0),
    "stool": ((0.3, 0.4), None, 0.0), "bench": ((1.0, 2.0), (0.3, 0.45), 0.5),
    "bin": ((0.25, 0.45), None, 0.5), "low_cabinet": ((0.6, 1.6), (0.35, 0.5), 0.9),
}


def furniture(mb: MeshBuilder, rng, room, z: float, height: float, taken: list, count: int) -> None:
    """``count`` pieces of :data:`FURNITURE_KINDS` on the floor at ``z`` of ``room``."""
    x0, y0, x1, y1 = room
    for _ in range(count):
        kind = str(rng.choice(FURNITURE_KINDS))
        (wlo, whi), drange, p_wall = _SIZES[kind]
        col = _color(rng)
        for _try in range(20):
            w = float(rng.uniform(wlo, whi))
            d = w if drange is None else float(rng.uniform(*drange))
            if x1 - x0 < max(w, d) + 0.2 or y1 - y0 < max(w, d) + 0.2:
                break
            if rng.random() < p_wall:
                rect = _against_wall(rng, room, w, d)
            else:
                px, py = float(rng.uniform(x0 + 0.05, x1 - w - 0.05)), float(rng.uniform(y0 + 0.05, y1 - d - 0.05))
                rect = (px, py, px + w, py + d)
            if not _free(rect, taken):
                continue
            taken.append(rect)
            _piece(mb, kind, rect, z, min(height - 0.2, 2.3), col, rng)
            break


def _piece(mb: MeshBuilder, kind: str, rect, z: float, top: float, col, rng) -> None:
    lab = Label.FURNITURE
    px, py, qx, qy = rect
    cx, cy, r = (px + qx) / 2, (py + qy) / 2, (qx - px) / 2
    if kind == "sofa":
        seat = float(rng.uniform(0.38, 0.46))
        mb.box((px, py, z + 0.1), (qx, qy, z + seat), lab, 0, col)
        back_y = (py, py + 0.2) if rng.random() < 0.5 else (qy - 0.2, qy)
        mb.box((px, back_y[0], z + seat), (qx, back_y[1], z + seat + 0.4), lab, 0, col)
        for ax in ((px, px + 0.18), (qx - 0.18, qx)):
            mb.box((ax[0], py, z + seat), (ax[1], qy, z + seat + 0.2), lab, 0, col)
        for lx in (px + 0.05, qx - 0.1):
            mb.box((lx, py + 0.05, z), (lx + 0.05, qy - 0.05, z + 0.1), lab, 0, col)
    elif kind == "desk":
        h = float(rng.uniform(0.7, 0.78))
        mb.box((px, py, z + h - 0.03), (qx, qy, z + h), lab, 0, col)
        mb.box((px, py, z), (px + 0.4, qy, z + h - 0.03), lab, 0, col)  # drawers
        mb.box((qx - 0.04, py, z), (qx, qy, z + h - 0.03), lab, 0, col)
    elif kind in ("wardrobe", "low_cabinet"):
        h = float(rng.uniform(1.7, top)) if kind == "wardrobe" else float(rng.uniform(0.45, 0.9))
        mb.box((px, py, z + 0.05), (qx, qy, z + h), lab, 0, col)
        mb.box((px + 0.03, py + 0.03, z), (qx - 0.03, qy - 0.03, z + 0.05), lab, 0, col)  # plinth
    elif kind == "round_table":
        h = float(rng.uniform(0.7, 0.76))
        mb.cylinder((cx, cy), r, z + h - 0.03, z + h, lab, 0, col, sides=24)
        mb.cylinder((cx, cy), 0.04, z, z + h - 0.03, lab, 0, col, sides=8)
        mb.cylinder((cx, cy), min(0.3, r * 0.7), z, z + 0.03, lab, 0, col, sides=12)
    elif kind == "stool":
        h = float(rng.uniform(0.45, 0.75))
        mb.cylinder((cx, cy), r, z + h - 0.04, z + h, lab, 0, col, sides=16)
        for a in np.linspace(0, 2 * math.pi, 3, endpoint=False) + float(rng.uniform(0, 1)):
            q = (cx + 0.7 * r * math.cos(a), cy + 0.7 * r * math.sin(a))
            mb.cylinder(q, 0.015, z, z + h - 0.04, lab, 0, col, sides=6)
    elif kind == "bench":
        h = float(rng.uniform(0.42, 0.48))
        mb.box((px, py, z + h - 0.05), (qx, qy, z + h), lab, 0, col)
        for lx in (px + 0.05, qx - 0.1):
            mb.box((lx, py, z), (lx + 0.05, qy, z + h - 0.05), lab, 0, col)
    else:  # bin
        mb.cylinder((cx, cy), r, z, z + float(rng.uniform(0.4, 0.9)), lab, 0, col, sides=16)


def _wall_spots(room):
    """The four inner wall faces of ``room``: (point on the wall, along, inward normal, length)."""
    x0, y0, x1, y1 = room
    return (
        (np.array([x0, y0]), np.array([1.0, 0.0]), np.array([0.0, 1.0]), x1 - x0),
        (np.array([x0, y1]), np.array([1.0, 0.0]), np.array([0.0, -1.0]), x1 - x0),
        (np.array([x0, y0]), np.array([0.0, 1.0]), np.array([1.0, 0.0]), y1 - y0),
        (np.array([x1, y0]), np.array([0.0, 1.0]), np.array([-1.0, 0.0]), y1 - y0),
    )


def _plan_box(mb, a, b, lab, col, z0, z1) -> None:
    """A box between plan points ``a`` and ``b`` (its opposite corners), z0 to z1."""
    mb.box((min(a[0], b[0]), min(a[1], b[1]), z0), (max(a[0], b[0]), max(a[1], b[1]), z1), lab, 0, col)


def wall_features(mb: MeshBuilder, rng, room, heights, color) -> None:
    """Radiators, pipes, skirting boards and frames on the walls of ``room``, labelled Wall;
    and sometimes a wall-mounted handrail (Railing)."""
    lab = Label.WALL
    spots = _wall_spots(room)
    for zb, ht in heights:
        for o, u, n, length in spots:
            if length < 1.0:
                continue
            roll = rng.random()
            s = float(rng.uniform(0.1, max(0.11, length - 1.0)))
            if roll < 0.3:  # a ribbed radiator 12-18 cm up, 6-12 cm deep
                w, d, h = float(rng.uniform(0.5, min(1.6, length - s))), float(rng.uniform(0.06, 0.12)), float(rng.uniform(0.4, 0.8))
                z0 = zb + float(rng.uniform(0.12, 0.18))
                for k in range(max(2, int(w / 0.08))):
                    a = o + u * (s + k * 0.08) + n * 0.03
                    _plan_box(mb, a, a + u * 0.05 + n * d, lab, color, z0, z0 + h)
            elif roll < 0.55:  # a vertical pipe 3-10 cm across, 2-6 cm off the wall
                r = float(rng.uniform(0.015, 0.05))
                c = o + u * s + n * (r + float(rng.uniform(0.02, 0.06)))
                mb.cylinder((c[0], c[1]), r, zb, zb + ht, lab, 0, color, sides=10)
            elif roll < 0.7:  # a horizontal pipe or cable tray high on the wall
                r = float(rng.uniform(0.02, 0.08))
                zc = zb + ht - float(rng.uniform(0.15, 0.5))
                a = o + u * s + n * 0.04
                b = o + u * min(length, s + float(rng.uniform(1.0, 4.0))) + n * (0.04 + 2 * r)
                _plan_box(mb, a, b, lab, color, zc - r, zc + r)
            elif roll < 0.85:  # a door frame standing proud of the wall
                w = float(rng.uniform(0.8, 1.0))
                if s + w + 0.1 < length:
                    for e in (s, s + w):
                        _plan_box(mb, o + u * e, o + u * (e + 0.06) + n * 0.03, lab, color, zb, zb + 2.1)
                    _plan_box(mb, o + u * s, o + u * (s + w + 0.06) + n * 0.03, lab, color, zb + 2.1, zb + 2.16)
            if rng.random() < 0.4:  # skirting board
                _plan_box(mb, o, o + u * length + n * 0.015, lab, color, zb, zb + float(rng.uniform(0.06, 0.12)))
            if rng.random() < 0.15:  # a wall-mounted handrail on brackets
                zc = zb + float(rng.uniform(0.85, 1.0))
                a, b = o + u * s, o + u * min(length, s + float(rng.uniform(1.5, 5.0)))
                off = n * float(rng.uniform(0.06, 0.09))
                mb.beam([*(a + off), zc], [*(b + off), zc], 0.04, Label.RAILING, 0, (64, 66, 70))
                for q in np.linspace(0, 1, max(2, int(np.linalg.norm(b - a) / 1.2) + 1)):
                    p = a + (b - a) * q
                    mb.beam([*(p + n * 0.005), zc - 0.02], [*(p + off), zc - 0.02], 0.015, Label.RAILING, 0,
                            (64, 66, 70))


def guard_railing(mb: MeshBuilder, p0, p1, height: float, style: str, instance: int, col) -> None:
    """One run of guard railing from ``p0`` to ``p1`` (3,) in ``style`` (:data:`GUARD_STYLES`
    without balusters, which :func:`scan2ifc.synth.scene._guard_rails` draws)."""
    lab = Label.RAILING
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    up = np.array([0.0, 0.0, height])
    mb.beam(p0 + up, p1 + up, 0.05, lab, instance, col)
    n_posts = max(1, int(np.ceil(np.linalg.norm(p1 - p0) / 1.2)))
    for k in range(n_posts + 1):
        q = p0 + (p1 - p0) * k / n_posts
        mb.beam(q, q + up, 0.05, lab, instance, col)
    if style == "bars":
        for h in np.linspace(0.12, 0.85, 5):
            mb.beam(p0 + up * h, p1 + up * h, 0.02, lab, instance, col)
    else:  # a panel between the posts: glass 1-2 cm, solid 3-8 cm
        t = 0.015 if style == "glass" else 0.05
        d = p1 - p0
        n = np.array([-d[1], d[0], 0.0]) / max(1e-9, np.linalg.norm(d[:2])) * t / 2
        mb.hexahedron([p0 - n + [0, 0, 0.1], p1 - n + [0, 0, 0.1], p1 + n + [0, 0, 0.1], p0 + n + [0, 0, 0.1],
                       p0 - n + up * 0.95, p1 - n + up * 0.95, p1 + n + up * 0.95, p0 + n + up * 0.95],
                      lab, instance, (150, 170, 175) if style == "glass" else col)


def corridor_props(mb: MeshBuilder, rng, room, heights, taken: list, *, wall_color, column_color) -> None:
    """The props of the corridor (both storeys): columns, furniture, wall features."""
    columns(mb, rng, room, heights, taken, column_color)
    wall_features(mb, rng, room, heights, wall_color)
    for zb, ht in heights:
        furniture(mb, rng, room, zb, ht, list(taken), int(rng.integers(1, 5)))
