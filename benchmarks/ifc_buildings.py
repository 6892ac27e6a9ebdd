"""Whole public IFC buildings as a scene source: every element kept, surveyor's stations, expected stairs.

Every model with stairs in ../shared/data (see its README) is tessellated whole with
ifcopenshell (world coordinates of the file, metres; walls, slabs, roofs, coverings,
furniture, columns, doors, windows, stairs, railings, ...), each triangle labelled from
its element's class (:data:`LABELS`; a stair's parts are Stair, with the stair's instance
id; railings Railing). Stations stand where a surveyor would set up a tripod: 1.5 m over
a floor or landing, with headroom, at least 0.35 m from anything around (never inside a
wall): near the foot and the top of each stair, on its landings, and in a few rooms
chosen far apart. The expected stairs are the model's own, measured from its geometry
by :func:`scan2ifc.ifc.read.read_ifc_stairs` (risers, riser height, going, width, flights).

The tessellation is cached in ``$SCAN2IFC_IFC_CACHE`` (default ``scan2ifc-ifc-cache`` in the system's
temporary folder, :func:`tempfile.gettempdir`).
This module stays in ``benchmarks/``: ifcopenshell is imported only inside
``scan2ifc/ifc/`` in the package.

    python benchmarks/ifc_buildings.py            # list the models, their stairs and stations
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _truth import Case, TruthFlight, TruthStair, treads_seen  # noqa: E402

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"

#: the models with stairs (IfcOpenHouse's two-riser entrance step and the FZK-Haus spiral are left out:
#: a smoke test and a negative case, see the README)
MODELS = (
    "web-ifc-tests/duplex.ifc",
    "web-ifc-tests/Office_A_20110811.ifc",
    "bimserver-testfiles/Jesse.1.ifc",
    "bimserver-testfiles/AC11-Institute-Var-2-IFC.ifc",
    "bimserver-testfiles/AC90R1-Jasmin-Sun-105-2x3.ifc",
    "bimserver-testfiles/AC90R1-niedriha-V2-2x3.ifc",
    "bimserver-testfiles/export1.ifc",
    "ifc-more/Office_Building_Architectural_IFC_export.ifczip",
    "ifc-more/revit2012_janesville_restaurant.ifczip",
    "ifc-more/TestModel_IFC4Add2.ifc",
    "ifc-more/acad2010_objects.ifc",
    "ifc-more/AC-Grundriss_KG.ifc",
    "ifc-more/20160414office_model_CV2_fordesign.ifc",
    "ifc-more/House_Renga.ifc",
    "ifc-more/04_Revit2016_CHS_VillaSavoye.ifc",
    "ifc-more/structural_basic_sample_project.ifc",
    "ifc-more/Linked_02_BlenderBIM2019.ifc",
)

WALL, CEILING, FLOOR, FURNITURE, STAIR, COLUMN, RAILING = 11, 22, 33, 44, 55, 66, 77

#: IFC class -> label (the first match along the class's inheritance wins; unlisted products are furniture-like
#: clutter)
LABELS = (
    ("IfcStair", STAIR), ("IfcStairFlight", STAIR), ("IfcRailing", RAILING), ("IfcRamp", FLOOR),
    ("IfcRampFlight", FLOOR), ("IfcWall", WALL), ("IfcCurtainWall", WALL), ("IfcPlate", WALL),
    ("IfcWindow", WALL), ("IfcDoor", WALL), ("IfcColumn", COLUMN), ("IfcBeam", CEILING),
    ("IfcRoof", CEILING), ("IfcSlab", FLOOR), ("IfcCovering", CEILING), ("IfcMember", WALL),
    ("IfcFurnishingElement", FURNITURE), ("IfcFurniture", FURNITURE),
)
SKIP = ("IfcSpace", "IfcOpeningElement", "IfcSite", "IfcAnnotation", "IfcVirtualElement", "IfcGrid")


@dataclass(frozen=True, eq=False)
class Building:
    """A tessellated model: triangles in the file's world coordinates (metres) and their labels."""

    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    label: np.ndarray
    instance: np.ndarray
    stairs: tuple  # StairParameters per stair instance (1-based ids index this with id - 1)
    space_floors: np.ndarray = None  # (k, 3) points on the bottoms of the IfcSpace volumes (not scanned)


