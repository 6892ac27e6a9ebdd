"""Synthetic stairwell scenes: a two-storey building block with one or two
stairwells beside a corridor, as triangle meshes with per-triangle class,
instance and colour, and the exact truth of every staircase.

Layout (building frame, before the random rotation and offset)::

    [stairwell B (mirrored)] | corridor with furniture | [stairwell A]

Each stairwell is built in its staircase's own frame (first flight along +x
from the origin, bottom floor at z = 0), then placed. Stairwell walls carry a
door opening per storey into the corridor. The bottom storey's floor slab, the
slab between the storeys (with the stair opening) and the top storey's ceiling
slab close the block.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..constants import Label
from ..errors import check_param
from ..types import StairParameters
from . import staircase as sc
from ._mesh import MeshBuilder

STAIR_TYPE_NAMES = tuple(sc.STAIR_KINDS) + ("none", "random")

WALL_COLORS = ((222, 220, 212), (232, 228, 214), (210, 214, 218), (226, 218, 200))
CEILING_COLORS = ((240, 240, 236), (232, 234, 236))
FLOOR_COLORS = ((150, 140, 128), (120, 118, 116), (176, 160, 132), (96, 100, 108))
FURNITURE_COLORS = ((120, 82, 50), (60, 70, 90), (200, 200, 196), (140, 30, 30), (40, 40, 44), (170, 150, 110))
COLUMN_COLORS = ((190, 188, 182), (170, 170, 168))


@dataclass(frozen=True, eq=False)
class Scene:
    """A scene mesh in world coordinates with its truth.

    Attributes
    ----------
    vertices : (m, 3) float64, world coordinates (metres)
    triangles : (t, 3) int64 vertex indices
    triangle_label : (t,) uint8 class codes (:class:`scan2ifc.constants.Label`)
    triangle_instance : (t,) int32, 0 = no staircase, 1.. per staircase
    triangle_color : (t, 3) uint8 surface colour
    stairs : the truth of every staircase, world coordinates
    origin : (3,) float64 the scene offset; ``vertices - origin`` is small (float32-safe)
    rotation : rotation about z (radians) from the building frame to the world
    stations : (k, 3) float64 suggested TLS stations (floors and landings, 1.5 m up), best first
    walk_path : (p, 3) float64 a walking path at eye height (mobile scanning)
    camera : (2, 3) float64 an RGB-D camera position and a point it looks at
    info : JSON-ready description of the scene (for the truth file)
    """

    vertices: np.ndarray
    triangles: np.ndarray
    triangle_label: np.ndarray
    triangle_instance: np.ndarray
    triangle_color: np.ndarray
    stairs: tuple[StairParameters, ...] = ()
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: float = 0.0
    stations: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    walk_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    camera: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    info: dict = field(default_factory=dict)

    @property
    def local_vertices(self) -> np.ndarray:
        """Vertices relative to :attr:`origin`, float32 (what the ray caster uses)."""
        return (self.vertices - self.origin).astype(np.float32)


# ---------------------------------------------------------------------- transforms
class _Placement:
    """Plan rotation by a multiple of 90 degrees (or any angle) plus a translation."""

    def __init__(self, angle: float = 0.0, shift=(0.0, 0.0, 0.0)):
        self.angle = float(angle)
        c, s = math.cos(angle), math.sin(angle)
        self.R = np.array([[c, -s], [s, c]])
        self.t = np.asarray(shift, float).reshape(3)

    def points(self, p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, float)
        out = p.copy()
        out[..., :2] = p[..., :2] @ self.R.T + self.t[:2]
        out[..., 2] = p[..., 2] + self.t[2]
        return out

    def vector(self, d) -> np.ndarray:
        return np.asarray(d, float) @ self.R.T

    def then(self, other: _Placement) -> _Placement:
        """This placement followed by ``other``."""
        out = _Placement(self.angle + other.angle)
        out.t = other.points(self.t[None])[0]
        return out


def transform_stair(stair: StairParameters, pl: _Placement) -> StairParameters:
    """A staircase's truth moved by a placement (rotation about z + shift)."""
    flights = []
    for f in stair.flights:
        d = pl.vector(f.direction)
        d = d / np.linalg.norm(d)
        flights.append(replace(
            f,
            direction=(float(d[0]), float(d[1])),
            start=tuple(float(v) for v in pl.points(np.array(f.start))),
            end=tuple(float(v) for v in pl.points(np.array(f.end))),
        ))
    landings = []
    for l in stair.landings:
        pts = pl.points(np.column_stack([np.asarray(l.outline, float), np.zeros(len(l.outline))]))
        landings.append(replace(
            l,
            elevation=replace(l.elevation, value=float(l.elevation.value + pl.t[2])),
            outline=tuple((float(x), float(y)) for x, y, _ in pts),
        ))
    return replace(
        stair,
        flights=tuple(flights),
        landings=tuple(landings),
        bottom_elevation=replace(stair.bottom_elevation, value=float(stair.bottom_elevation.value + pl.t[2])),
        top_elevation=replace(stair.top_elevation, value=float(stair.top_elevation.value + pl.t[2])),
    )


def _place_mesh(dst: MeshBuilder, src: MeshBuilder, pl: _Placement) -> None:
    v, t, lab, ins, col = src.arrays()
    if len(t):
        dst.add(pl.points(v), t, lab, ins, col)


# ---------------------------------------------------------------------- pieces
def _slab_faces(top=Label.FLOOR, bottom=Label.CEILING, sides=Label.FLOOR):
    return {"top": top, "bottom": bottom, "side01": sides, "side12": sides, "side23": sides, "side30": sides}


def _rect_cells(outer, holes, keep=()):
    """Axis-aligned rectangles covering ``outer`` minus ``holes`` (each (x0, y0, x1, y1)),
    merged along x; ``keep`` rectangles are excluded too (built separately)."""
    xs = sorted({outer[0], outer[2], *[v for r in (*holes, *keep) for v in (r[0], r[2])]})
    ys = sorted({outer[1], outer[3], *[v for r in (*holes, *keep) for v in (r[1], r[3])]})
    xs = [x for x in xs if outer[0] <= x <= outer[2]]
    ys = [y for y in ys if outer[1] <= y <= outer[3]]
    out = []
    for j in range(len(ys) - 1):
        y0, y1 = ys[j], ys[j + 1]
        if y1 - y0 < 1e-9:
            continue
        run = None
        for i in range(len(xs) - 1):
            x0, x1 = xs[i], xs[i + 1]
            cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
            free = not any(r[0] < cx < r[2] and r[1] < cy < r[3] for r in (*holes, *keep))
            if free and x1 - x0 > 1e-9:
                run = [run[0] if run else x0, x1]
            else:
                if run:
                    out.append((run[0], y0, run[1], y1))
                run = None
        if run:
            out.append((run[0], y0, run[1], y1))
    return out


def _wall(mb: MeshBuilder, axis: str, c0: float, c1: float, s0: float, s1: float, z0: float, z1: float,
          doors=(), color=(220, 220, 215)) -> None:
    """A wall running along ``axis`` ('x' or 'y') from s0 to s1, occupying [c0, c1]
    across, from z0 to z1, with openings along it: doors (d0, d1, height) and
    windows (d0, d1, sill, head), heights above z0."""
    def box(a0, a1, b0, b1):
        if axis == "x":
            mb.box((a0, c0, b0), (a1, c1, b1), Label.WALL, 0, color)
        else:
            mb.box((c0, a0, b0), (c1, a1, b1), Label.WALL, 0, color)

    cur = s0
    for opening in sorted(doors):
        d0, d1 = max(opening[0], s0), min(opening[1], s1)
        sill, head = (0.0, opening[2]) if len(opening) == 3 else (opening[2], opening[3])
        if d1 <= d0 or d0 < cur:
            continue
        box(cur, d0, z0, z1)
        if sill > 0:
            box(d0, d1, z0, z0 + sill)
        box(d0, d1, z0 + head, z1)  # lintel
        cur = d1
    box(cur, s1, z0, z1)


