"""The report's deviation heat map and its 3-D view (issue 19), the view loaded in a real
headless browser (Debian's chromium) where one is installed."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile

import numpy as np
import pytest
from helpers.models import half_turn_model
from helpers.report import _Collect, _pngs, scene

from scan2ifc.deviation import stair_deviations
from scan2ifc.report import render_report
from scan2ifc.report.view3d import DIV_ID, model_mesh
from scan2ifc.types import PointCloud

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def _browser() -> str | None:
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    return None


def _report(path, n_extra=0, seed=0, **kw):
    stair, model, cloud, labels, _ = scene(seed)
    xyz = cloud.xyz
    if n_extra:  # a big scan: the room around the stair
        rng = np.random.default_rng(seed)
        room = np.c_[rng.uniform(-1, 4, n_extra), rng.uniform(-4.5, 1.2, n_extra), rng.uniform(0, 3.2, n_extra)]
        xyz = np.vstack([xyz, room])
        labels = np.r_[labels, np.full(n_extra, 11, np.uint8)]
    devs = stair_deviations(xyz, labels, [model])
    render_report(path, cloud=PointCloud(xyz), labels=labels, stairs=[stair], models=[model], deviations=devs,
                  title="U stair", **kw)
    return devs


def test_report_has_the_heat_map_the_deviation_table_and_the_3d_view(tmp_path):
    devs = _report(tmp_path / "a.html")
    text = (tmp_path / "a.html").read_text(encoding="utf-8")
    p = _Collect()
    p.feed(text)
    assert p.links == []  # nothing outside the file
    assert len(_pngs(p.imgs)) == 5  # the four figures and the heat map
    assert "Deviation of the model from the scan" in text and "deviation heat map" in text
    # a row per tread, riser and landing that has points, in millimetres
    dev = devs[0]
    for e in dev.elements:
        if e.kind != "side" and e.count:
            assert f"<td class=\"l\">{e.name}</td><td>{e.count:,}</td><td>{1000 * e.rms:.1f}</td>" in text
    # the 3-D view: one plot, plotly.js inline, the buttons between class and deviation colours
    assert text.count(f'id="{DIV_ID}"') == 1 and "Plotly.newPlot" in text
    assert '"by deviation"' in text and '"Mesh3d"' not in text  # traces are written in plotly's lower-case
    assert '"type":"mesh3d"' in text and '"type":"scatter3d"' in text
    # deterministic: the same input gives the same bytes
    _report(tmp_path / "b.html")
    assert (tmp_path / "a.html").read_bytes() == (tmp_path / "b.html").read_bytes()
    # and without the view, no script at all
    render_report(tmp_path / "c.html", models=[half_turn_model()], view3d=False)
    assert "<script" not in (tmp_path / "c.html").read_text(encoding="utf-8")


def test_model_mesh_is_closed_and_outward():
    verts, tris, kinds = model_mesh(half_turn_model())
    assert len(tris) == len(kinds) and set(kinds) <= {"tread", "riser", "landing", "floor", "side"}
    assert {"tread", "riser", "landing", "floor"} <= set(kinds)
    # every edge is used once in each direction: each prism is a closed, consistently oriented surface
    edges = {}
    for a, b, c in tris:
        for e in ((a, b), (b, c), (c, a)):
            edges[e] = edges.get(e, 0) + 1
    assert all(n == 1 for n in edges.values()) and all((b, a) in edges for a, b in edges)
    # positive volume (divergence theorem): the normals point out
    v = verts[tris]
    vol = np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0
    assert vol > 0


@pytest.fixture(scope="module")
def big_report(tmp_path_factory):
    """The report of a 2 M point scan (the issue's size bound)."""
    path = tmp_path_factory.mktemp("view3d") / "big.html"
    _report(path, n_extra=2_000_000)
    return path


def test_report_of_2m_points_stays_under_15_mb(big_report):
    size = big_report.stat().st_size
    assert size < 15 * 1024 * 1024, size


_RECORDER = """<script>
(function () {
  var errs = [];
  function keep(msg) { errs.push(String(msg)); document.documentElement.setAttribute('data-errors', errs.join(' | ')); }
  window.addEventListener('error', function (e) { keep(e.message || 'resource failed: ' + (e.target && (e.target.src || e.target.href))); }, true);
  window.addEventListener('unhandledrejection', function (e) { keep('unhandled rejection: ' + e.reason); });
  var orig = console.error;
  console.error = function () { keep(Array.prototype.join.call(arguments, ' ')); return orig.apply(console, arguments); };
})();
</script>"""


@pytest.mark.skipif(_browser() is None, reason="no headless browser installed (apt-get install chromium) to load the 3-D view in")
def test_3d_view_draws_in_a_headless_browser_with_no_console_error(big_report, tmp_path):
    # the page as written, with a recorder of errors and console.error calls put first in <head>
    text = big_report.read_text(encoding="utf-8")
    page = tmp_path / "page.html"
    page.write_text(text.replace("<head>", "<head>" + _RECORDER, 1), encoding="utf-8")
    profile = tempfile.mkdtemp(dir=tmp_path)
    cmd = [_browser(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={profile}",
           # plotly's 3-D scenes need WebGL: the software rasteriser stands in for the GPU
           "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
           # offline: any network request fails (and would be an error on the page)
           "--host-resolver-rules=MAP * ~NOTFOUND", "--enable-logging=stderr", "--v=0",
           "--virtual-time-budget=20000", "--dump-dom", page.as_uri()]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env={**os.environ, "LANG": "C"})
    dom = run.stdout
    assert run.returncode == 0 and "<html" in dom, run.stderr[-2000:]
    m = re.search(r'<html[^>]*data-errors="([^"]*)"', dom)
    assert m is None, m.group(1) if m else ""
    log = "\n".join(line for line in run.stderr.splitlines() if "CONSOLE" in line)
    assert "Uncaught" not in log and "Failed to load resource" not in log and "net::ERR" not in log, log
    # plotly drew the figure: the page marked it, and the scene has its WebGL canvas
    assert re.search(rf'<div id="{DIV_ID}"[^>]*data-drawn="1"', dom), "the plot was not drawn"
    body = re.sub(r"<script\b.*?</script>", "", dom, flags=re.S)
    assert 'class="gl-container"' in body and "<canvas" in body
    assert "WebGL is not supported" not in body


def test_every_template_gives_a_closed_mesh_and_points_on_its_treads_read_zero():
    from scan2ifc.design.templates import load_templates
    from scan2ifc.deviation import signed_distance

    for name, template in sorted(load_templates().items()):
        model = template.build()
        verts, tris, kinds = model_mesh(model)
        edges = {}
        for a, b, c in tris:
            for e in ((a, b), (b, c), (c, a)):
                edges[e] = edges.get(e, 0) + 1
        assert all(n == 1 for n in edges.values()) and all((b, a) in edges for a, b in edges), name
        v = verts[tris] - verts.mean(axis=0)
        assert np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() > 0, name
        # the centre of every upward tread face of the mesh is on the model: distance 0
        up = [i for i, k in enumerate(kinds) if k == "tread"]
        centres = verts[tris[up]].mean(axis=1)
        normal = np.cross(verts[tris[up, 1]] - verts[tris[up, 0]], verts[tris[up, 2]] - verts[tris[up, 0]])
        top = normal[:, 2] > 0
        d, _, _ = signed_distance(centres[top], model)
        assert np.abs(d).max() < 1e-9, name
