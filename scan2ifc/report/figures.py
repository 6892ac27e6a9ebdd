"""The pictures of the report, as PNG bytes (matplotlib, Agg canvas, imported lazily).

Each figure is one the thesis uses to explain its method:

* :func:`classified_cloud` — the classified cloud from above and from the side (Fig. 21);
* :func:`z_histogram` — the histogram of the stair points' z with the landing peaks (Fig. 10);
* :func:`flight_parts` — the stair split into its flights, "part a, b, c" (Fig. 11);
* :func:`model_overlay` — the fitted model over the points, side and top (Fig. 15);
* :func:`deviation_map` — the stair points coloured by their distance to the model.

Points are subsampled (deterministically, ``seed``) so that a figure never draws
more than ``max_points``.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence

import numpy as np

from ..constants import Label
from ..types import StairModel, StairParameters

#: colour of each class (Label codes of the thesis)
LABEL_COLOURS = {
    int(Label.UNCLASSIFIED): "#b0b0b0",
    int(Label.WALL): "#8da0cb",
    int(Label.CEILING): "#e5c494",
    int(Label.FLOOR): "#66c2a5",
    int(Label.FURNITURE): "#a6d854",
    int(Label.STAIR): "#fc8d62",
    int(Label.COLUMN): "#e78ac3",
    int(Label.RAILING): "#ffd92f",
}
FLIGHT_COLOURS = ("#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d")


def subsample(n: int, max_points: int, seed: int = 0) -> np.ndarray:
    """Indices of at most ``max_points`` of ``n`` points, sorted, reproducible."""
    if n <= max_points:
        return np.arange(n)
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(n, size=max_points, replace=False))


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return buf.getvalue()


def _label_name(code: int) -> str:
    try:
        return Label(code).name.title()
    except ValueError:
        return f"class {code}"


# --------------------------------------------------------------------------- geometry of a stair
def flight_outline(start, direction, riser_heights, goings, width):
    """Tread and riser rectangles of one flight, following the types.py convention.

    Returns ``(treads, risers)``: lists of (4, 3) corner arrays (metres).
    """
    s = np.asarray(start, dtype=float)
    d = np.array([direction[0], direction[1], 0.0])
    d /= max(np.linalg.norm(d), 1e-12)
    n = np.array([-d[1], d[0], 0.0]) * (width / 2.0)
    up = np.array([0.0, 0.0, 1.0])
    treads, risers = [], []
    dist = np.concatenate([[0.0], np.cumsum(goings)])
    z = np.concatenate([[0.0], np.cumsum(riser_heights)])
    for i in range(len(riser_heights)):
        a = dist[min(i, len(goings))]
        base = s + d * a + up * z[i]
        risers.append(np.array([base - n, base + n, base + n + up * (z[i + 1] - z[i]), base - n + up * (z[i + 1] - z[i])]))
        if 1 <= i + 1 <= len(goings) and i + 1 < len(riser_heights):
            p0 = s + d * dist[i] + up * z[i + 1]
            p1 = s + d * dist[i + 1] + up * z[i + 1]
            treads.append(np.array([p0 - n, p1 - n, p1 + n, p0 + n]))
    return treads, risers


def model_geometry(model: StairModel):
    """``(treads, risers, landings)`` of a fitted model: lists of corner arrays."""
    treads, risers, landings = [], [], []
    for f in model.flights:
        t, r = flight_outline(f.start, f.direction, [f.riser_height] * f.risers, [f.going] * f.treads, f.width)
        treads += t
        risers += r
    for lm in model.landings:
        if lm.outline:
            landings.append(np.array([(x, y, lm.elevation) for x, y in lm.outline], dtype=float))
    return treads, risers, landings


def measured_geometry(stair: StairParameters):
    """``(treads, risers, landings)`` of a measurement (its per-step values)."""
    treads, risers, landings = [], [], []
    for f in stair.flights:
        rh = f.riser_heights or (f.riser_height.value,) * f.risers
        gs = f.goings or (f.going.value,) * f.treads
        t, r = flight_outline(f.start, f.direction, rh, gs, f.width.value)
        treads += t
        risers += r
    for lnd in stair.landings:
        if lnd.outline:
            landings.append(np.array([(x, y, lnd.elevation.value) for x, y in lnd.outline], dtype=float))
    return treads, risers, landings


def stair_box(stair: StairParameters, margin: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box (lo, hi) around a stair's flights and landings, plus ``margin``."""
    pts = []
    treads, risers, landings = measured_geometry(stair)
    for poly in treads + risers + landings:
        pts.append(poly)
    if not pts:
        return np.full(3, np.inf), np.full(3, -np.inf)
    allp = np.vstack(pts)
    lo, hi = allp.min(axis=0) - margin, allp.max(axis=0) + margin
    return lo, hi