def _label(el) -> int:
    for cls, lab in LABELS:
        if el.is_a(cls):
            if cls == "IfcSlab" and getattr(el, "PredefinedType", None) == "ROOF":
                return CEILING
            if cls == "IfcCovering" and getattr(el, "PredefinedType", None) in ("FLOORING",):
                return FLOOR
            return lab
    return FURNITURE


def _stair_members(f) -> dict:
    """element id -> (stair instance id, label) for every part of every stair, in the order of
    :func:`scan2ifc.ifc.read.read_ifc_stairs` (IfcStair first, then lone flights)."""
    import ifcopenshell.util.element as ue

    stairs = list(f.by_type("IfcStair"))
    lone = [fl for fl in f.by_type("IfcStairFlight")
            if not (ue.get_aggregate(fl) is not None and ue.get_aggregate(fl).is_a("IfcStair"))]
    out = {}
    for k, top in enumerate(stairs + lone, start=1):
        todo = [top]
        while todo:
            el = todo.pop()
            lab = RAILING if el.is_a("IfcRailing") else STAIR
            out[el.id()] = (k, lab)
            for rel in getattr(el, "IsDecomposedBy", ()) or ():
                todo.extend(rel.RelatedObjects)
    return out


def tessellate(path: Path, threads: int = 2) -> Building:
    """Every element of a model as one labelled mesh (cached)."""
    cache = Path(os.environ.get("SCAN2IFC_IFC_CACHE") or Path(tempfile.gettempdir()) / "scan2ifc-ifc-cache")
    key = cache / f"{path.name}-{int(path.stat().st_mtime)}-{path.stat().st_size}.npz"
    from scan2ifc.ifc.read import read_ifc_stairs

    records = read_ifc_stairs(path, world=False, railings=False)
    stairs = tuple(r.parameters for r in records)
    import ifcopenshell
    import ifcopenshell.geom

    f = ifcopenshell.open(str(path))
    spaces = _space_floors(f, cache / f"{key.stem}-spaces.npy")
    if key.is_file():
        z = np.load(key)
        return Building(path.name, z["v"], z["t"], z["l"], z["i"], stairs, spaces)
    members = _stair_members(f)
    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    it = ifcopenshell.geom.iterator(settings, f, max(1, threads))
    vs, ts, ls, ins = [], [], [], []
    n = 0
    if it.initialize():
        while True:
            sh = it.get()
            el = f.by_id(sh.id)
            if not any(el.is_a(c) for c in SKIP):
                v = np.asarray(sh.geometry.verts, np.float64).reshape(-1, 3)
                t = np.asarray(sh.geometry.faces, np.int64).reshape(-1, 3)
                if len(t):
                    inst, lab = members.get(el.id(), (0, None))
                    if lab is None:
                        lab = _label(el)
                    if el.is_a("IfcSlab") and getattr(el, "PredefinedType", None) == "LANDING" and inst == 0:
                        lab = STAIR
                    vs.append(v)
                    ts.append(t + n)
                    ls.append(np.full(len(t), lab, np.uint8))
                    ins.append(np.full(len(t), inst, np.int32))
                    n += len(v)
            if not it.next():
                break
    b = Building(path.name, np.vstack(vs), np.vstack(ts), np.concatenate(ls), np.concatenate(ins), stairs, spaces)
    cache.mkdir(parents=True, exist_ok=True)
    tmp = key.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, v=b.vertices, t=b.triangles, l=b.label, i=b.instance)
    os.replace(tmp, key)
    return b