def _window_frame(mb: MeshBuilder, axis: str, c0: float, c1: float, d0: float, d1: float, z0: float,
                  z1: float, color) -> None:
    """A window frame (mullions and transoms) in a wall opening; the glass lets the laser through."""
    f = 0.05
    cm = (c0 + c1) / 2
    parts = [(d0, d0 + f, z0, z1), (d1 - f, d1, z0, z1), (d0, d1, z0, z0 + f), (d0, d1, z1 - f, z1)]
    if d1 - d0 > 1.0:
        m = (d0 + d1) / 2
        parts.append((m - f / 2, m + f / 2, z0, z1))
    for a0, a1, b0, b1 in parts:
        if axis == "x":
            mb.box((a0, cm - 0.03, b0), (a1, cm + 0.03, b1), Label.WALL, 0, color)
        else:
            mb.box((cm - 0.03, a0, b0), (cm + 0.03, a1, b1), Label.WALL, 0, color)


def _door_leaf(mb: MeshBuilder, hinge, closed_dir, open_dir, width: float, z0: float, height: float,
               color, thickness: float = 0.04) -> None:
    """A door leaf hinged at ``hinge`` (plan), swung from ``closed_dir`` towards ``open_dir``."""
    h = np.asarray(hinge, float)
    u = np.asarray(open_dir, float)
    u /= np.linalg.norm(u)
    n = np.array([-u[1], u[0]])
    a, b = h, h + u * width
    c, d = b + n * thickness, h + n * thickness
    quad = np.array([a, b, c, d])
    area = 0.5 * np.sum(quad[:, 0] * np.roll(quad[:, 1], -1) - np.roll(quad[:, 0], -1) * quad[:, 1])
    if area < 0:
        quad = quad[::-1]
    corners = [(*p, z0) for p in quad] + [(*p, z0 + height) for p in quad]
    mb.hexahedron(corners, Label.WALL, 0, color)


def _lamps(mb: MeshBuilder, rng, room, z_ceiling: float, count: int) -> None:
    """Flush ceiling light panels (part of the ceiling for the classes)."""
    x0, y0, x1, y1 = room
    for _ in range(count):
        s = rng.uniform(0.3, 0.62)
        if x1 - x0 < s + 0.4 or y1 - y0 < s + 0.4:
            return
        px, py = rng.uniform(x0 + 0.2, x1 - s - 0.2), rng.uniform(y0 + 0.2, y1 - s - 0.2)
        mb.box((px, py, z_ceiling - rng.uniform(0.02, 0.06)), (px + s, py + s, z_ceiling), Label.CEILING, 0,
               (250, 250, 245))


def _jitter_color(rng, base, spread=10):
    return tuple(int(c) for c in np.clip(np.asarray(base, float) + rng.normal(0, spread, 3), 0, 255))


def _overlaps(rect, rects, gap=0.1):
    x0, y0, x1, y1 = rect
    return any(x0 < r[2] + gap and r[0] < x1 + gap and y0 < r[3] + gap and r[1] < y1 + gap for r in rects)


def _furnish(mb: MeshBuilder, rng, room, z: float, height: float, taken: list, count: int) -> None:
    """Tables with chairs, cabinets against the walls and stacks of boxes in a room
    (x0, y0, x1, y1) whose floor is at ``z``; ``taken`` plan rectangles are avoided
    and the placed ones are added to it."""
    x0, y0, x1, y1 = room
    lab = Label.FURNITURE
    for _ in range(count):
        kind = rng.choice(["table", "cabinet", "boxes", "chair", "shelf"], p=[0.3, 0.25, 0.2, 0.1, 0.15])
        col = _jitter_color(rng, FURNITURE_COLORS[rng.integers(len(FURNITURE_COLORS))], 12)
        for _try in range(30):
            if kind == "table":
                w, d = rng.uniform(1.0, 1.8), rng.uniform(0.6, 0.9)
            elif kind in ("cabinet", "shelf"):
                w, d = rng.uniform(0.6, 1.4), rng.uniform(0.35, 0.6)
            elif kind == "boxes":
                w, d = rng.uniform(0.35, 0.8), rng.uniform(0.35, 0.8)
            else:
                w = d = rng.uniform(0.42, 0.5)
            if rng.random() < 0.5:
                w, d = d, w
            if x1 - x0 < w + 0.2 or y1 - y0 < d + 0.2:
                break
            if kind in ("cabinet", "shelf"):
                # against a wall
                side = rng.integers(4)
                if side == 0:
                    px, py = rng.uniform(x0, x1 - w), y0 + 0.02
                elif side == 1:
                    px, py = rng.uniform(x0, x1 - w), y1 - d - 0.02
                elif side == 2:
                    px, py = x0 + 0.02, rng.uniform(y0, y1 - d)
                else:
                    px, py = x1 - w - 0.02, rng.uniform(y0, y1 - d)
            else:
                px, py = rng.uniform(x0 + 0.05, x1 - w - 0.05), rng.uniform(y0 + 0.05, y1 - d - 0.05)
            rect = (px, py, px + w, py + d)
            if _overlaps(rect, taken):
                continue
            taken.append(rect)
            _build_furniture(mb, kind, rect, z, height, col, lab, rng)
            break


def _build_furniture(mb, kind, rect, z, height, col, lab, rng):
    px, py, qx, qy = rect
    if kind == "table":
        h = rng.uniform(0.72, 0.76)
        mb.box((px, py, z + h - 0.03), (qx, qy, z + h), lab, 0, col)
        leg = 0.05
        for lx, ly in ((px + 0.04, py + 0.04), (qx - 0.04 - leg, py + 0.04), (px + 0.04, qy - 0.04 - leg),
                       (qx - 0.04 - leg, qy - 0.04 - leg)):
            mb.box((lx, ly, z), (lx + leg, ly + leg, z + h - 0.03), lab, 0, col)
        # chairs along the long sides, pushed in a little
        chair_col = _jitter_color(rng, FURNITURE_COLORS[rng.integers(len(FURNITURE_COLORS))], 10)
        long_x = (qx - px) >= (qy - py)
        for k in range(int(rng.integers(0, 4))):
            if long_x:
                cx = px + (qx - px) * (k % 2 + 0.5) / 2 - 0.22
                cy = py - 0.3 if k < 2 else qy - 0.14
                _chair(mb, (cx, cy, cx + 0.44, cy + 0.44), z, chair_col, lab, back_side=0 if k < 2 else 2)
            else:
                cy = py + (qy - py) * (k % 2 + 0.5) / 2 - 0.22
                cx = px - 0.3 if k < 2 else qx - 0.14
                _chair(mb, (cx, cy, cx + 0.44, cy + 0.44), z, chair_col, lab, back_side=3 if k < 2 else 1)
    elif kind == "chair":
        _chair(mb, rect, z, col, lab, back_side=int(rng.integers(4)))
    elif kind == "cabinet":
        h = rng.uniform(0.8, min(2.1, height - 0.3))
        mb.box((px, py, z), (qx, qy, z + h), lab, 0, col)
    elif kind == "shelf":
        h = rng.uniform(1.2, min(2.2, height - 0.3))
        t = 0.02
        mb.box((px, py, z), (px + t, qy, z + h), lab, 0, col)
        mb.box((qx - t, py, z), (qx, qy, z + h), lab, 0, col)
        for s in np.linspace(0.05, h - t, int(rng.integers(3, 6))):
            mb.box((px, py, z + s), (qx, qy, z + s + t), lab, 0, col)
        # things on the shelves
        for s in np.linspace(0.05, h - t, 4)[:-1]:
            if rng.random() < 0.6:
                w = rng.uniform(0.1, (qx - px) * 0.6)
                a = rng.uniform(px + t, qx - t - w)
                mb.box((a, py + 0.03, z + s + t), (a + w, qy - 0.03, z + s + t + rng.uniform(0.1, 0.3)), lab, 0,
                       _jitter_color(rng, (180, 160, 120), 30))
    else:  # a stack of boxes
        zz = z
        for _ in range(int(rng.integers(1, 4))):
            h = rng.uniform(0.25, 0.5)
            sh = rng.uniform(-0.04, 0.04, 2)
            mb.box((px + sh[0], py + sh[1], zz), (qx + sh[0] - 0.05, qy + sh[1] - 0.05, zz + h), lab, 0,
                   _jitter_color(rng, (170, 130, 85), 15))
            zz += h