def points_of_stair(xyz: np.ndarray, labels: np.ndarray | None, stair: StairParameters, margin: float = 0.3,
                    classes: Sequence[int] = (int(Label.STAIR),)) -> np.ndarray:
    """Boolean mask of the points of ``classes`` (the stair class; railings left out as
    the thesis's extraction leaves them out) inside the stair's box."""
    lo, hi = stair_box(stair, margin)
    mask = np.all((xyz >= lo) & (xyz <= hi), axis=1)
    if labels is not None:
        mask &= np.isin(labels, [int(v) for v in classes])
    return mask


def plot_origin(xyz: np.ndarray | None, offset: np.ndarray | None = None) -> np.ndarray:
    """A round plan origin (x, y, 0) near the points so that axes of survey
    coordinates (x, y ~ 1e5-1e6 m) read in plain metres; zeros for local data."""
    if offset is not None and np.any(np.asarray(offset)[:2] != 0):
        o = np.asarray(offset, dtype=float).copy()
    elif xyz is not None and len(xyz) and np.abs(xyz[:, :2]).max() > 1000:
        o = np.r_[np.floor(xyz[:, :2].min(axis=0) / 10.0) * 10.0, 0.0]
    else:
        return np.zeros(3)
    o[2] = 0.0
    return o


def _axis_name(name: str, origin) -> str:
    o = {"x": origin[0], "y": origin[1]}.get(name, 0.0) if origin is not None else 0.0
    return f"{name} (m)" if not o else f"{name} − {o:,.0f} (m)"


def assign_parts(xyz: np.ndarray, stair: StairParameters, *, tolerance: float = 0.15, landing_tolerance: float = 0.04) -> np.ndarray:
    """Part of each point: flight index 0.., ``-2`` for a landing, ``-1`` for neither.

    A point belongs to the flight whose sloping walking line (from the foot of the
    first riser to the top nosing) it is closest to in height, among the flights
    whose plan strip contains it; a point on a landing's outline at its elevation
    belongs to the landing.
    """
    from matplotlib.path import Path as MplPath

    n = len(xyz)
    part = np.full(n, -1, dtype=np.int64)
    best = np.full(n, np.inf)
    for k, f in enumerate(stair.flights):
        s = np.asarray(f.start, dtype=float)
        d = np.array([f.direction[0], f.direction[1]], dtype=float)
        d /= max(np.linalg.norm(d), 1e-12)
        nrm = np.array([-d[1], d[0]])
        rel = xyz[:, :2] - s[:2]
        along = rel @ d
        across = np.abs(rel @ nrm)
        run = max(f.run, 1e-6)
        inside = (along >= -tolerance) & (along <= run + tolerance) & (across <= f.width.value / 2 + tolerance)
        zline = s[2] + np.clip(along, 0, run) / run * f.rise
        err = np.abs(xyz[:, 2] - zline)
        ok = inside & (err < best) & (err < f.rise / max(f.risers, 1) * 2 + tolerance)
        part[ok] = k
        best[ok] = err[ok]
    for lnd in stair.landings:
        if len(lnd.outline) < 3:
            continue
        path = MplPath(np.asarray(lnd.outline, dtype=float))
        # a landing is a horizontal surface: only points close to its elevation
        # (the next flight's first riser stands on its edge)
        near = np.abs(xyz[:, 2] - lnd.elevation.value) < landing_tolerance
        if near.any():
            idx = np.flatnonzero(near)
            on = path.contains_points(xyz[idx, :2], radius=tolerance)
            part[idx[on]] = -2
    return part


