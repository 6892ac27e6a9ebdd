"""One self-contained HTML report: the pictures, the parameter tables, the checks,
the uncertainty and the run time of each stage.

The PNG figures are embedded as base64 ``data:`` URIs, the style sheet is inline:
the file opens in any browser, offline, and can be mailed as it is.
"""

from __future__ import annotations

import base64
import html
import logging
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._version import __version__
from ..atomic import write_text
from ..errors import check_param
from ..export import tables
from ..types import Classification, PointCloud, StairModel, StairParameters
from . import figures
from .evaluate import _signed

log = logging.getLogger(__name__)

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0;color:#222;background:#fafafa}
main{max-width:1320px;margin:auto;padding:16px 28px 60px}
h1{font-size:1.6em;margin:.4em 0 .1em} h2{border-bottom:2px solid #ddd;padding-bottom:4px;margin-top:1.8em}
h3{margin:1.2em 0 .4em}
.sub{color:#666;margin:0 0 1em}
table{border-collapse:collapse;margin:.4em 0 1em;font-size:.92em;background:#fff}
th,td{border:1px solid #ddd;padding:3px 8px;text-align:right}
th{background:#f0f0f0} td.l,th.l{text-align:left}
tr.total td{font-weight:600;background:#f6f6f6}
.pass{color:#1a7f37;font-weight:600}.fail{color:#cf222e;font-weight:600}.indeterminate{color:#9a6700;font-weight:600}
figure{margin:.6em 0 1.4em;background:#fff;border:1px solid #e4e4e4;padding:8px}
figure img{max-width:100%;height:auto;display:block}
figcaption{color:#555;font-size:.9em;margin-top:4px}
.bar{background:#8da0cb;height:10px;display:inline-block;vertical-align:middle}
.cards{display:flex;gap:12px;flex-wrap:wrap}.card{background:#fff;border:1px solid #e4e4e4;padding:8px 14px}
.card b{display:block;font-size:1.3em}
details{margin:.4em 0 1em}summary{cursor:pointer;color:#0550ae}
"""


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _f(x, digits: int = 3) -> str:
    v = tables.as_number(x)
    return "" if v is None else f"{v:.{digits}f}"


def _img(png: bytes, alt: str, caption: str) -> str:
    data = base64.b64encode(png).decode("ascii")
    return f'<figure><img alt="{_e(alt)}" src="data:image/png;base64,{data}"><figcaption>{_e(caption)}</figcaption></figure>'


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], *, left: int = 1, row_class: Sequence[str] | None = None,
           left_columns: Sequence[int] = ()) -> str:
    """An HTML table; cells are already escaped. Text columns (the first ``left`` and
    those in ``left_columns``) are left-aligned, numbers right-aligned."""
    lefts = set(range(left)) | set(left_columns)
    out = ["<table><thead><tr>"]
    out += [f'<th class="l">{_e(h)}</th>' if i in lefts else f"<th>{_e(h)}</th>" for i, h in enumerate(header)]
    out.append("</tr></thead><tbody>")
    for k, row in enumerate(rows):
        cls = f' class="{row_class[k]}"' if row_class and row_class[k] else ""
        out.append(f"<tr{cls}>")
        out += [f'<td class="l">{c}</td>' if i in lefts else f"<td>{c}</td>" for i, c in enumerate(row)]
        out.append("</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def _parameter_table(stair: StairParameters | None, model: StairModel | None) -> str:
    if model is not None:
        rows = tables.flight_rows(model)
        total = tables.total_row(model)
        body = [[_e(r.label), str(r.steps), _f(r.width), _f(r.length), _f(r.height), _f(r.tread_height, 4), _f(r.tread_width, 4)] for r in rows]
        body.append(["Total/Average", str(total.steps), "", "", _f(total.height), _f(total.tread_height, 4), _f(total.tread_width, 4)])
        note = "Values of the fitted design (what the IFC file and the Excel sheet hold)."
    else:
        rows = tables.measured_flight_rows(stair)
        steps = sum(r.steps for r in rows)
        height = sum(r.height for r in rows)
        goings = [g for f in stair.flights for g in (f.goings or ())]
        body = [[_e(r.label), str(r.steps), _f(r.width), _f(r.length), _f(r.height), _f(r.tread_height, 4), _f(r.tread_width, 4)] for r in rows]
        body.append(["Total/Average", str(steps), "", "", _f(height), _f(height / steps if steps else math.nan, 4),
                     _f(np.mean(goings) if goings else math.nan, 4)])
        note = "Measured values (no fitted model)."
    header = ("Flight", "Steps", "Width (m)", "Length (m)", "Height (m)", "Tread Height (m)", "Tread Width (m)")
    return _table(header, body, row_class=[""] * (len(body) - 1) + ["total"]) + f'<p class="sub">{_e(note)}</p>'


def _agreement_table(model: StairModel) -> str:
    """The written values beside the measured ones, wherever they differ; and the fit's warnings."""
    rows = tables.agreement_rows(model)
    warn = "".join(f'<p class="sub">Warning: {_e(w)}</p>' for w in model.warnings)
    if not rows:
        return warn
    body = [[_e(r.item), _e(r.quantity), _f(r.fitted, 4), _f(r.measured, 4), _f(r.difference, 4), _f(r.allowed, 4),
             "yes" if r.agrees else "NO"] for r in rows]
    unit = " (m; direction in degrees, start as the distance)"
    return ("<h3>Fitted and measured</h3>"
            + _table(("Item", "Quantity", "Fitted", "Measured", "Difference", "Allowed", "Agrees"), body, left=2)
            + f'<p class="sub">{_e("Where the written design differs from the measurement" + unit + ".")}</p>' + warn)


def _measured_table(stair: StairParameters) -> str:
    body = []
    for i, f in enumerate(stair.flights):
        rh = np.asarray(f.riser_heights, dtype=float)
        gs = np.asarray(f.goings, dtype=float)
        body.append([
            _e(tables.flight_label(i)), str(f.risers), str(f.treads),
            f"{_f(f.riser_height.value, 4)} ± {_f(f.riser_height.uncertainty, 4)}",
            f"{_f(f.going.value, 4)} ± {_f(f.going.uncertainty, 4)}",
            f"{_f(f.width.value)} ± {_f(f.width.uncertainty, 4)}",
            _f(rh.std() if len(rh) > 1 else math.nan, 4), _f(gs.std() if len(gs) > 1 else math.nan, 4),
            _e(f"({f.direction[0]:+.2f}, {f.direction[1]:+.2f})"), "yes" if f.winder else "",
        ])
    header = ("Flight", "Risers", "Treads", "Riser (m)", "Going (m)", "Width (m)", "Riser spread (m)", "Going spread (m)", "Direction", "Winder")
    return _table(header, body)


def _steps_table(stair: StairParameters | None, model: StairModel | None) -> str:
    if model is not None and (model.measured is not None or stair is None):
        rows = tables.step_rows(model)
        body = [[_e(r.flight), str(r.step), _f(r.riser_height, 4), _f(r.going, 4), _f(r.tread_elevation),
                 _f(r.riser_height - r.model_riser_height, 4), _f(r.going - r.model_going, 4)] for r in rows]
        header = ("Flight", "Step", "Riser (m)", "Going (m)", "Tread z (m)", "Riser − model (m)", "Going − model (m)")
    else:
        body = []
        for i, f in enumerate(stair.flights):
            z = f.start[2]
            for k, h in enumerate(f.riser_heights):
                z += h
                g = f.goings[k] if k < len(f.goings) else math.nan
                body.append([_e(tables.flight_label(i)), str(k + 1), _f(h, 4), _f(g, 4), _f(z)])
        header = ("Flight", "Step", "Riser (m)", "Going (m)", "Tread z (m)")
    return f"<details><summary>Every step ({len(body)})</summary>{_table(header, body, left=2)}</details>"


def _checks_table(records: list[dict]) -> str:
    if not records:
        return '<p class="sub">No code checks were run.</p>'
    body = []
    counts = {"pass": 0, "fail": 0, "indeterminate": 0}
    for c in records:
        counts[c["status"]] = counts.get(c["status"], 0) + 1
        body.append([
            _e(c["rule_id"]), _e(c["flight"]), f'<span class="{_e(c["status"])}">{_e(c["status"])}</span>',
            _f(c["actual"], 4), _f(c["uncertainty"], 4), _e(c["limit_text"]), _e(c["unit"]), _e(c["message"]),
        ])
    summary = ", ".join(f"{v} {k}" for k, v in counts.items() if v)
    header = ("Rule", "Flight", "Status", "Actual", "Uncertainty (1σ)", "Limit", "Unit", "Message")
    return f'<p class="sub">{_e(summary)}</p>' + _table(header, body, left=3, left_columns=(6, 7))


def _uncertainty_table(stair: StairParameters | None, model: StairModel | None) -> str:
    rows = tables.uncertainty_rows(stair, model)
    if not rows:
        return '<p class="sub">No uncertainty recorded.</p>'
    body = [[_e(r.item), _e(r.quantity), _f(r.value, 4), _f(r.uncertainty, 4), str(r.support or ""), _f(r.residual, 4), _e(r.unit)] for r in rows]
    return _table(("Item", "Quantity", "Value", "Uncertainty (1σ)", "Support", "Residual (RMS)", "Unit"), body, left=2)


def _timings_table(timings: Mapping[str, float]) -> str:
    total = sum(float(v) for v in timings.values()) or 1.0
    body = [
        [_e(k), f"{float(v):.2f}", f'<span class="bar" style="width:{max(1, int(300 * float(v) / total))}px"></span> {100 * float(v) / total:.0f} %']
        for k, v in timings.items()
    ]
    body.append(["total", f"{sum(float(v) for v in timings.values()):.2f}", ""])
    return _table(("Stage", "Seconds", "Share"), body, row_class=[""] * (len(body) - 1) + ["total"]).replace(
        "<td>" + "<span", '<td class="l"><span')


def _view3d_section(xyz, labels, models, deviations, origin, max_points: int, seed: int) -> str:
    from .view3d import view3d_html

    frag = view3d_html(xyz, labels, [m for m in models if m is not None], deviations=deviations, origin=origin,
                       max_points=max_points, seed=seed)
    return ("<h2>3-D view</h2><figure>" + frag + "<figcaption>The scan"
            + (f" (at most {max_points:,} points)" if xyz is not None and len(xyz) > max_points else "")
            + " and the fitted stair: drag to orbit, scroll to zoom, click a legend entry to hide it"
            + ("; the buttons colour the points by class or by their deviation from the model" if deviations else "")
            + ".</figcaption></figure>")


def _mm(x) -> str:
    v = tables.as_number(x)
    return "" if v is None or not math.isfinite(v) else f"{1000.0 * v:.1f}"


def _deviation_section(xyz, stair, dev, origin, max_points: int, seed: int) -> str:
    """The heat map of one staircase's deviation and its table per element."""
    out = ["<h3>Deviation of the model from the scan</h3>"]
    if not dev.count:
        out.append(f'<p class="sub">No stair point within {1000 * dev.max_distance:.0f} mm of the model '
                   f"({len(dev.index):,} in its box).</p>")
        return "".join(out)
    out.append(f'<p class="sub">RMS {_mm(dev.rms)} mm, largest {_mm(dev.largest)} mm over {dev.count:,} points of the '
               f"treads, risers, landings and floors (signed distance to the model, outside +); "
               f"{dev.far:,} points farther than {1000 * dev.max_distance:.0f} mm from every face left out. "
               f"Robust RMS {_mm(dev.robust_rms)} mm: 1.4826 x the median absolute distance of the same points, "
               f"the RMS they would have if all spread as most do; mixed pixels (returns between an edge and "
               f"the surface behind it), stray returns and misclassified points raise the RMS, not this.</p>")
    walk_ids = [i for i, e in enumerate(dev.elements) if e.kind != "side"]
    on = np.isin(dev.element, walk_ids)
    if on.any():
        out.append(_img(figures.deviation_map(xyz[dev.index[on]], dev.distance[on], stair, max_points=max_points,
                                              seed=seed, origin=origin, limit=dev.max_distance),
                        "deviation heat map", "The points of the treads, risers, landings and floors coloured by their "
                        "signed distance to the fitted model (red above or in front of the surface, blue below or "
                        "behind it), in plan and along the walking line."))
    walking = [e for e in dev.elements if e.kind != "side" and e.count]
    rows = [[_e(e.name), f"{e.count:,}", _mm(e.rms), _mm(e.mean), _mm(e.largest)] for e in walking]
    header = ("Element", "Points", "RMS (mm)", "Mean (mm)", "Largest (mm)")
    out.append(_table(header, rows))
    sides = [e for e in dev.elements if e.kind == "side" and e.count]
    if sides:
        rows = [[_e(e.name), f"{e.count:,}", _mm(e.rms), _mm(e.mean), _mm(e.largest)] for e in sides]
        out.append("<details><summary>Faces the fit does not measure (stringer sides, soffits, landing edges)</summary>"
                   + _table(header, rows) + "</details>")
    return "".join(out)


def _labels_array(labels, cloud: PointCloud | None) -> np.ndarray | None:
    if isinstance(labels, Classification):
        return np.asarray(labels.labels)
    if labels is not None:
        return np.asarray(labels)
    if cloud is not None and cloud.labels is not None:
        return np.asarray(cloud.labels)
    return None


def render_report(
    path: str | os.PathLike,
    *,
    cloud: PointCloud | None = None,
    labels: Classification | np.ndarray | None = None,
    stairs: Sequence[StairParameters] = (),
    models: Sequence[StairModel] = (),
    checks: Sequence[Sequence[Any]] | None = None,
    timings: Mapping[str, float] | None = None,
    title: str = "scan2ifc report",
    evaluation=None,
    max_points: int = 200_000,
    seed: int = 0,
    deviations: Sequence[Any] | None = None,
    view3d: bool = True,
    view3d_points: int = 100_000,
) -> None:
    """Write one self-contained HTML report (figures embedded as PNG).

    Parameters
    ----------
    path : path-like
        The ``.html`` file to write (atomically).
    cloud : PointCloud, optional
        The scan; without it the report has tables only.
    labels : Classification or (n,) int array, optional
        Class code of every point (default: ``cloud.labels``).
    stairs, models : sequences
        The measured staircases and their fitted models, paired by index (a
        model's ``measured`` stands in for a missing measurement).
    checks : sequence of sequences of RuleResult or mapping, optional
        ``checks[i]`` are the results of staircase ``i``.
    timings : {stage: seconds}, optional
        Run time of each pipeline stage.
    title : str
        Heading of the report.
    evaluation : EvaluationTable, optional
        A deviation table against a truth (see :func:`scan2ifc.report.evaluate`).
    max_points : int
        At most this many points are drawn per figure.
    seed : int
        Seed of the point subsampling.
    deviations : sequence of StairDeviation, optional
        Per model its deviation from the scan (:func:`scan2ifc.deviation.stair_deviations`,
        its points indexed into ``cloud``): a heat map and a table per staircase.
    view3d : bool
        Add the interactive 3-D view of the scan and the models (plotly.js embedded, ~5 MB).
    view3d_points : int
        At most this many points in the 3-D view (per colouring).
    """
    check_param(isinstance(max_points, int) and max_points >= 1000, "max_points", "render_report", "an int >= 1000", max_points)
    lab = _labels_array(labels, cloud)
    if cloud is not None and lab is not None:
        check_param(len(lab) == len(cloud), "labels", "render_report", f"one label per point ({len(cloud)})", f"{len(lab)} labels")
    pairs = figures.stairs_of(list(stairs), list(models))
    xyz = cloud.xyz if cloud is not None else None
    origin = figures.plot_origin(xyz, cloud.offset if cloud is not None else None)
    plot = _Plot(xyz, lab, origin, max_points, seed)
    parts = _heading(title, pairs, cloud)
    if xyz is not None and len(xyz):
        parts.append("<h2>Classified point cloud</h2>")
        parts.append(_img(figures.classified_cloud(xyz, lab, max_points=max_points, seed=seed, origin=origin), "classified cloud",
                          "Every point coloured by its class, from above and from the side (like the thesis's Figure 21)."))
    if view3d and (models or (xyz is not None and len(xyz))):
        parts.append(_view3d_section(xyz, lab, models, deviations, origin, view3d_points, seed))
    for i, (s, m) in enumerate(pairs):
        deviation = deviations[i] if deviations is not None and i < len(deviations) else None
        parts += _stair_section(_stair_name(i, s, m), s, m, plot, tables.checks_for(checks, i), deviation)
    if evaluation is not None:
        parts += _evaluation_section(evaluation)
    if timings:
        parts.append("<h2>Run time</h2>")
        parts.append(_timings_table(timings))
    parts.append("</main></body></html>\n")
    write_text(path, "".join(parts))
    log.info("wrote %s", path)


@dataclass(frozen=True)
class _Plot:
    """What the figures of a report draw from: the scan's points (or None), their labels, the plot origin, the subsampling."""

    xyz: np.ndarray | None
    labels: np.ndarray | None
    origin: Any
    max_points: int
    seed: int


def _stair_name(i: int, s: StairParameters | None, m: StairModel | None) -> str:
    return (m.name if m is not None and m.name else (s.name if s is not None and s.name else f"Staircase {i + 1}"))


def _heading(title: str, pairs, cloud: PointCloud | None) -> list[str]:
    """The page's head, title line and one card per staircase."""
    parts = [f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{_e(title)}</title>"
             f"<meta name=\"viewport\" content=\"width=device-width,initial-scale=1\"><style>{_CSS}</style></head><body><main>"]
    parts.append(f"<h1>{_e(title)}</h1>")
    parts.append(f'<p class="sub">scan2ifc {__version__} · {len(pairs)} staircase(s)'
                 + (f" · {len(cloud):,} points" if cloud is not None else "") + "</p>")
    cards = []
    for i, (s, m) in enumerate(pairs):
        ref = m if m is not None else s
        n_fl = len(ref.flights) if ref is not None else 0
        risers = sum(f.risers for f in ref.flights) if ref is not None else 0
        st_type = (m.stair_type if m is not None else s.stair_type) if ref is not None else ""
        rise = (tables.total_row(m).height if m is not None else s.total_rise) if ref is not None else math.nan
        cards.append(f'<div class="card">{_e(_stair_name(i, s, m))}<b>{_e(st_type)}</b>{n_fl} flights · {risers} risers · rise {_f(rise)} m</div>')
    if cards:
        parts.append('<div class="cards">' + "".join(cards) + "</div>")
    return parts


def _stair_section(name: str, s: StairParameters | None, m: StairModel | None, plot: _Plot, checks: list[dict],
                   deviation) -> list[str]:
    """One staircase's heading, tables and figures."""
    parts = [f"<h2>{_e(name)}</h2>"]
    if m is not None:
        parts.append(f'<p class="sub">template {_e(m.template)} · {_e(m.stair_type)} · turn {_e(m.turn)} · storeys '
                     + ", ".join(f"{z:.3f}" for z in m.storey_elevations) + " m</p>")
    parts.append("<h3>Parameters per flight</h3>")
    parts.append(_parameter_table(s, m))
    if s is not None:
        parts.append("<h3>Measured</h3>")
        parts.append(_measured_table(s))
    if m is not None:
        parts.append(_agreement_table(m))
    xyz = plot.xyz
    if xyz is not None and s is not None and len(xyz):
        parts += _stair_figures(s, m, plot)
    elif s is not None or m is not None:
        parts.append(_img(figures.model_overlay(np.zeros((0, 3)), m, s), "model", "The fitted model, side and top."))
    if deviation is not None and xyz is not None:
        parts.append(_deviation_section(xyz, s, deviation, plot.origin, min(plot.max_points, 60_000), plot.seed))
    parts.append("<h3>Every step</h3>")
    parts.append(_steps_table(s, m))
    parts.append("<h3>Code checks</h3>")
    parts.append(_checks_table(checks))
    parts.append("<h3>Uncertainty</h3>")
    parts.append(_uncertainty_table(s, m))
    return parts


def _stair_figures(s: StairParameters, m: StairModel | None, plot: _Plot) -> list[str]:
    """The z histogram, the flights and the model over the stair's points (a note when it has none)."""
    xyz, lab, origin, seed = plot.xyz, plot.labels, plot.origin, plot.seed
    mask = figures.points_of_stair(xyz, lab, s)
    if not mask.any() and lab is not None:  # labels missing the stair: fall back to the box
        mask = figures.points_of_stair(xyz, None, s)
    sp = xyz[mask]
    if not len(sp):
        return ['<p class="sub">No stair points inside this staircase\'s box to plot.</p>']
    return [
        _img(figures.z_histogram(sp[:, 2], s), "z histogram",
             "Histogram of the stair points' z coordinates; the landings and floors the extraction found are marked (thesis Figure 10)."),
        _img(figures.flight_parts(sp, s, max_points=min(plot.max_points, 60_000), seed=seed, origin=origin), "flights",
             "The stair split into its flights, part a, b, c … bottom to top (thesis Figure 11)."),
        _img(figures.model_overlay(sp, m, s, max_points=min(plot.max_points, 60_000), seed=seed, origin=origin), "model over points",
             "The fitted model (orange) and the measured steps (green) over the stair points: a developed "
             "elevation along the walking line, and the plan (thesis Figure 15)."),
    ]


def _evaluation_section(evaluation) -> list[str]:
    """The deviation table against a truth, with the mean error and the riser counts."""
    parts = ["<h2>Evaluation against the truth</h2>"]
    body = [[_e(r.quantity), _e(r.stair), _e(r.flight), _f(r.actual), _f(r.extracted),
             _signed(r.deviation, 3), _f(r.abs_deviation)] for r in evaluation.rows]
    parts.append(_table(("Quantity", "Stair", "Part", "Actual (m)", "Extracted (m)", "Deviation (m)", "|Deviation| (m)"), body, left=3))
    notes = [f"Mean error {_f(evaluation.mean_error)} m (thesis Table 12)."]
    bad = evaluation.riser_count_errors
    if evaluation.risers:
        notes.append(f"Riser counts right in {len(evaluation.risers) - len(bad)} of {len(evaluation.risers)} flights"
                     + (": " + ", ".join(f"{s_}/{f_} {e_} found, {a_} actual" for s_, f_, a_, e_ in bad) if bad else "") + ".")
    if evaluation.unmatched_truth:
        notes.append("Not found: " + ", ".join(evaluation.unmatched_truth) + ".")
    parts.append(f'<p class="sub">{_e(" ".join(notes))}</p>')
    return parts