def _chair(mb, rect, z, col, lab, back_side=0):
    px, py, qx, qy = rect
    seat = 0.45
    mb.box((px, py, z + seat - 0.04), (qx, qy, z + seat), lab, 0, col)
    leg = 0.03
    for lx, ly in ((px, py), (qx - leg, py), (px, qy - leg), (qx - leg, qy - leg)):
        mb.box((lx, ly, z), (lx + leg, ly + leg, z + seat - 0.04), lab, 0, col)
    t = 0.03
    back = [(px, py, qx, py + t), (qx - t, py, qx, qy), (px, qy - t, qx, qy), (px, py, px + t, qy)][back_side]
    mb.box((back[0], back[1], z + seat), (back[2], back[3], z + seat + 0.42), lab, 0, col)


def _columns(mb, rng, room, z, height, taken, count, color):
    x0, y0, x1, y1 = room
    for _ in range(count):
        for _try in range(30):
            round_ = rng.random() < 0.5
            s = rng.uniform(0.3, 0.5)
            px, py = rng.uniform(x0 + 0.3, x1 - 0.3 - s), rng.uniform(y0 + 0.3, y1 - 0.3 - s)
            rect = (px, py, px + s, py + s)
            if x1 - x0 < s + 0.6 or y1 - y0 < s + 0.6 or _overlaps(rect, taken, 0.3):
                continue
            taken.append(rect)
            for zb, ht in height:
                if round_:
                    mb.cylinder((px + s / 2, py + s / 2), s / 2, zb, zb + ht, Label.COLUMN, 0, color, sides=20)
                else:
                    mb.box((px, py, zb), (px + s, py + s, zb + ht), Label.COLUMN, 0, color)
            break


def _guard_rails(mb: MeshBuilder, rng, holes, arrival, room, z: float, instance: int, height: float,
                 balusters: bool, style: str | None = None) -> None:
    """Guard railings along the edges of the stair opening that the upper floor
    can be walked up to (not along walls, not where the last flight arrives);
    ``style`` one of :data:`scan2ifc.synth.props.GUARD_STYLES` (None: balusters or bars, as ``balusters``)."""
    x0, y0, x1, y1 = room
    margin = 0.3

    def walkable(p):
        if not (x0 + margin < p[0] < x1 - margin and y0 + margin < p[1] < y1 - margin):
            return False
        for r in holes:
            if r[0] - 1e-6 <= p[0] <= r[2] + 1e-6 and r[1] - 1e-6 <= p[1] <= r[3] + 1e-6:
                return False
        if arrival is not None and arrival[0] - 0.05 <= p[0] <= arrival[2] + 0.05 and \
                arrival[1] - 0.05 <= p[1] <= arrival[3] + 0.05:
            return False
        return True

    step = 0.02
    lab = Label.RAILING
    col = (64, 66, 70)
    for r in holes:
        edges = (((r[0], r[1]), (r[2], r[1]), (0.0, -1.0)), ((r[2], r[1]), (r[2], r[3]), (1.0, 0.0)),
                 ((r[2], r[3]), (r[0], r[3]), (0.0, 1.0)), ((r[0], r[3]), (r[0], r[1]), (-1.0, 0.0)))
        for a, b, nrm in edges:
            a, b, nrm = np.array(a), np.array(b), np.array(nrm)
            length = np.linalg.norm(b - a)
            if length < 1e-6:
                continue
            ts = np.arange(step / 2, length, step)
            ok = np.array([walkable(a + (b - a) * t / length + nrm * 0.05) for t in ts])
            # runs of walkable edge
            runs, start = [], None
            for t, o in zip(ts, ok):
                if o and start is None:
                    start = t
                if not o and start is not None:
                    runs.append((start, t))
                    start = None
            if start is not None:
                runs.append((start, ts[-1]))
            for t0, t1 in runs:
                if t1 - t0 < 0.25:
                    continue
                p0 = a + (b - a) * (t0 - step / 2) / length + nrm * 0.04
                p1 = a + (b - a) * (t1 + step / 2) / length + nrm * 0.04
                P0, P1 = np.array([*p0, z]), np.array([*p1, z])
                if style not in (None, "balusters"):
                    from .props import guard_railing

                    guard_railing(mb, P0, P1, height, style, instance, col)
                    continue
                balusters = balusters or style == "balusters"
                up = np.array([0.0, 0.0, height])
                mb.beam(P0 + up, P1 + up, 0.05, lab, instance, col)
                n_posts = max(1, int(np.ceil((t1 - t0) / 1.2)))
                for k in range(n_posts + 1):
                    q = P0 + (P1 - P0) * k / n_posts
                    mb.beam(q, q + up, 0.05, lab, instance, col)
                if balusters:
                    n_b = int((t1 - t0) / 0.12)
                    for k in range(1, n_b):
                        q = P0 + (P1 - P0) * k / n_b
                        mb.beam(q + [0, 0, 0.05], q + up, 0.018, lab, instance, col)
                else:
                    for h in (0.35, 0.65):
                        mb.beam(P0 + up * h, P1 + up * h, 0.025, lab, instance, col)