def _space_floors(f, cache: Path, spacing: float = 0.5) -> np.ndarray:
    """Points on a ``spacing`` grid over the bottom faces of every IfcSpace (cached)."""
    if cache.is_file():
        return np.load(cache)
    import ifcopenshell.geom

    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    out = []
    for sp in f.by_type("IfcSpace"):
        try:
            sh = ifcopenshell.geom.create_shape(settings, sp)
        except Exception:
            continue
        v = np.asarray(sh.geometry.verts, np.float64).reshape(-1, 3)
        t = np.asarray(sh.geometry.faces, np.int64).reshape(-1, 3)
        if not len(t):
            continue
        z0 = v[:, 2].min()
        lo, hi = v[:, :2].min(0), v[:, :2].max(0)
        tri = v[t]
        bottom = tri[np.all(np.abs(tri[:, :, 2] - z0) < 1e-3, axis=1)]
        gx, gy = np.meshgrid(np.arange(lo[0] + spacing / 2, hi[0], spacing), np.arange(lo[1] + spacing / 2, hi[1], spacing))
        P = np.column_stack([gx.ravel(), gy.ravel()])
        inside = np.zeros(len(P), bool)
        for a, b, c in bottom[:, :, :2]:
            d = (b[1] - c[1]) * (a[0] - c[0]) + (c[0] - b[0]) * (a[1] - c[1])
            if abs(d) < 1e-12:
                continue
            l1 = ((b[1] - c[1]) * (P[:, 0] - c[0]) + (c[0] - b[0]) * (P[:, 1] - c[1])) / d
            l2 = ((c[1] - a[1]) * (P[:, 0] - c[0]) + (a[0] - c[0]) * (P[:, 1] - c[1])) / d
            inside |= (l1 >= 0) & (l2 >= 0) & (l1 + l2 <= 1)
        out.append(np.column_stack([P[inside], np.full(int(inside.sum()), z0 + 0.005)]))
    pts = np.vstack(out) if out else np.zeros((0, 3))
    cache.parent.mkdir(parents=True, exist_ok=True)
    np.save(cache, pts)
    return pts


class _Rays:
    def __init__(self, vertices, triangles, origin):
        import open3d as o3d

        self.o3d = o3d
        self.origin = origin
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(o3d.core.Tensor((vertices - origin).astype(np.float32)),
                                 o3d.core.Tensor(triangles.astype(np.uint32)))

    def t(self, p, d):
        """Hit distance (n,) of rays from world points p (n, 3) along unit d (n, 3)."""
        rays = np.hstack([(p - self.origin), d]).astype(np.float32)
        return self.scene.cast_rays(self.o3d.core.Tensor(rays))["t_hit"].numpy()


def free_stations(b: Building, points: np.ndarray, rays: _Rays, *, height: float = 1.5,
                  clearance: float = 0.35, headroom: float = 0.6, floor_modelled: bool = True) -> np.ndarray:
    """The floor ``points`` (n, 3) over which a tripod stands free: instrument ``height`` up,
    nothing between it and that floor (which need not be modelled when ``floor_modelled`` is
    False: a space's bottom), ``headroom`` above, ``clearance`` all round.
    Returns the instrument positions (k, 3)."""
    if not len(points):
        return np.zeros((0, 3))
    st = points + [0.0, 0.0, height]
    n = len(st)
    down = rays.t(st, np.tile([0.0, 0.0, -1.0], (n, 1)))
    up = rays.t(st, np.tile([0.0, 0.0, 1.0], (n, 1)))
    ok = ((np.abs(down - height) < 0.03) if floor_modelled else (down > height - 0.03)) & (up > headroom)
    for a in np.linspace(0, 2 * math.pi, 8, endpoint=False):
        d = np.tile([math.cos(a), math.sin(a), 0.0], (n, 1))
        ok &= rays.t(st, d) > clearance
    return st[ok]


def _floor_samples(b: Building, rng, count: int = 6000) -> np.ndarray:
    tri = b.vertices[b.triangles]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(nrm, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        nz = nrm[:, 2] / (2 * area)
    use = (b.label == FLOOR) & (nz > 0.95) & (area > 1e-4)
    if not use.any():
        return np.zeros((0, 3))
    idx = np.flatnonzero(use)
    pick = rng.choice(idx, size=count, p=area[idx] / area[idx].sum())
    u, v = rng.random(count), rng.random(count)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tri[pick]
    return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0]) + [0, 0, 0.005]


