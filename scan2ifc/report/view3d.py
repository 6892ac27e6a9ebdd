"""The report's 3-D view: the scan (subsampled, coloured by class or by deviation)
and the fitted stairs as a mesh, to orbit and zoom, in the report's one file.

Drawn with plotly's offline HTML: ``plotly.js`` is embedded once, inline, so the
page needs no network; the figure's arrays travel as base64 typed arrays. The
output is deterministic: a fixed subsample seed, a fixed ``div`` id and no time
stamp. Once plotly has drawn the figure, the page sets ``data-drawn="1"`` on the
plot's ``div`` (the headless-browser test waits for it).

The mesh is the model as :mod:`scan2ifc.deviation` measures it (flights'
stepped profiles extruded over their width, landings, and the floor strips the
stair starts from and arrives at), so what is drawn is what the deviations are
measured to.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..constants import Label
from ..deviation import model_prisms
from ..types import StairModel
from .figures import LABEL_COLOURS, _label_name, subsample

#: face colours of the mesh by kind
MESH_COLOURS = {"tread": "#d95f02", "riser": "#e6ab02", "landing": "#7570b3", "floor": "#66a61e", "side": "#999999"}
DIV_ID = "scan2ifc-view3d"
#: classes listed but not drawn at first (click the legend to show them): the ceiling hides the stair from above
HIDDEN_CLASSES = (int(Label.CEILING),)


def _triangulate(poly: np.ndarray) -> list[tuple[int, int, int]]:
    """Ear-clipping triangulation of a simple counter-clockwise polygon (m, 2)."""
    idx = list(range(len(poly)))
    out = []

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    guard = 0
    while len(idx) > 3 and guard < 10 * len(poly) ** 2:
        guard += 1
        for t in range(len(idx)):
            i0, i1, i2 = idx[t - 1], idx[t], idx[(t + 1) % len(idx)]
            a, b, c = poly[i0], poly[i1], poly[i2]
            if cross(a, b, c) <= 1e-14:
                continue  # reflex or flat corner: no ear
            if any(j not in (i0, i1, i2) and cross(a, b, poly[j]) >= 0 and cross(b, c, poly[j]) >= 0
                   and cross(c, a, poly[j]) >= 0 for j in idx):
                continue
            out.append((i0, i1, i2))
            idx.pop(t)
            break
        else:  # degenerate polygon: close it with a fan
            break
    out += [(idx[0], idx[t], idx[t + 1]) for t in range(1, len(idx) - 1)]
    return out


def model_mesh(model: StairModel) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The model as a closed triangle mesh per prism: vertices (v, 3), triangles (t, 3)
    and the kind of the face each triangle lies on (tread, riser, landing, floor, side)."""
    prisms, keys = model_prisms(model)
    verts, tris, kinds = [], [], []
    base = 0
    for p in prisms:
        m = len(p.polygon)
        lo = p.origin + np.c_[p.polygon, np.full(m, p.c0)] @ p.axes
        hi = p.origin + np.c_[p.polygon, np.full(m, p.c1)] @ p.axes
        verts += [lo, hi]
        first = len(tris)
        for j in range(m):  # the side quad of edge j
            k = (j + 1) % m
            kind = keys[p.edge_faces[j]][0]
            tris += [(base + j, base + k, base + m + k), (base + j, base + m + k, base + m + j)]
            kinds += [kind, kind]
        for a, b, c in _triangulate(p.polygon):
            tris += [(base + a, base + c, base + b), (base + m + a, base + m + b, base + m + c)]
            kinds += [keys[p.low_face][0], keys[p.high_face][0]]
        if np.linalg.det(p.axes) < 0:  # a left-handed frame (a flight's: along, up, left) mirrors the winding
            tris[first:] = [(a, c, b) for a, b, c in tris[first:]]
        base += 2 * m
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), []
    return np.vstack(verts), np.asarray(tris, dtype=np.int64), kinds