def _landing_clutter(mb: MeshBuilder, rng, landing, flights) -> None:
    """Something standing on a landing (a plant pot, a box, a bin), clear of the flights'
    ends and of the landing's centre (where a scanner stands)."""
    poly = np.asarray(landing.outline)
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    centre = poly.mean(axis=0)
    for _ in range(30):
        r = rng.uniform(0.12, 0.22)
        p = rng.uniform(lo + r + 0.05, hi - r - 0.05)
        if np.any(lo + r + 0.05 > hi - r - 0.05) or np.linalg.norm(p - centre) < 0.45 + r:
            continue
        near = False
        for f in flights:
            q = f.plan_rect()
            a = (p - q[0]) @ f.direction
            c = (p - q[0]) @ f.left
            if -0.45 - r < a < f.run + 0.45 + r and -r - 0.05 < c < f.width + r + 0.05:
                near = True
        if near:
            continue
        z = landing.elevation
        if rng.random() < 0.5:  # a pot with a plant
            mb.cylinder(p, r, z, z + rng.uniform(0.3, 0.5), Label.FURNITURE, 0, _jitter_color(rng, (150, 80, 50), 15))
            top = z + 0.5
            mb.cylinder(p, r * 1.4, top, top + rng.uniform(0.3, 0.7), Label.FURNITURE, 0,
                        _jitter_color(rng, (60, 110, 50), 15), sides=9)
        else:  # a box or a bin
            h = rng.uniform(0.3, 0.8)
            mb.box((p[0] - r, p[1] - r, z), (p[0] + r, p[1] + r, z + h), Label.FURNITURE, 0,
                   _jitter_color(rng, FURNITURE_COLORS[rng.integers(len(FURNITURE_COLORS))], 12))
        return


# ---------------------------------------------------------------------- stairwell
@dataclass
class _Stairwell:
    mesh: MeshBuilder
    room: tuple  # inner (x0, y0, x1, y1) in the stair frame
    outer: tuple  # with walls
    stair: StairParameters | None
    stations: list  # (3,) points, stair frame
    path: list  # walking path, stair frame
    camera: tuple
    door_y: tuple  # door (y0, y1) in the -x wall, per storey


@dataclass(frozen=True, eq=False)
class _WellPlan:
    """Where a staircase stands in its stairwell (stair frame): the room around it, the
    opening it leaves in the slab above and the strip it arrives on. A plain room has no
    staircase: ``stair`` and ``arrival`` are None and the lists empty."""

    room: tuple  # inner (x0, y0, x1, y1)
    stair: StairParameters | None
    flights: list
    landings: list
    hole: list  # the slab opening, as rectangles
    keep: list  # rectangles of slab kept inside the opening
    arrival: tuple | None  # the slab strip the last flight arrives on
    arrival_side: str | None  # the room's side the last flight heads to
    footprint: tuple  # the staircase's (x0, y0, x1, y1)
    end_clearance: float  # the floor beyond the last flight


def _stair_in_well(mb: MeshBuilder, rng, design: sc.StairDesign, *, instance: int, clutter: float,
                   wall_gaps: dict | None) -> _WellPlan:
    """Build the staircase into ``mb`` and draw the room around it."""
    stair_mb = MeshBuilder()
    flights, landings = sc.build_staircase(stair_mb, design, instance=instance, rng=rng, bottom_depth=0.0)
    fx0, fy0, fx1, fy1 = sc.footprint(flights, landings)
    last = flights[-1]
    d_last = last.direction
    m_start = rng.uniform(1.3, 2.6)
    m_end = rng.uniform(1.3, 2.6)
    clear = {s: rng.uniform(0.01, 0.06) for s in ("-x", "+x", "-y", "+y")}
    clear.update(wall_gaps or {})
    clear["-x"] = m_start
    side = {(1, 0): "+x", (-1, 0): "-x", (0, 1): "+y", (0, -1): "-y"}[tuple(int(round(v)) for v in d_last)]
    clear[side] = max(clear[side], m_end)
    if design.stair_type in ("straight", "two_straight"):
        clear["-y"] = max(clear["-y"], rng.uniform(0.3, 1.6))  # open side, with the railing
    room = (fx0 - clear["-x"], fy0 - clear["-y"], fx1 + clear["+x"], fy1 + clear["+y"])
    # hole in the slab above: the footprint, except the strip the last flight arrives on
    e = last.end
    n = last.left
    hw = last.width / 2
    beyond = np.array([e[:2] - n * hw, e[:2] + n * hw, e[:2] + d_last * 50 - n * hw, e[:2] + d_last * 50 + n * hw])
    strip = (max(beyond[:, 0].min(), fx0), max(beyond[:, 1].min(), fy0), min(beyond[:, 0].max(), fx1),
             min(beyond[:, 1].max(), fy1))
    arrival_depth = 0.3
    arr = np.array([e[:2] - n * hw, e[:2] + n * hw, e[:2] + d_last * arrival_depth - n * hw,
                    e[:2] + d_last * arrival_depth + n * hw])
    arrival = (arr[:, 0].min(), arr[:, 1].min(), arr[:, 0].max(), arr[:, 1].max())
    hole = (fx0, fy0, fx1, fy1)
    # the part of the strip inside the footprint is slab again
    hole_minus = _rect_cells(hole, [strip]) if strip[2] - strip[0] > 1e-6 and strip[3] - strip[1] > 1e-6 else [hole]
    stair_param = sc.parameters(design, flights, landings, name=f"stair {instance}")
    _place_mesh(mb, stair_mb, _Placement())
    for l in landings:
        if rng.random() < clutter:
            _landing_clutter(mb, rng, l, flights)
    return _WellPlan(room, stair_param, flights, landings, hole_minus, [arrival], arrival, side,
                     (fx0, fy0, fx1, fy1), m_end)


def _plain_room(rng, room_size) -> _WellPlan:
    """A room without a staircase (the ``none`` stair type), its door wall on x = 0."""
    w, d = room_size if room_size is not None else (rng.uniform(4.0, 8.0), rng.uniform(3.0, 6.0))
    return _WellPlan((-w, -d / 2, 0.0, d / 2), None, [], [], [], [], None, None, (0.0, 0.0, 0.0, 0.0), 0.0)


def _well_slabs(mb: MeshBuilder, rng, design, plan: _WellPlan, outer, *, instance: int, storey: float,
                upper: float, slab: float, mid_t: float, colors: dict, guard_style: str | None = None) -> None:
    """The bottom floor, the slab between the storeys (with the stair opening and its
    guard rails) and the top ceiling."""
    fc = colors["floor"]
    mb.box((outer[0], outer[1], -slab), (outer[2], outer[3], 0.0), Label.FLOOR, 0, fc)
    zt = storey
    for r in _rect_cells(outer, plan.hole, plan.keep):
        mb.box((r[0], r[1], zt - mid_t), (r[2], r[3], zt), Label.FLOOR, 0, fc, face_labels=_slab_faces())
    arrival = plan.arrival
    if arrival is not None:
        # the slab edge the last flight arrives at is the flight's top riser
        faces = _slab_faces()
        key = {"+x": "side30", "-x": "side12", "+y": "side01", "-y": "side23"}[plan.arrival_side]
        faces[key] = Label.STAIR
        mb.box((arrival[0], arrival[1], zt - mid_t), (arrival[2], arrival[3], zt), Label.FLOOR, 0, fc,
               face_labels=faces, face_instances={key: instance})
    if design is not None:
        _guard_rails(mb, rng, plan.hole, arrival, plan.room, zt, instance, design.handrail_height, design.balusters,
                     guard_style)
    top = storey + upper
    mb.box((outer[0], outer[1], top), (outer[2], outer[3], top + slab), Label.CEILING, 0, colors["ceiling"])