def stations(b: Building, rays: _Rays, seed: int = 0, rooms: int = 3) -> np.ndarray:
    """Surveyor's stations: at each stair's foot and top, on its landings, and in ``rooms``
    rooms far apart, every one free-standing (:func:`free_stations`)."""
    rng = np.random.default_rng([int(seed), 0x1FC])
    free = free_stations(b, _floor_samples(b, rng), rays)
    if b.space_floors is not None and len(b.space_floors):
        sp = b.space_floors
        if len(sp) > 6000:
            sp = sp[rng.choice(len(sp), 6000, replace=False)]
        free = np.vstack([free, free_stations(b, sp, rays, floor_modelled=False)])
    out = []
    for k, s in enumerate(b.stairs, start=1):
        mask = b.instance == k
        if not mask.any() or not s.flights:
            continue
        sv = b.vertices[np.unique(b.triangles[mask])]
        lo, hi = sv.min(0), sv.max(0)
        for z_floor in (s.flights[0].start[2], s.flights[-1].end[2]):
            if not len(free):
                break
            fz = free[:, 2] - 1.5
            dx = np.maximum(0.0, np.maximum(lo[0] - free[:, 0], free[:, 0] - hi[0]))
            dy = np.maximum(0.0, np.maximum(lo[1] - free[:, 1], free[:, 1] - hi[1]))
            near = (np.abs(fz - z_floor) < 0.25) & (np.hypot(dx, dy) < 3.0)
            if near.any():
                out.append(free[rng.choice(np.flatnonzero(near))])
        for lnd in s.landings:
            c = np.mean(np.asarray(lnd.outline, float), axis=0)
            p = free_stations(b, np.array([[c[0], c[1], lnd.elevation.value + 0.005]]), rays, clearance=0.25)
            if len(p):
                out.append(p[0])
    if not out:
        # nothing to stand on near the stairs (a model of the stair alone): around each one
        from scan2ifc.synth import stations_around

        for k, _s in enumerate(b.stairs, start=1):
            mask = b.instance == k
            if mask.any():
                out += list(stations_around(b.vertices[np.unique(b.triangles[mask])], count=3))
        return np.asarray(out, float).reshape(-1, 3)
    if len(free) and rooms > 0:
        chosen = list(out) or [free[rng.integers(len(free))]]
        for _ in range(rooms):
            d = np.min(np.linalg.norm(free[:, None] - np.asarray(chosen)[None], axis=2), axis=1)
            chosen.append(free[int(np.argmax(d))])
            out.append(chosen[-1])
    return np.asarray(out, float).reshape(-1, 3)


def truth_stairs(b: Building) -> list[TruthStair]:
    out = []
    for k, s in enumerate(b.stairs):
        fl = []
        for f in s.flights:
            w = f.width.value if f.width.value > 0.05 else float("nan")  # the reader found no width
            fl.append(TruthFlight(k, f.risers, f.riser_height.value, f.going.value, w, np.asarray(f.start, float),
                                  np.asarray(f.end, float), np.asarray(f.direction, float),
                                  tuple(f.riser_heights), tuple(f.goings)))
        out.append(TruthStair(fl, len(s.landings), s.name))
    return out