# --------------------------------------------------------------------------- the figures
def classified_cloud(xyz: np.ndarray, labels: np.ndarray | None, *, max_points: int = 200_000, seed: int = 0,
                     origin=None) -> bytes:
    """The classified cloud from above and from the side (thesis Fig. 21)."""
    origin = np.zeros(3) if origin is None else np.asarray(origin, dtype=float)
    idx = subsample(len(xyz), max_points, seed)
    p = xyz[idx] - origin
    lab = labels[idx] if labels is not None else np.zeros(len(idx), dtype=np.int64)
    span = p.max(axis=0) - p.min(axis=0) if len(p) else np.ones(3)
    side_axis = 0 if span[0] >= span[1] else 1
    fig = _figure(12, 5.2)
    ax_top, ax_side = fig.subplots(1, 2, width_ratios=[1, 1.3])
    for code in sorted(set(np.unique(lab).tolist())):
        m = lab == code
        colour = LABEL_COLOURS.get(int(code), "#444444")
        name = f"{_label_name(int(code))} ({int(code)})"
        # draw stairs last-ish (bigger) so the interesting class is visible
        size = 0.6 if int(code) in (int(Label.STAIR), int(Label.RAILING)) else 0.2
        ax_top.scatter(p[m, 0], p[m, 1], s=size, c=colour, marker=".", linewidths=0, label=name, rasterized=True)
        ax_side.scatter(p[m, side_axis], p[m, 2], s=size, c=colour, marker=".", linewidths=0, rasterized=True)
    ax_top.set_aspect("equal", adjustable="datalim")
    ax_top.set_xlabel(_axis_name("x", origin))
    ax_top.set_ylabel(_axis_name("y", origin))
    ax_top.set_title("Classified points, top view")
    ax_side.set_aspect("equal", adjustable="datalim")
    ax_side.set_xlabel(_axis_name("xy"[side_axis], origin))
    ax_side.set_ylabel("z (m)")
    ax_side.set_title("Classified points, side view")
    leg = ax_top.legend(loc="upper left", fontsize=8, markerscale=12, frameon=True)
    leg.get_frame().set_alpha(0.85)
    fig.suptitle(f"{len(xyz):,} points" + (f" (plotted {len(idx):,})" if len(idx) < len(xyz) else ""), fontsize=10)
    return _png(fig)


def z_histogram(z: np.ndarray, stair: StairParameters | None = None, *, bin_size: float = 0.01) -> bytes:
    """Histogram of the stair points' z with the landings and floors marked (thesis Fig. 10)."""
    fig = _figure(10, 3.8)
    ax = fig.subplots()
    z = np.asarray(z, dtype=float)
    z = z[np.isfinite(z)]
    if len(z):
        lo, hi = float(z.min()), float(z.max())
        bins = max(10, min(2000, int(math.ceil((hi - lo) / bin_size)) + 1))
        ax.hist(z, bins=bins, color="#fc8d62", edgecolor="none")
    if stair is not None:
        marks = [("bottom", stair.bottom_elevation.value, "#1b9e77"), ("top", stair.top_elevation.value, "#1b9e77")]
        marks += [(f"landing {i + 1}", lnd.elevation.value, "#7570b3") for i, lnd in enumerate(stair.landings)]
        ymax = ax.get_ylim()[1]
        for name, value, colour in marks:
            if not math.isfinite(value):
                continue
            ax.axvline(value, color=colour, linestyle="--", linewidth=1.2)
            ax.text(value, ymax * 0.97, f" {name}\n z={value:.3f}", color=colour, fontsize=8, va="top")
    ax.set_xlabel("z (m)")
    ax.set_ylabel(f"points per {bin_size * 100:g} cm")
    ax.set_title("Most frequent z coordinates of the stair points: the landings show as peaks")
    return _png(fig)