def _corridor_door(mb: MeshBuilder, rng, room, outer, zb: float, ht: float, door_w: float, color) -> float:
    """The -x wall of one storey with its door into the corridor (the leaf mostly there,
    open); returns the door's low y."""
    x0, y0, x1, y1 = room
    lo, hi = y0 + 0.2, y1 - 0.2 - door_w
    dy = rng.uniform(lo, hi) if hi > lo else (y0 + y1) / 2 - door_w / 2
    dh = min(rng.uniform(2.0, 2.2), ht - 0.1)
    _wall(mb, "y", outer[0], x0, outer[1], outer[3], zb, zb + ht, doors=[(dy, dy + door_w, dh)], color=color)
    if rng.random() < 0.75:
        # the door leaf, open into the corridor
        ang = math.radians(rng.uniform(25.0, 110.0))
        hinge_at_low = rng.random() < 0.5
        hinge = (outer[0], dy) if hinge_at_low else (outer[0], dy + door_w)
        closed = np.array([0.0, 1.0 if hinge_at_low else -1.0])
        opened = np.array([-math.sin(ang), closed[1] * math.cos(ang)])
        _door_leaf(mb, hinge, closed, opened, door_w - 0.02, zb + 0.01, dh - 0.02,
                   _jitter_color(rng, (150, 120, 90) if rng.random() < 0.5 else (200, 200, 200), 10))
    return dy


def _outer_walls(mb: MeshBuilder, rng, room, outer, zb: float, ht: float, p_window: float, color) -> None:
    """The east, south and north walls of one storey, sometimes with a window (the laser
    goes through the glass)."""
    x0, y0, x1, y1 = room
    windows = {"east": [], "south": [], "north": []}
    if rng.random() < p_window:
        wall_name = str(rng.choice(list(windows)))
        span = (y0, y1) if wall_name == "east" else (x0, x1)
        ww = min(rng.uniform(0.8, 1.6), span[1] - span[0] - 0.6)
        sill = rng.uniform(0.8, 1.0)
        head = min(sill + rng.uniform(1.0, 1.5), ht - 0.25)
        if ww > 0.4 and head - sill > 0.5:
            w0 = rng.uniform(span[0] + 0.3, span[1] - 0.3 - ww)
            windows[wall_name].append((w0, w0 + ww, sill, head))
    _wall(mb, "y", x1, outer[2], outer[1], outer[3], zb, zb + ht, doors=windows["east"], color=color)
    _wall(mb, "x", outer[1], y0, x0, x1, zb, zb + ht, doors=windows["south"], color=color)
    _wall(mb, "x", y1, outer[3], x0, x1, zb, zb + ht, doors=windows["north"], color=color)
    frame_col = (235, 235, 235) if rng.random() < 0.6 else (70, 70, 72)
    for name, (axis, c0, c1) in {"east": ("y", x1, outer[2]), "south": ("x", outer[1], y0),
                                 "north": ("x", y1, outer[3])}.items():
        for w0, w1, sill, head in windows[name]:
            _window_frame(mb, axis, c0, c1, w0, w1, zb + sill, zb + head, frame_col)


def _well_storeys(mb: MeshBuilder, rng, plan: _WellPlan, outer, *, has_stair: bool, storey: float,
                  upper: float, mid_t: float, p_window: float, color) -> list:
    """Walls, doors, windows and ceiling lights of both storeys; returns each door's (y0, y1)."""
    x0, y0, x1, y1 = plan.room
    door_w = rng.uniform(0.9, 1.3)
    doors_y = []
    for zb, ht in ((0.0, storey - mid_t), (storey, upper)):
        dy = _corridor_door(mb, rng, plan.room, outer, zb, ht, door_w, color)
        doors_y.append((dy, dy + door_w))
        # ceiling lights of this storey, outside the stair opening
        z_ceil = storey - mid_t if zb == 0.0 else storey + upper
        # (below the slab with the stair opening only over the floor in front of the stair)
        lamp_room = (x0, y0, plan.footprint[0], y1) if zb == 0.0 and has_stair else (x0, y0, x1, y1)
        _lamps(mb, rng, lamp_room, z_ceil, int(rng.integers(1, 4)))
        _outer_walls(mb, rng, plan.room, outer, zb, ht, p_window, color)
    return doors_y


def _stair_stations(mb: MeshBuilder, rng, plan: _WellPlan, doors_y, *, storey: float, mid_t: float, eye: float):
    """Stations (bottom floor in front of the stair, the top floor at the arrival, the
    landings), the walking path up the stair and the depth camera of a stairwell; and
    sometimes furniture near the stair foot. Returns (stations, path, camera)."""
    x0, y0, x1, y1 = plan.room
    fx0, fy0, fx1, fy1 = plan.footprint
    flights, landings = plan.flights, plan.landings
    last = flights[-1]
    d_last = last.direction
    taken = []

    # (the floor in front of the stair, x < fx0, has the slab above it)
    def tripod():  # instrument height above the floor
        return eye + rng.uniform(-0.25, 0.2)

    st0 = np.array([x0 + (fx0 - x0) * rng.uniform(0.35, 0.65), rng.uniform(y0 + 0.4, y1 - 0.4), tripod()])
    ea = last.end[:2] + d_last * min(1.0, 0.5 * plan.end_clearance)
    st_top = np.array([ea[0], ea[1], storey + tripod()])
    stations = [st0, st_top] + [np.array([*np.mean(l.outline, axis=0), l.elevation + tripod()]) for l in landings]
    # walking path up the stair, on the centre line, eye height above the treads
    path = [np.array([x0 + 0.3, (doors_y[0][0] + doors_y[0][1]) / 2, eye]), st0]
    for k, f in enumerate(flights):
        for t in np.linspace(0.0, 1.0, max(2, int(f.run / 0.3) + 1)):
            p = f.start[:2] + f.direction * (f.run * t - 0.4 * (t == 0))
            path.append(np.array([p[0], p[1], f.start[2] + f.rise * t + eye]))
        if k < len(landings):
            lnd = landings[k]
            c = np.mean(lnd.outline, axis=0)
            path.append(np.array([c[0], c[1], lnd.elevation + eye]))
    path.append(st_top)
    path.append(np.array([x0 + 0.3, (doors_y[1][0] + doors_y[1][1]) / 2, storey + eye]))
    # a hand-held depth camera in front of the stair foot, looking down at the lower steps
    f0 = flights[0]
    along = f0.run * rng.uniform(0.0, 0.35)
    look = np.array([*(f0.start[:2] + f0.direction * along), f0.start[2] + along * f0.rise / max(f0.run, 1e-6)])
    back = min(rng.uniform(1.0, 2.2), f0.start[0] - x0 - 0.3)
    camera = (np.array([f0.start[0] - back, f0.start[1] + rng.uniform(-0.3, 0.3), rng.uniform(1.1, 1.6)]), look)
    # occasionally a cabinet or boxes on the floor near the stair foot (occlusion)
    free = (x0 + 0.05, y0 + 0.05, fx0 - 0.3, y1 - 0.05)
    fp = [(st0[0] - 0.5, st0[1] - 0.5, st0[0] + 0.5, st0[1] + 0.5),
          (x0 - 0.1, doors_y[0][0] - 0.6, x0 + 1.2, doors_y[0][1] + 0.6)]
    fp += [(fx0, fy0, fx1, fy1)]
    taken += fp
    if rng.random() < 0.5:
        _furnish(mb, rng, free, 0.0, storey - mid_t, taken, int(rng.integers(1, 3)))
    return stations, path, camera