def scan_building(b: Building, seed: int = 0, n_points: int = 600_000, noise: float = 0.003, mode: str = "tls"):
    """A virtual scan of a whole building: (cloud, stations).

    ``mode="tls"``: every station of :func:`stations`. ``mode="rough"``: a rough survey
    (:mod:`scan2ifc.synth.rough`): one station per stair drawn from those near the stairs,
    two people on each stair (one walking), one data gap across a flight, 5-10 % strays
    and the rough scanner's mixed pixels.
    """
    from types import SimpleNamespace

    from scan2ifc.synth import scan_mesh
    from scan2ifc.synth.rough import flight_gap, people

    origin = np.round((b.vertices.min(0) + b.vertices.max(0)) / 2, 0)
    rays = _Rays(b.vertices, b.triangles, origin)
    kw = {}
    if mode == "rough":
        rng = np.random.default_rng([int(seed), 0x1FC, 0x2006])
        near = stations(b, rays, seed, rooms=0)
        shown = [s for k, s in enumerate(b.stairs, start=1) if np.any(b.instance == k) and s.flights]
        n = max(1, min(len(near), len(shown)))
        st = near[np.sort(rng.choice(len(near), n, replace=False))] if len(near) else stations(b, rays, seed)
        movers, gaps = [], []
        for s in shown:
            movers += people(SimpleNamespace(stairs=(s,)), st, 2, 1, rng)[0]
        if shown:
            box, _ = flight_gap(SimpleNamespace(stairs=(shown[int(rng.integers(len(shown)))],)), rng)
            gaps = [box] if box is not None else []
        kw = {"movers": movers, "gaps": gaps, "outliers": float(rng.uniform(0.05, 0.10))}
    else:
        st = stations(b, rays, seed)
    cloud = scan_mesh(b.vertices, b.triangles, b.label, b.instance, st, mode=mode, n_points=n_points, noise=noise,
                      origin=origin, seed=seed, source=f"ifc:{b.name}", **kw)
    return cloud, st


def view_labels(cloud, stations, b: Building):
    """The building scan with horizontal slab, roof and covering faces labelled Floor or Ceiling by how
    the scanner saw them: :func:`tessellate` labels a slab Floor on both sides, though the scan sees its
    underside as the ceiling of the room below (a truth-label error of 6-31 % of the points, found by
    ``bench_loso``)."""
    from scan2ifc.synth.truth import floor_or_ceiling_by_view
    from scan2ifc.types import PointCloud

    a = cloud.attributes
    lab = floor_or_ceiling_by_view(a["label"], cloud.xyz, stations, a["scan_index"], a["triangle"], b.vertices,
                                   b.triangles)
    return PointCloud(cloud.xyz, {**a, "label": lab}, cloud.offset, cloud.source)


def building_cases(count: int = 1, n_points: int = 600_000, models=MODELS, mode: str = "tls"):
    """:class:`Case` per model (``min(count, 2)`` scans each, different stations), skipping absent files;
    ``mode`` as :func:`scan_building`."""
    for rel in models:
        path = SHARED / rel
        if not path.is_file():
            continue
        b = tessellate(path)
        if not np.any(b.instance > 0):
            print(f"{rel}: no stair geometry (the model's stairs do not tessellate): skipped", flush=True)
            continue
        for j in range(max(1, min(count, 2))):
            cloud, st = scan_building(b, seed=j, n_points=n_points, mode=mode)
            cloud = view_labels(cloud, st, b)
            labels = cloud.attributes["label"]
            stairs = truth_stairs(b)
            for s in stairs:
                for f in s.flights:
                    f.seen = treads_seen(f, cloud.xyz, labels)
            tag = "ifc" if mode == "tls" else f"ifc-{mode}"
            yield Case(f"{tag}-{Path(rel).stem[:24]}-{j}", cloud, stairs, labels, True, {"stations": len(st)})


def main() -> int:
    import time

    for rel in MODELS:
        path = SHARED / rel
        if not path.is_file():
            print(f"{rel}: absent")
            continue
        t0 = time.perf_counter()
        b = tessellate(path)
        origin = np.round((b.vertices.min(0) + b.vertices.max(0)) / 2, 0)
        st = stations(b, _Rays(b.vertices, b.triangles, origin))
        labs, cnt = np.unique(b.label, return_counts=True)
        print(f"{rel}: {len(b.triangles)} triangles {dict(zip(labs.tolist(), cnt.tolist()))}, "
              f"{len(b.stairs)} stairs, {len(st)} stations, {time.perf_counter() - t0:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
