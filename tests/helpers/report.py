"""Test helpers shared by several test modules (moved from tests/test_report.py)."""

from __future__ import annotations

import base64
import io
from html.parser import HTMLParser

import numpy as np

from helpers.stairs import three_flight_stair
from scan2ifc.report import figures
from scan2ifc.types import PointCloud


def sample_stair_points(stair, per_face=300, seed=0):
    """Points on every tread, riser and landing of ``stair`` with a known part:
    returns (xyz, part) where part is the flight index or -2 for a landing."""
    rng = np.random.default_rng(seed)
    pts, part = [], []
    for k, f in enumerate(stair.flights):
        treads, risers = figures.flight_outline(f.start, f.direction, f.riser_heights, f.goings, f.width.value)
        for poly in treads + risers:
            a, b, _, d = poly
            u, v = rng.uniform(0.05, 0.95, (per_face, 1)), rng.uniform(0.05, 0.95, (per_face, 1))
            pts.append(a + (b - a) * u + (d - a) * v)
            part.append(np.full(per_face, k))
    for lnd in stair.landings:
        o = np.asarray(lnd.outline)
        lo, hi = o.min(axis=0), o.max(axis=0)
        q = np.c_[rng.uniform(lo[0] + 0.05, hi[0] - 0.05, 4 * per_face), rng.uniform(lo[1] + 0.05, hi[1] - 0.05, 4 * per_face),
                  np.full(4 * per_face, lnd.elevation.value)]
        pts.append(q)
        part.append(np.full(len(q), -2))
    return np.vstack(pts), np.concatenate(part)


def scene(seed=0):
    stair, model = three_flight_stair(seed)
    st, part = sample_stair_points(stair, seed=seed)
    rng = np.random.default_rng(seed)
    wall = np.c_[rng.uniform(-1, 4, 6000), np.full(6000, 1.2), rng.uniform(0, 3, 6000)]
    floor = np.c_[rng.uniform(-1, 4, 6000), rng.uniform(-4.5, 1, 6000), np.zeros(6000)]
    xyz = np.vstack([st, wall, floor])
    labels = np.r_[np.full(len(st), 55), np.full(6000, 11), np.full(6000, 33)].astype(np.uint8)
    return stair, model, PointCloud(xyz), labels, part


class _Collect(HTMLParser):
    def __init__(self):
        super().__init__()
        self.imgs, self.links, self.tables = [], [], 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.imgs.append(a.get("src", ""))
        # an inline script (the 3-D view's embedded plotly.js) loads nothing; one with a src would
        if tag in ("link", "a", "iframe") or (tag == "script" and "src" in a) \
                or (tag == "img" and not a.get("src", "").startswith("data:")):
            self.links.append((tag, a))
        if tag == "table":
            self.tables += 1


def _pngs(srcs):
    from PIL import Image

    out = []
    for src in srcs:
        assert src.startswith("data:image/png;base64,")
        im = Image.open(io.BytesIO(base64.b64decode(src.split(",", 1)[1])))
        im.load()
        out.append(im.size)
    return out