def _room_stations(mb: MeshBuilder, rng, room, doors_y, *, storey: float, upper: float, slab: float, eye: float):
    """A station per storey in the middle of a plain room, a walk in, the camera, and the
    room's furniture. Returns (stations, path, camera)."""
    x0, y0, x1, y1 = room
    st0 = np.array([(x0 + x1) / 2 + rng.uniform(-0.5, 0.5), (y0 + y1) / 2 + rng.uniform(-0.5, 0.5), eye])
    st1 = st0 + [0, 0, storey]
    stations = [st0, st1]
    path = [np.array([x0 + 0.3, (doors_y[0][0] + doors_y[0][1]) / 2, eye]), st0,
            np.array([x1 - 0.5, (y0 + y1) / 2, eye])]
    camera = (st0 * [1, 1, 0] + [0, 0, 1.4], np.array([x1, (y0 + y1) / 2, 0.5]))
    for z, st in ((0.0, st0), (storey, st1)):
        tk = [(st[0] - 0.6, st[1] - 0.6, st[0] + 0.6, st[1] + 0.6),
              (x0 - 0.1, doors_y[0][0] - 0.8, x0 + 1.2, doors_y[1][1] + 0.8)]
        _furnish(mb, rng, room, z, storey - slab if z == 0 else upper, tk, int(rng.integers(4, 9)))
    return stations, path, camera


def _stairwell(rng, design: sc.StairDesign | None, *, instance: int, storey: float, upper: float,
               slab: float, wall: float, colors: dict, room_size=None, windows: float = 0.5,
               clutter: float = 0.3, wall_gaps: dict | None = None, props=None) -> _Stairwell:
    """One stairwell (or, with ``design=None``, a plain room) in its stair frame;
    ``windows`` is the probability of a window per storey; ``wall_gaps`` the plan gap
    between the staircase and each wall ('-y', '+x', '+y'; default 1-6 cm); ``props`` the
    random stream of :mod:`scan2ifc.synth.props` (None: none of them)."""
    p_window = float(windows)
    mb = MeshBuilder()
    eye = 1.5
    if design is not None:
        plan = _stair_in_well(mb, rng, design, instance=instance, clutter=clutter, wall_gaps=wall_gaps)
    else:
        plan = _plain_room(rng, room_size)
    x0, y0, x1, y1 = plan.room
    outer = (x0 - wall, y0 - wall, x1 + wall, y1 + wall)
    mid_t = design.landing_thickness if design is not None else slab
    guard_style = None
    if props is not None:
        from .props import GUARD_STYLES

        guard_style = str(props.choice(GUARD_STYLES))
    _well_slabs(mb, rng, design, plan, outer, instance=instance, storey=storey, upper=upper, slab=slab,
                mid_t=mid_t, colors=colors, guard_style=guard_style)
    doors_y = _well_storeys(mb, rng, plan, outer, has_stair=design is not None, storey=storey, upper=upper,
                            mid_t=mid_t, p_window=p_window, color=colors["wall"])
    if design is not None:
        stations, path, camera = _stair_stations(mb, rng, plan, doors_y, storey=storey, mid_t=mid_t, eye=eye)
    else:
        stations, path, camera = _room_stations(mb, rng, plan.room, doors_y, storey=storey, upper=upper,
                                                slab=slab, eye=eye)
    return _Stairwell(mb, plan.room, outer, plan.stair, stations, path, camera, tuple(doors_y))


# ---------------------------------------------------------------------- scene
@dataclass(frozen=True, eq=False)
class _Shell:
    """What the whole building shares: storey heights, slab and wall thickness, colours."""

    storey_height: float | None  # None: the first staircase's design draws it
    upper: float  # clear height of the top storey
    wall: float
    slab: float
    colors: dict


def _building_shell(rng, kinds, *, storey_height, upper_storey_height, wall_thickness, slab_thickness,
                    stair_kw: dict) -> _Shell:
    """Draw the building's storey heights, thicknesses and colours (one storey height for
    the building, climbable by every stair in it)."""
    if storey_height is None:
        hi = 3.5 if any(k == "straight" for k in kinds) else 4.5
        if "riser_counts" in stair_kw or "riser_height" in stair_kw:
            storey_height = None
        else:
            storey_height = float(rng.uniform(sc.STOREY_RANGE[0], hi))
    upper = upper_storey_height if upper_storey_height is not None else float(rng.uniform(2.5, 3.2))
    wall = wall_thickness if wall_thickness is not None else float(rng.uniform(0.15, 0.3))
    slab = slab_thickness if slab_thickness is not None else float(rng.uniform(0.2, 0.3))
    colors = {
        "wall": _jitter_color(rng, WALL_COLORS[rng.integers(len(WALL_COLORS))], 6),
        "ceiling": _jitter_color(rng, CEILING_COLORS[rng.integers(len(CEILING_COLORS))], 4),
        "floor": _jitter_color(rng, FLOOR_COLORS[rng.integers(len(FLOOR_COLORS))], 8),
    }
    return _Shell(storey_height, upper, wall, slab, colors)


def _varied_design(design: sc.StairDesign, kind: str, kw: dict, seed: int, i: int):
    """The ``variety=True`` style of staircase ``i``, from a random stream of its own;
    returns the design and its wall gaps."""
    vr = np.random.default_rng([int(seed), 0xA7E, i])
    gaps = {s_: (0.0 if vr.random() < 0.3 else float(vr.uniform(0.02, 0.08))) for s_ in ("-y", "+x", "+y")}
    style = str(vr.choice(["concrete", "stringer", "stone", "wood"], p=[0.45, 0.35, 0.1, 0.1]))
    open_r = style in ("stringer", "wood") if "open_risers" not in kw else bool(kw["open_risers"])
    material = {"stringer": "steel"}.get(style, style)
    if open_r != (material in ("steel", "wood")):
        material = ("steel" if material == "concrete" else "wood") if open_r else "concrete"
    design = replace(design, open_risers=open_r, material=material, wall_handrail=bool(vr.random() < 0.6))
    if kind not in ("straight", "two_straight") and vr.random() < 0.3:
        # the first flight's outer side open (a railing there, the wall 0.4-1.2 m away)
        gaps["-y" if design.turn == "left" else "+y"] = float(vr.uniform(0.4, 1.2))
        design = replace(design, open_side=True)
    return design, gaps


def _design_record(design: sc.StairDesign, gaps: dict | None) -> dict:
    """The scene info's record of a staircase's design."""
    rec = {name: getattr(design, name) for name in (
        "stair_type", "turn", "width", "landing_depth", "well", "nosing", "open_risers", "waist",
        "landing_thickness", "tread_thickness", "handrail_height", "balusters", "wall_handrail", "material", "open_side")}
    if gaps is not None:
        rec["wall_gaps"] = gaps
    return rec


def _stairwells(rng, kinds, shell: _Shell, *, turn, seed: int, variety: bool, p_window: float, p_clutter: float,
                stair_kw: dict, props: bool = False):
    """Every stairwell of the building; returns (wells, design records, storey height)."""
    storey_height = shell.storey_height
    common = dict(upper=shell.upper, slab=shell.slab, wall=shell.wall, colors=shell.colors, windows=p_window,
                  clutter=p_clutter)
    if props:
        from .props import props_rng
    designs = []
    wells = []
    for i, k in enumerate(kinds):
        if k == "none":
            wells.append(_stairwell(rng, None, instance=0, storey=storey_height or 3.0, **common))
            storey_height = storey_height or 3.0
            continue
        kw = dict(stair_kw) if i == 0 else {}
        design = sc.sample_design(rng, k, turn if i == 0 else None, storey_height=storey_height, **kw)
        gaps = None
        if variety:
            design, gaps = _varied_design(design, k, kw, seed, i)
        designs.append(_design_record(design, gaps))
        storey_height = design.storey_height
        wells.append(_stairwell(rng, design, instance=i + 1, storey=storey_height, wall_gaps=gaps,
                                props=props_rng(seed, i + 1) if props else None, **common))
    return wells, designs, float(storey_height)


