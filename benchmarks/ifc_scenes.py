"""Scenes made from the real staircases in public IFC models (../shared/data), for virtual scanning.

The models were drawn by other people in other tools (Revit, ArchiCAD), so their stairs are an
independent test of the pipeline: we tessellate each stair with ifcopenshell (world coordinates,
metres), add the slabs and walls around it, label the triangles (flight/stringer 55, railing 77,
slab 33, wall 11) and hand the mesh to the simulator's scanner.

The expected values are those catalogued in ../shared/data/README.md (attributes/Psets where they are
right, otherwise the measured geometry).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@dataclass(frozen=True)
class Expected:
    file: str
    stair: int  # index among the file's IfcStair, in file order
    risers: int  # over the whole stair
    riser_height: float
    going: float
    width: float
    flights: int
    note: str = ""


EXPECTED = (
    Expected("web-ifc-tests/duplex.ifc", 0, 16, 0.19375, 0.25, 0.91, 1, "Revit; width: body 0.91, pset 1.0"),
    Expected("web-ifc-tests/Office_A_20110811.ifc", 0, 24, 0.1778, 0.28, 1.0, 2, "Revit; half-turn with landing"),
    Expected("bimserver-testfiles/Jesse.1.ifc", 1, 10, 0.18, 0.23, 1.15, 1, "Revit, mm"),
    Expected("bimserver-testfiles/AC11-Institute-Var-2-IFC.ifc", 1, 22, 0.136, 0.35, 1.5, 3, "ArchiCAD three-quarter turn"),
)

# parts of the stair itself (landing slabs included) are Stair; railings are Railing
LABEL_OF = {"IfcRailing": 77}


def _shape(settings, element):
    import ifcopenshell.geom

    try:
        sh = ifcopenshell.geom.create_shape(settings, element)
    except Exception:
        return None
    v = np.asarray(sh.geometry.verts, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(sh.geometry.faces, dtype=np.int64).reshape(-1, 3)
    return (v, f) if len(f) else None


class Mesh:
    """Triangles gathered element by element, each with a class label and an instance number."""

    def __init__(self):
        self.verts, self.tris, self.labels, self.inst, self.n = [], [], [], [], 0

    def add(self, v, f, label, instance):
        self.verts.append(v)
        self.tris.append(f + self.n)
        self.labels.append(np.full(len(f), label, np.uint8))
        self.inst.append(np.full(len(f), instance, np.int32))
        self.n += len(v)

    def arrays(self):
        """vertices (m, 3), triangles (t, 3), triangle_label (t,), triangle_instance (t,)."""
        return np.vstack(self.verts), np.vstack(self.tris), np.concatenate(self.labels), np.concatenate(self.inst)


def stairs_and_surroundings(model, settings, stairs, margin: float, what: str):
    """The mesh of the IfcStair ``stairs`` (their parts: instance 1) and of the slabs and walls within
    ``margin`` of them in plan (0.6 m in height), and the stairs' bounding box (2, 3)."""
    mesh, ids = Mesh(), set()
    for stair in stairs:
        parts = [stair] + [o for r in getattr(stair, "IsDecomposedBy", ()) for o in r.RelatedObjects]
        ids |= {p.id() for p in parts}
        for p in parts:
            s = _shape(settings, p)
            if s is not None:
                mesh.add(*s, LABEL_OF.get(p.is_a(), 55), 1)
    if not mesh.verts:
        raise RuntimeError(f"{what} has no geometry")
    sv = np.vstack(mesh.verts)
    lo, hi = sv.min(0), sv.max(0)
    box_lo, box_hi = lo - [margin, margin, 0.6], hi + [margin, margin, 0.6]
    for cls, label in (("IfcSlab", 33), ("IfcWall", 11), ("IfcWallStandardCase", 11)):
        for el in model.by_type(cls):
            if el.id() in ids:
                continue
            if cls == "IfcSlab" and el.PredefinedType == "LANDING":
                label_el, instance = 55, 1
            else:
                label_el, instance = label, 0
            s = _shape(settings, el)
            if s is None:
                continue
            v, f = s
            vmin, vmax = v[f].min(axis=1), v[f].max(axis=1)
            near = np.all(vmax >= box_lo, axis=1) & np.all(vmin <= box_hi, axis=1)
            if near.any():
                mesh.add(v, f[near], label_el, instance)
    return mesh, np.stack([lo, hi])


def stair_scene(exp: Expected, margin: float = 2.0):
    """Triangle mesh of one stair of a model and its surroundings.

    Returns vertices (m, 3), triangles (t, 3), triangle_label (t,), triangle_instance (t,) and the
    stair's bounding box (2, 3).
    """
    import ifcopenshell
    import ifcopenshell.geom

    model = ifcopenshell.open(str(SHARED / exp.file))
    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    stair = model.by_type("IfcStair")[exp.stair]
    mesh, box = stairs_and_surroundings(model, settings, [stair], margin, f"{exp.file}: stair {exp.stair}")
    return (*mesh.arrays(), box)
