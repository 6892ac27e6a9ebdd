"""An independent viewer engine opens our IFC: web-ifc (IFC.js / That Open) under node.

Skipped unless node and the npm package are installed here::

    cd tests/webifc && npm install --no-save web-ifc

(``node_modules`` is git-ignored.)
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
NODE = shutil.which("node")

pytestmark = pytest.mark.skipif(
    NODE is None or not (HERE / "node_modules" / "web-ifc").is_dir(),
    reason="node or web-ifc absent (cd tests/webifc && npm install --no-save web-ifc)",
)


def test_webifc_opens_every_template_with_geometry(tmp_path):
    import ifcopenshell
    import ifcopenshell.geom

    from scan2ifc.design.templates import load_templates
    from scan2ifc.ifc import write_ifc

    templates = load_templates()
    models = [
        t.build(origin=(12.0 * i, 3.0, 1.5), direction=(math.cos(0.4 * i), math.sin(0.4 * i)),
                handrail_height=0.9, name=name)
        for i, (name, t) in enumerate(sorted(templates.items()))
    ]
    path = tmp_path / "all.ifc"
    write_ifc(models, path, guid_seed="webifc")
    run = subprocess.run([NODE, str(HERE / "check_ifc.mjs"), str(path)], capture_output=True, text=True,
                         timeout=120, check=False)
    assert run.returncode == 0, run.stderr
    seen = {int(k): v for k, v in json.loads(run.stdout).items()}

    f = ifcopenshell.open(str(path))
    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    elements = f.by_type("IfcStairFlight") + f.by_type("IfcSlab") + f.by_type("IfcRailing")
    assert len(elements) > 3 * len(models)
    for e in elements:
        assert e.id() in seen, f"web-ifc has no geometry for {e}"
        got = seen[e.id()]
        assert got["type"].lower() == e.is_a().lower() and got["triangles"] > 0
        # web-ifc is y-up: (x, y, z)_web = (x, z, -y)_ifc
        lo = np.array([got["min"][0], -got["max"][2], got["min"][1]])
        hi = np.array([got["max"][0], -got["min"][2], got["max"][1]])
        sh = ifcopenshell.geom.create_shape(settings, e)
        v = np.asarray(sh.geometry.verts).reshape(-1, 3)
        assert lo == pytest.approx(v.min(axis=0), abs=2e-3), e.Name
        assert hi == pytest.approx(v.max(axis=0), abs=2e-3), e.Name