def flight_parts(xyz: np.ndarray, stair: StairParameters, *, max_points: int = 60_000, seed: int = 0, origin=None) -> bytes:
    """The stair's points split into its flights, one 3-D panel per part (thesis Fig. 11)."""
    origin = np.zeros(3) if origin is None else np.asarray(origin, dtype=float)
    idx = subsample(len(xyz), max_points, seed)
    part = assign_parts(xyz[idx], stair)
    p = xyz[idx] - origin
    nf = max(len(stair.flights), 1)
    fig = _figure(min(4.2 * nf + 4.2, 18), 4.4)
    axes = [fig.add_subplot(1, nf + 1, k + 1, projection="3d") for k in range(nf + 1)]
    lo = p.min(axis=0) if len(p) else np.zeros(3)
    hi = p.max(axis=0) if len(p) else np.ones(3)
    for k, ax in enumerate(axes):
        if k == 0:
            for j in range(nf):
                m = part == j
                ax.scatter(p[m, 0], p[m, 1], p[m, 2], s=0.8, c=FLIGHT_COLOURS[j % len(FLIGHT_COLOURS)], marker=".", linewidths=0)
            m = part == -2
            ax.scatter(p[m, 0], p[m, 1], p[m, 2], s=0.6, c="#999999", marker=".", linewidths=0)
            ax.set_title("whole stair (landings grey)", fontsize=9)
        else:
            j = k - 1
            m = part == j
            ax.scatter(p[m, 0], p[m, 1], p[m, 2], s=1.5, c=FLIGHT_COLOURS[j % len(FLIGHT_COLOURS)], marker=".", linewidths=0)
            f = stair.flights[j]
            ax.set_title(f"part {chr(97 + j) if j < 26 else j + 1}: {f.risers} risers, {int(m.sum()):,} pts", fontsize=9)
        sel = p[part == k - 1] if k > 0 and np.any(part == k - 1) else p
        a = sel.min(axis=0) if len(sel) else lo
        b = sel.max(axis=0) if len(sel) else hi
        ax.set_xlim(a[0], b[0])
        ax.set_ylim(a[1], b[1])
        ax.set_zlim(a[2], b[2])
        ax.set_box_aspect((max(b[0] - a[0], 1e-3), max(b[1] - a[1], 1e-3), max(b[2] - a[2], 1e-3)), zoom=1.1)
        ax.view_init(elev=28, azim=-60)
        ax.tick_params(labelsize=6)
    return _png(fig)


def _walking_offsets(stair_flights) -> list[float]:
    """Distance along the walking line (m) at which each flight starts: the runs
    before it plus the plan gaps (landings) between one flight's end and the next's start."""
    off = [0.0]
    for a, b in zip(stair_flights[:-1], stair_flights[1:]):
        gap = math.hypot(b.start[0] - a.end[0], b.start[1] - a.end[1])
        off.append(off[-1] + _run(a) + gap)
    return off


def _run(f) -> float:
    return float(f.run) if hasattr(f, "run") else float(f.treads * f.going)


def _profile(off: float, start, riser_heights, goings) -> np.ndarray:
    """Stepped profile (distance along the walking line, z) of one flight."""
    d, z = off, float(start[2])
    pts = [(d, z)]
    for i, h in enumerate(riser_heights):
        z += h
        pts.append((d, z))
        if i < len(goings) and i < len(riser_heights) - 1:
            d += goings[i]
            pts.append((d, z))
    return np.array(pts)


def developed_coordinates(xyz: np.ndarray, stair: StairParameters, part: np.ndarray) -> np.ndarray:
    """Distance of each point along the stair's walking line (NaN for points of no part).

    Flight points are measured along their flight from its first riser; landing points
    continue the flight below them, clipped to the landing's stretch of the walking line.
    """
    flights = stair.flights
    off = _walking_offsets(flights)
    u = np.full(len(xyz), np.nan)
    for k, f in enumerate(flights):
        d = np.array(f.direction[:2], dtype=float)
        d /= max(np.linalg.norm(d), 1e-12)
        along = (xyz[:, :2] - np.asarray(f.start[:2])) @ d
        m = part == k
        u[m] = off[k] + along[m]
        if k + 1 < len(flights):
            # landing points at this flight's top elevation
            lm = (part == -2) & (np.abs(xyz[:, 2] - f.end[2]) < 0.15)
            gap = off[k + 1] - off[k] - _run(f)
            u[lm] = off[k] + _run(f) + np.clip(along[lm] - _run(f), 0.0, gap)
    return u