@dataclass(frozen=True, eq=False)
class _Corridor:
    """The corridor along y, west (-x) of stairwell A, and where each stairwell stands."""

    x0: float
    x1: float
    ylo: float  # its outer ends
    yhi: float
    inner: tuple  # (x0, y0, x1, y1) inside its end walls
    placements: tuple  # each stairwell's placement in the building frame

    @property
    def width(self) -> float:
        return self.x1 - self.x0


def _lay_out_corridor(rng, wells, wall: float) -> tuple[_Corridor, float]:
    """Draw the corridor beside stairwell A (stairwell B mirrored west of it); returns the
    corridor and its width as drawn."""
    a = wells[0]
    cw = float(rng.uniform(2.2, 5.0))
    cx1 = a.outer[0]
    cx0 = cx1 - cw
    placements = [_Placement()]
    ylo, yhi = a.outer[1], a.outer[3]
    if len(wells) > 1:
        b = wells[1]
        # rotate B by 180 degrees: its -x wall faces +x, onto the corridor's west side
        ty = (a.outer[1] + a.outer[3]) / 2 + (b.outer[1] + b.outer[3]) / 2 + rng.uniform(-1, 1)
        pl = _Placement(math.pi, (cx0 + b.outer[0], ty, 0.0))
        placements.append(pl)
        bo = pl.points(np.array([[b.outer[0], b.outer[1], 0], [b.outer[2], b.outer[3], 0]]))
        ylo, yhi = min(ylo, bo[:, 1].min()), max(yhi, bo[:, 1].max())
    ylo -= rng.uniform(0.5, 3.0)
    yhi += rng.uniform(0.5, 3.0)
    inner = (cx0, ylo + wall, cx1, yhi - wall)
    return _Corridor(cx0, cx1, ylo, yhi, inner, tuple(placements)), cw


def _corridor_shell(mb: MeshBuilder, corr: _Corridor, wells, shell: _Shell, storey: float, heights) -> None:
    """The corridor's slabs and walls (the corridor owns its corner posts; the stairwells own
    the shared walls)."""
    wall, slab, upper, colors = shell.wall, shell.slab, shell.upper, shell.colors
    cx0, cx1, ylo, yhi = corr.x0, corr.x1, corr.ylo, corr.yhi
    couter = (cx0 - wall, ylo, cx1 + wall, yhi)
    mb.box((couter[0], couter[1], -slab), (couter[2], couter[3], 0.0), Label.FLOOR, 0, colors["floor"])
    mb.box((couter[0], couter[1], storey - slab), (couter[2], couter[3], storey), Label.FLOOR, 0, colors["floor"],
           face_labels=_slab_faces())
    mb.box((couter[0], couter[1], storey + upper), (couter[2], couter[3], storey + upper + slab), Label.CEILING, 0,
           colors["ceiling"])
    a = wells[0]
    spans = {"east": [(a.outer[1], a.outer[3])], "west": []}
    if len(wells) > 1:
        bo = corr.placements[1].points(np.array([[wells[1].outer[0], wells[1].outer[1], 0],
                                                 [wells[1].outer[2], wells[1].outer[3], 0]]))
        spans["west"] = [(bo[:, 1].min(), bo[:, 1].max())]
    for zb, ht in heights:
        _wall(mb, "x", ylo, ylo + wall, couter[0], couter[2], zb, zb + ht, color=colors["wall"])
        _wall(mb, "x", yhi - wall, yhi, couter[0], couter[2], zb, zb + ht, color=colors["wall"])
        for side, (c0, c1) in (("east", (cx1, cx1 + wall)), ("west", (cx0 - wall, cx0))):
            # the corridor's long walls, except where a stairwell's own wall stands
            cur = ylo + wall
            for s0, s1 in sorted(spans[side]):
                if s0 > cur:
                    _wall(mb, "y", c0, c1, cur, s0, zb, zb + ht, color=colors["wall"])
                cur = max(cur, s1)
            if cur < yhi - wall:
                _wall(mb, "y", c0, c1, cur, yhi - wall, zb, zb + ht, color=colors["wall"])


def _corridor_contents(mb: MeshBuilder, rng, corr: _Corridor, cw: float, wells, storey: float, heights, *,
                       furniture, columns, props=None) -> list:
    """The corridor's stations (one per storey), columns, lights and furniture, clear of
    the doors (and, with ``props`` (seed, wall colour), the props of :mod:`scan2ifc.synth.props`);
    returns the stations."""
    cx0, cx1, ylo, yhi, corridor = corr.x0, corr.x1, corr.ylo, corr.yhi, corr.inner
    ccx = (cx0 + cx1) / 2
    cst = [np.array([ccx + rng.uniform(-0.3, 0.3) * cw / 2, rng.uniform(ylo + 1.0, yhi - 1.0), 1.5])]
    cst.append(np.array([ccx, rng.uniform(ylo + 1.0, yhi - 1.0), storey + 1.5]))
    n_furn = furniture if furniture is not None else int(rng.integers(3, 9))
    n_cols = columns if columns is not None else int(rng.integers(1, 3))
    doors = []
    for w_, pl in zip(wells, corr.placements):
        for dy0, dy1 in w_.door_y:
            q = pl.points(np.array([[w_.room[0], dy0, 0], [w_.room[0], dy1, 0]]))
            doors.append((q[:, 1].min(), q[:, 1].max()))
    keep_out = [(cx0 - 0.1, d0 - 0.5, cx1 + 0.1, d1 + 0.5) for d0, d1 in doors]
    col_taken = list(keep_out) + [(s[0] - 0.6, s[1] - 0.6, s[0] + 0.6, s[1] + 0.6) for s in cst]
    col_color = _jitter_color(rng, COLUMN_COLORS[rng.integers(len(COLUMN_COLORS))], 5)
    _columns(mb, rng, corridor, 0.0, heights, col_taken, n_cols, col_color)
    for zb, ht in heights:
        _lamps(mb, rng, corridor, zb + ht, int(rng.integers(1, 4)))
    placed = []  # every storey's furniture, stations and keep-outs (for the props, which span both)
    for st, (zb, ht) in zip(cst, heights):
        taken = list(col_taken) + [(st[0] - 0.6, st[1] - 0.6, st[0] + 0.6, st[1] + 0.6)]
        # leave a walkway: furniture only in a band along one long wall of a narrow corridor
        room = corridor if cw > 3.2 else (cx0, corridor[1], cx0 + 0.9, corridor[3])
        _furnish(mb, rng, room, zb, ht, taken, n_furn)
        placed += taken
    if props is not None:
        from .props import corridor_props, props_rng

        # the walkway down the corridor's middle stays clear (the mobile scanner walks it)
        placed.append((ccx - 0.45, corridor[1], ccx + 0.45, corridor[3]))
        corridor_props(mb, props_rng(props[0], 0), corridor, heights, placed, wall_color=props[1],
                       column_color=col_color)
    return cst