def view3d_html(
    xyz: np.ndarray | None,
    labels: np.ndarray | None,
    models: Sequence[StairModel],
    *,
    deviations: Sequence | None = None,
    origin=None,
    max_points: int = 100_000,
    seed: int = 0,
    div_id: str = DIV_ID,
    height: int = 640,
) -> str:
    """An HTML fragment (``<div>`` + inline ``<script>``, plotly.js embedded) of the 3-D view.

    Parameters
    ----------
    xyz : (n, 3) float64 the scan in the models' frame; labels : (n,) class codes or None
    models : the fitted stairs (drawn as meshes)
    deviations : per model a :class:`~scan2ifc.deviation.StairDeviation` (its points
        indexed into ``xyz``); adds a "by deviation" colouring
    origin : (3,) subtracted from every coordinate (survey coordinates read in metres)
    max_points : points drawn in each colouring, at most
    """
    import plotly.graph_objects as go
    import plotly.io as pio

    origin = np.zeros(3) if origin is None else np.asarray(origin, dtype=float)
    traces: list = []
    by_class, hidden = [], set()
    if xyz is not None and len(xyz):
        by_class, hidden = _class_traces(go, traces, xyz, labels, origin, max_points, seed)
    devs = [d for d in (deviations or ()) if d is not None and len(d.index)]
    by_dev = _deviation_traces(go, traces, xyz, devs, origin, max_points, seed) if devs and xyz is not None else []
    mesh_ids = _mesh_traces(go, traces, models, origin)
    fig = go.Figure(traces)

    def visible(on):
        return ["legendonly" if i in hidden and i in on else (i in on or i in mesh_ids) for i in range(len(traces))]

    menus = []
    if by_dev:
        menus = [{"type": "buttons", "direction": "right", "x": 0.0, "y": 1.08, "xanchor": "left", "showactive": True,
                  "buttons": [
                      {"label": "by class", "method": "update", "args": [{"visible": visible(set(by_class))}]},
                      {"label": "by deviation", "method": "update", "args": [{"visible": visible(set(by_dev))}]},
                  ]}]
    axes = {f"{a}axis": {"title": {"text": f"{a} − {origin[i]:,.0f} (m)" if origin[i] else f"{a} (m)"}}
            for i, a in enumerate("xyz")}
    fig.update_layout(
        height=height, margin={"l": 0, "r": 0, "t": 30, "b": 0}, updatemenus=menus,
        scene={"aspectmode": "data", **axes}, legend={"itemsizing": "constant"}, template="plotly_white",
        uirevision="keep",
    )
    # the attribute the headless-browser test waits for: set once plotly has drawn
    post = f"document.getElementById('{div_id}').setAttribute('data-drawn', '1');"
    return pio.to_html(fig, include_plotlyjs=True, full_html=False, div_id=div_id, post_script=post,
                       config={"displaylogo": False, "responsive": True})


def _class_traces(go, traces: list, xyz: np.ndarray, labels, origin: np.ndarray, max_points: int,
                  seed: int) -> tuple[list[int], set[int]]:
    """One point trace per class (appended to ``traces``): their indices, and those hidden at first."""
    by_class, hidden = [], set()
    idx = subsample(len(xyz), max_points, seed)
    p = (xyz[idx] - origin).astype(np.float32)
    lab = labels[idx] if labels is not None else np.zeros(len(idx), dtype=np.int64)
    for code in sorted(np.unique(lab).tolist()):
        m = lab == code
        traces.append(go.Scatter3d(
            x=p[m, 0], y=p[m, 1], z=p[m, 2], mode="markers", name=f"{_label_name(int(code))} ({int(code)})",
            marker={"size": 1.5, "color": LABEL_COLOURS.get(int(code), "#444444")}, hoverinfo="name",
            visible="legendonly" if int(code) in HIDDEN_CLASSES else True))
        by_class.append(len(traces) - 1)
        if int(code) in HIDDEN_CLASSES:
            hidden.add(len(traces) - 1)
    return by_class, hidden


def _deviation_traces(go, traces: list, xyz: np.ndarray, devs: Sequence, origin: np.ndarray, max_points: int,
                      seed: int) -> list[int]:
    """The points near a model coloured by their deviation (appended to ``traces``, hidden): its index, if any."""
    di = np.concatenate([d.index for d in devs])
    dv = np.concatenate([d.distance for d in devs]).astype(np.float64)
    near = np.concatenate([d.element >= 0 for d in devs])
    di, dv = di[near], dv[near]
    if not len(di):
        return []
    sel = subsample(len(di), max_points, seed)
    q = (xyz[di[sel]] - origin).astype(np.float32)
    mm = (1000.0 * dv[sel]).astype(np.float32)
    lim = float(max(5.0, np.percentile(np.abs(mm), 95)))  # as the heat map's
    traces.append(go.Scatter3d(
        x=q[:, 0], y=q[:, 1], z=q[:, 2], mode="markers", name="deviation (mm)", visible=False,
        marker={"size": 2, "color": mm, "colorscale": "RdBu", "reversescale": True, "cmin": -lim, "cmax": lim,
                "colorbar": {"title": {"text": "mm"}, "thickness": 14}},
        hovertemplate="%{marker.color:.1f} mm<extra></extra>"))
    return [len(traces) - 1]


def _mesh_traces(go, traces: list, models: Sequence[StairModel], origin: np.ndarray) -> list[int]:
    """One mesh per model (appended to ``traces``): their indices."""
    mesh_ids = []
    for mi, model in enumerate(models):
        v, t, kinds = model_mesh(model)
        if not len(t):
            continue
        v = (v - origin).astype(np.float32)
        traces.append(go.Mesh3d(
            x=v[:, 0], y=v[:, 1], z=v[:, 2], i=t[:, 0], j=t[:, 1], k=t[:, 2],
            facecolor=[MESH_COLOURS.get(k, "#999999") for k in kinds], opacity=0.45, flatshading=True,
            name=f"{model.name or f'stair {mi + 1}'} (model)", showlegend=True, hoverinfo="name"))
        mesh_ids.append(len(traces) - 1)
    return mesh_ids