def model_overlay(xyz: np.ndarray, model: StairModel | None = None, stair: StairParameters | None = None,
                  *, max_points: int = 60_000, seed: int = 0, origin=None) -> bytes:
    """The fitted model (and the measured steps) over the points: a developed
    elevation along the walking line and a plan (thesis Fig. 15)."""
    if model is None and stair is None:
        raise ValueError("model_overlay needs a model or a stair")
    if model is not None:
        treads, risers, landings = model_geometry(model)
        what = f"fitted model ({model.template})" if model.template else "fitted model"
    else:
        treads, risers, landings = measured_geometry(stair)
        what = "measured steps"
    origin = np.zeros(3) if origin is None else np.asarray(origin, dtype=float)
    idx = subsample(len(xyz), max_points, seed)
    p = xyz[idx]
    fig = _figure(13, 5.0)
    ax_side, ax_top = fig.subplots(1, 2, width_ratios=[1.4, 1])

    # ---- developed elevation along the walking line
    ref = stair if stair is not None else model
    flights = ref.flights
    if stair is not None and len(p):
        part = assign_parts(p, stair)
        u = developed_coordinates(p, stair, part)
        ok = np.isfinite(u)
        ax_side.scatter(u[ok], p[ok, 2], s=1.0, c="#777777", marker=".", linewidths=0, rasterized=True, label="points")
    off = _walking_offsets(flights)
    if stair is not None:
        for k, f in enumerate(stair.flights):
            rh = f.riser_heights or (f.riser_height.value,) * f.risers
            gs = f.goings or (f.going.value,) * f.treads
            prof = _profile(off[k], f.start, rh, gs)
            ax_side.plot(prof[:, 0], prof[:, 1], color="#1b9e77", linewidth=1.0, linestyle="--" if model is not None else "-",
                         label="measured steps" if k == 0 else None)
    if model is not None:
        moff = _walking_offsets(model.flights) if stair is None or len(stair.flights) != len(model.flights) else off
        for k, f in enumerate(model.flights):
            prof = _profile(moff[k], f.start, [f.riser_height] * f.risers, [f.going] * f.treads)
            ax_side.plot(prof[:, 0], prof[:, 1], color="#d95f02", linewidth=1.6, label="fitted model" if k == 0 else None)
            if k + 1 < len(model.flights):
                ax_side.plot([moff[k] + _run(f), moff[k + 1]], [f.end[2], f.end[2]], color="#7570b3", linewidth=2.2,
                             label="landing" if k == 0 else None)
    ax_side.set_xlabel("distance along the walking line (m)")
    ax_side.set_ylabel("z (m)")
    ax_side.set_title(f"Developed elevation: {what} over the points")
    ax_side.legend(loc="upper left", fontsize=8, markerscale=10)
    ax_side.set_aspect("equal", adjustable="datalim")

    # ---- plan (shifted to the plot origin)
    p = p - origin
    treads = [t - origin for t in treads]
    landings = [t - origin for t in landings]
    ax_top.scatter(p[:, 0], p[:, 1], s=0.3, c="#9a9a9a", marker=".", linewidths=0, rasterized=True, label="points")
    for kind, polys, colour in (("landing", landings, "#7570b3"), ("tread", treads, "#d95f02")):
        for j, poly in enumerate(polys):
            closed = np.vstack([poly, poly[:1]])
            ax_top.plot(closed[:, 0], closed[:, 1], color=colour, linewidth=1.3 if kind == "landing" else 0.9,
                        label=kind if j == 0 else None)
    for k, f in enumerate(flights):
        s0 = np.asarray(f.start[:2], dtype=float) - origin[:2]
        d = np.asarray(f.direction[:2], dtype=float)
        ax_top.annotate("", xy=s0 + d * 0.8 * _run(f), xytext=s0, arrowprops={"arrowstyle": "->", "color": "#333333", "lw": 1.0})
        ax_top.text(s0[0], s0[1], f" {chr(97 + k) if k < 26 else k + 1}", fontsize=10, color="#333333", fontweight="bold")
    ax_top.set_aspect("equal", adjustable="datalim")
    ax_top.set_xlabel(_axis_name("x", origin))
    ax_top.set_ylabel(_axis_name("y", origin))
    ax_top.set_title("Plan: treads, landings and walking direction")
    ax_top.legend(loc="best", fontsize=8, markerscale=10)
    return _png(fig)