def _world_views(world: _Placement, corr: _Corridor, wells, cst, storey: float):
    """The staircases, stations, walking path and camera in world coordinates."""
    placements = corr.placements
    stairs, stations = [], []
    for w_, pl in zip(wells, placements):
        full = pl.then(world)
        if w_.stair is not None:
            stairs.append(transform_stair(w_.stair, full))
        stations += [full.points(s) for s in w_.stations]
    stations += [world.points(s) for s in cst]
    main = wells[0]
    path = [placements[0].then(world).points(p) for p in main.path]
    if len(wells) > 1:
        # along the upper corridor to the second stairwell, then down its stair
        plb = placements[1].then(world)
        path.append(world.points(np.array([(corr.x0 + corr.x1) / 2, (corr.ylo + corr.yhi) / 2, storey + 1.5])))
        path += [plb.points(p) for p in wells[1].path[::-1]]
    camera = np.vstack([placements[0].then(world).points(main.camera[0]),
                        placements[0].then(world).points(main.camera[1])])
    return stairs, stations, path, camera


def _placed_scene(rng, mb: MeshBuilder, corr: _Corridor, cw: float, wells, cst, shell: _Shell, storey: float, *,
                  rotation, offset, info: dict, designs) -> Scene:
    """The building placed in the world (rotation and offset drawn unless given), as a :class:`Scene`."""
    if rotation is None:
        rotation = float(rng.uniform(0.0, 2 * math.pi))
    if offset is None:
        offset = (float(rng.uniform(1e3, 5e5)), float(rng.uniform(1e3, 5e5)), float(rng.uniform(-20.0, 50.0)))
    offset = np.asarray(offset, float).reshape(3)
    world = _Placement(float(rotation), offset)
    v, t, lab, ins, col = mb.arrays()
    stairs, stations, path, camera = _world_views(world, corr, wells, cst, storey)
    upper, slab, wall = shell.upper, shell.slab, shell.wall
    info = {
        **info,
        "offset": [float(x) for x in offset],
        "rotation": float(rotation),
        "storey_elevations": [float(offset[2]), float(offset[2] + storey), float(offset[2] + storey + upper)],
        "storey_height": storey,
        "upper_storey_height": float(upper),
        "slab_thickness": float(slab),
        "wall_thickness": float(wall),
        "corridor_width": cw,
        "designs": designs,
        "triangles": int(len(t)),
    }
    return Scene(
        vertices=world.points(v),
        triangles=t,
        triangle_label=lab,
        triangle_instance=ins,
        triangle_color=col,
        stairs=tuple(stairs),
        origin=offset.copy(),
        rotation=float(rotation),
        stations=np.asarray(stations, float).reshape(-1, 3),
        walk_path=np.asarray(path, float).reshape(-1, 3),
        camera=camera,
        info=info,
    )


def _resolve_type(rng, stair_type):
    if stair_type == "random":
        options = list(sc.STAIR_KINDS) + ["none"]
        p = np.array([0.12, 0.12, 0.16, 0.26, 0.16, 0.1, 0.08])
        return str(rng.choice(options, p=p / p.sum()))
    return stair_type


def build_scene(stair_type: str = "half_turn", turn: str | None = None, seed: int = 7, *,
                two_stairs: bool = False, offset=None, rotation: float | None = None,
                second_stair_type: str | None = None, storey_height: float | None = None,
                upper_storey_height: float | None = None, furniture: int | None = None,
                columns: int | None = None, windows: bool | None = None, clutter: float | None = None,
                slab_thickness: float | None = None,
                wall_thickness: float | None = None, variety: bool = False, props: bool = False,
                **stair_kw) -> Scene:
    """Build a random two-storey scene with zero, one or two staircases.

    Parameters
    ----------
    stair_type : one of ``straight, two_straight, quarter_turn, half_turn,
        two_quarter_turn, three_quarter_turn, none, random``
    turn : ``"left"`` (counter-clockwise walking up), ``"right"`` or None (random)
    seed : every random choice derives from it
    two_stairs : a second stairwell across the corridor
    offset : (3,) world position of the building frame's origin (the start of the first
        staircase's first flight, on the bottom storey's floor); default random,
        x, y in [1e3, 5e5] m, z in [-20, 50] m
    rotation : rotation about z (radians); default random in [0, 2 pi)
    second_stair_type : type of the second staircase (default random)
    storey_height : bottom storey height (floor to floor, metres); default random 2.6-4.5
    upper_storey_height : clear height of the top storey (default 2.5-3.2)
    furniture : number of furniture items per corridor storey (default random)
    columns : number of columns in the corridor (default 1 or 2)
    windows : a window in an outer stairwell wall per storey: True, False, or None (half the time)
    clutter : probability of an object (plant pot, box) standing on each landing (default 0.3)
    slab_thickness, wall_thickness : metres (default random 0.2-0.3 and 0.15-0.3)
    variety : draw more kinds of staircase (from a random stream of its own, so that
        ``variety=False`` scenes stay what they were): each flight side against its wall
        (30 %) or 2-8 cm off it, a wall-side handrail on 60 %, a style: concrete
        (closed risers), steel stringers with open treads, stone or wood (a fixed
        ``open_risers`` is kept), and on 30 % of turned stairs an open outer side of the
        first flight with a railing
    props : wider variety of everything else (from random streams of their own, so that
        ``props=False`` scenes stay what they were; :mod:`scan2ifc.synth.props`): columns
        round, square and rectangular 0.2-0.8 m, free, in rows and against walls; more
        kinds of furniture; radiators, pipes, frames and skirting on the corridor walls
        (Wall) and wall-mounted handrails; guard railings of every style around the opening
    **stair_kw : fixed design values for :func:`scan2ifc.synth.staircase.sample_design`
        (riser_height, going, width, riser_counts, nosing, open_risers,
        step_irregularity, handrail_height, well, landing_depth)

    Returns
    -------
    Scene
    """
    check_param(stair_type in STAIR_TYPE_NAMES, "stair_type", "build_scene", f"one of {list(STAIR_TYPE_NAMES)}",
                stair_type)
    check_param(turn in (None, "left", "right"), "turn", "build_scene", "'left', 'right' or None", turn)
    check_param(isinstance(seed, (int, np.integer)), "seed", "build_scene", "an int", seed)
    rng = np.random.default_rng(int(seed))
    kind = _resolve_type(rng, stair_type)
    kinds = [kind]
    if two_stairs and kind != "none":
        kinds.append(second_stair_type or str(rng.choice(list(sc.STAIR_KINDS))))
    shell = _building_shell(rng, kinds, storey_height=storey_height, upper_storey_height=upper_storey_height,
                            wall_thickness=wall_thickness, slab_thickness=slab_thickness, stair_kw=stair_kw)
    p_window = 0.5 if windows is None else float(bool(windows))
    p_clutter = 0.3 if clutter is None else float(clutter)
    wells, designs, storey = _stairwells(rng, kinds, shell, turn=turn, seed=seed, variety=variety,
                                         p_window=p_window, p_clutter=p_clutter, stair_kw=stair_kw, props=props)
    corr, cw = _lay_out_corridor(rng, wells, shell.wall)
    mb = MeshBuilder()
    for w_, pl in zip(wells, corr.placements):
        _place_mesh(mb, w_.mesh, pl)
    heights = ((0.0, storey - shell.slab), (storey, shell.upper))
    _corridor_shell(mb, corr, wells, shell, storey, heights)
    cst = _corridor_contents(mb, rng, corr, cw, wells, storey, heights, furniture=furniture, columns=columns,
                             props=(seed, shell.colors["wall"]) if props else None)

    return _placed_scene(rng, mb, corr, cw, wells, cst, shell, storey, rotation=rotation, offset=offset,
                         info=dict(stair_type=stair_type, stair_types=kinds), designs=designs)