def deviation_map(xyz: np.ndarray, deviation: np.ndarray, stair: StairParameters | None = None, *,
                  max_points: int = 60_000, seed: int = 0, origin=None, limit: float = 0.1) -> bytes:
    """Heat map of the stair points' signed distance to the fitted model: the plan and
    the developed elevation along the walking line (a side view without a measurement).

    The colour scale is symmetric about zero and spans the 95th percentile of the
    absolute deviation (at least 5 mm, at most ``limit``); larger deviations are
    drawn on top.
    """
    origin = np.zeros(3) if origin is None else np.asarray(origin, dtype=float)
    idx = subsample(len(xyz), max_points, seed)
    p = np.asarray(xyz, dtype=float)[idx]
    mm = 1000.0 * np.asarray(deviation, dtype=float)[idx]
    order = np.argsort(np.abs(mm), kind="stable")  # the largest last, on top
    p, mm = p[order], mm[order]
    lim = float(np.clip(np.percentile(np.abs(mm), 95), 5.0, 1000.0 * limit)) if len(mm) else 5.0
    fig = _figure(13, 5.0)
    ax_top, ax_side = fig.subplots(1, 2, width_ratios=[1, 1.4])
    q = p - origin
    kw = {"c": mm, "cmap": "RdBu_r", "vmin": -lim, "vmax": lim, "marker": ".", "linewidths": 0, "rasterized": True}
    sc = ax_top.scatter(q[:, 0], q[:, 1], s=1.5, **kw)
    ax_top.set_aspect("equal", adjustable="datalim")
    ax_top.set_xlabel(_axis_name("x", origin))
    ax_top.set_ylabel(_axis_name("y", origin))
    ax_top.set_title("Deviation, plan")
    if stair is not None and len(p):
        u = developed_coordinates(p, stair, assign_parts(p, stair))
        ok = np.isfinite(u)
        ax_side.scatter(u[ok], p[ok, 2], s=1.5, **{**kw, "c": mm[ok]})
        ax_side.set_xlabel("distance along the walking line (m)")
    elif len(p):
        span = np.ptp(q[:, :2], axis=0)
        a = 0 if span[0] >= span[1] else 1
        ax_side.scatter(q[:, a], p[:, 2], s=1.5, **kw)
        ax_side.set_xlabel(_axis_name("xy"[a], origin))
    ax_side.set_ylabel("z (m)")
    ax_side.set_aspect("equal", adjustable="datalim")
    rms = float(np.sqrt(np.mean(mm**2))) if len(mm) else math.nan
    ax_side.set_title(f"Deviation along the walking line (RMS {rms:.1f} mm of the points drawn)")
    fig.colorbar(sc, ax=[ax_top, ax_side], label="signed distance to the model (mm), outside +", shrink=0.9)
    return _png(fig)


def timings_chart(timings: dict[str, float]) -> bytes:
    """Horizontal bars of the run time of each stage (s)."""
    names = list(timings)
    values = [float(timings[k]) for k in names]
    fig = _figure(8, 0.35 * len(names) + 1.2)
    ax = fig.subplots()
    ax.barh(names[::-1], values[::-1], color="#8da0cb")
    for i, v in enumerate(values[::-1]):
        ax.text(v, i, f" {v:.2f} s", va="center", fontsize=8)
    ax.set_xlabel("seconds")
    ax.set_title("Run time of each stage")
    if values:
        ax.set_xlim(0, max(values) * 1.25 + 1e-9)
    return _png(fig)


def stairs_of(stairs: Sequence[StairParameters], models: Sequence[StairModel]) -> list[tuple[StairParameters | None, StairModel | None]]:
    """Pair measurements with models by index (a model's ``measured`` fills a gap)."""
    n = max(len(stairs), len(models))
    out = []
    for i in range(n):
        m = models[i] if i < len(models) else None
        s = stairs[i] if i < len(stairs) else (m.measured if m is not None else None)
        out.append((s, m))
    return out
