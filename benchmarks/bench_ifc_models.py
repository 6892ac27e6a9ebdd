"""Stairs we did not make: virtual TLS scans of the staircases in public IFC models, and a real Kinect frame.

For each stair catalogued in ../shared/data/README.md, the stair's tessellated geometry (and the slabs
around it) is scanned by the simulator's scanner from stations around it; the scan then goes through
the whole pipeline (classifier included) and, separately, through the extraction alone with the
scanner's true labels. Printed per stair: expected vs measured risers, riser height, going, width;
for the pipeline also the template written (AS_MEASURED when no design agreed with the scan) and
the worst fitted-versus-measured disagreement (difference over what is allowed: at most 1 agrees).

Then the stairwells whose stairs are stacked one per storey (STACKS): the stairs of two or more
storeys scanned together, through the pipeline to an IFC read back with ifcopenshell: one IfcStair
per storey pair, each on the storey its model's stair stands on, is the answer.

    python benchmarks/bench_ifc_models.py [--points 800000] [--noise 0.002] [--stacks-only]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifc_scenes  # noqa: E402
from ifc_scenes import EXPECTED, SHARED, stair_scene  # noqa: E402

#: stairwells with one stair per storey: (file, stair indices bottom to top, what they are)
STACKS = (
    ("bimserver-testfiles/AC11-Institute-Var-2-IFC.ifc", (1, 2), "ArchiCAD, three-quarter turns, EG and 1-OG"),
    ("ifc-more/Office_Building_Architectural_IFC_export.ifczip", (7, 3), "Revit, double-return concrete stairs, EG and 1. OG"),
)


def stations_on_stair(v, t, lab, height=1.5, qs=(0.0, 0.5, 1.0)):
    """Where a surveyor sets up: at the foot, half-way up (on the landing if there is one) and at the
    head of the stair, ``height`` above the walking surface there: stations around the model's
    bounding box would stand behind the stairwell's walls."""
    tri = v[t[lab == 55]]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(n, axis=1)
    up = (area > 1e-9) & (n[:, 2] > 0.95 * area)
    c = tri[up].mean(axis=1)
    order = np.argsort(c[:, 2], kind="stable")
    picks = [c[order[int(q * (len(order) - 1))]] for q in qs]
    return np.array([(p[0], p[1], p[2] + height) for p in picks], float)


def scan_stair(exp, n_points, noise, seed):
    from scan2ifc.synth import scan_mesh

    v, t, lab, inst, box = stair_scene(exp)
    stations = stations_on_stair(v, t, lab)
    cloud = scan_mesh(v, t, lab, inst, stations, n_points=n_points, noise=noise, seed=seed)
    lo, hi = box[0] - [2.5, 2.5, 1.0], box[1] + [2.5, 2.5, 3.0]
    keep = np.all((cloud.xyz >= lo) & (cloud.xyz <= hi), axis=1)
    return cloud.select(keep)


def stairwell_scene(file, indices, margin: float = 2.0):
    """Mesh of several IfcStair of one model (stacked in one stairwell) and the slabs and walls around them;
    also each stair's storey elevation (its container's) and bounding box. Labels as :mod:`ifc_scenes`."""
    import ifcopenshell
    import ifcopenshell.geom

    model = ifcopenshell.open(str(SHARED / file))
    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    stairs = [model.by_type("IfcStair")[k] for k in indices]
    mesh, box = ifc_scenes.stairs_and_surroundings(model, settings, stairs, margin, f"{file}: stairs {indices}")
    levels = []
    for stair in stairs:
        storey = [r.RelatingStructure for r in getattr(stair, "ContainedInStructure", ())]
        levels.append(float(storey[0].Elevation) if storey and storey[0].Elevation is not None else float("nan"))
    # the file's storey elevations may be in the file's unit; the geometry is in metres
    scale = 1.0
    try:
        import ifcopenshell.util.unit

        scale = float(ifcopenshell.util.unit.calculate_unit_scale(model))
    except Exception:
        pass
    return (*mesh.arrays(), box, [l * scale for l in levels])


def stacked_rows(n_points, noise, seed, tmp):
    """Each stack through the pipeline to an IFC; the IfcStair read back with their storeys."""
    import ifcopenshell

    from scan2ifc.pipeline import run_pipeline
    from scan2ifc.synth import scan_mesh

    print()
    print("stairwells with one stair per storey: IfcStair written per storey pair")
    print(f"{'model':<44} {'stairs':>6} {'IfcStair':>8}  storeys expected -> written (template, worst)")
    for file, indices, what in STACKS:
        if not (SHARED / file).is_file():
            continue
        t0 = time.perf_counter()
        try:
            v, t, lab, inst, box, levels = stairwell_scene(file, indices)
            stations = np.vstack([stations_on_stair(v, t, lab, qs=np.linspace(0, 1, 3 * len(indices)))])
            cloud = scan_mesh(v, t, lab, inst, stations, n_points=n_points * len(indices), noise=noise, seed=seed)
            keep = np.all((cloud.xyz >= box[0] - [2.5, 2.5, 1.0]) & (cloud.xyz <= box[1] + [2.5, 2.5, 3.0]), axis=1)
            cloud = cloud.select(keep)
            out = Path(tmp) / (Path(file).stem + ".ifc")
            r = run_pipeline(cloud.with_attributes(label=np.zeros(len(cloud), np.uint8)), out)
            f = ifcopenshell.open(str(out))
            written = sorted(float(st.ContainedInStructure[0].RelatingStructure.Elevation) for st in f.by_type("IfcStair"))
            fits = ", ".join(f"{m.template} {_worst(m)}" for m in r.models)
            ok = len(written) == len(indices) and all(abs(a - b) < 0.3 for a, b in zip(sorted(levels), written))
            print(f"{Path(file).name[:44]:<44} {len(indices):>6} {len(written):>8}  "
                  f"{', '.join(f'{z:.2f}' for z in sorted(levels))} -> {', '.join(f'{z:.2f}' for z in written)} "
                  f"{'OK' if ok else 'WRONG'} ({fits}) {time.perf_counter() - t0:.0f} s  [{what}]")
        except Exception as exc:
            print(f"{Path(file).name[:44]:<44} error {type(exc).__name__}: {str(exc)[:100]}")


def _worst(model) -> str:
    from scan2ifc.design.fit import compare_with_measurement

    w = compare_with_measurement(model).worst
    return "n/a" if w is None else f"{w.ratio:.2f}"


def summarise(stairs):
    flights = [f for s in stairs for f in s.flights]
    if not flights:
        return None
    w = np.array([f.risers for f in flights], float)
    return {
        "risers": int(sum(f.risers for f in flights)),
        "flights": len(flights),
        "riser_height": float(np.average([f.riser_height.value for f in flights], weights=w)),
        "going": float(np.average([f.going.value for f in flights], weights=w)),
        "width": float(np.average([f.width.value for f in flights], weights=w)),
    }


def kinect_row():
    from scan2ifc.io import read
    from scan2ifc.pipeline import run_pipeline

    path = SHARED / "stair-perception-kinect2" / "0001_cloud.pcd"
    if not path.is_file():
        return None
    try:
        r = run_pipeline(read(path), None)
        return summarise(r.stairs)
    except Exception as exc:  # report, don't crash the table
        return {"error": f"{type(exc).__name__}: {exc}"}


def main(argv=None) -> int:
    global SHARED
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=float, default=8e5)
    ap.add_argument("--noise", type=float, default=0.002)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--stacks-only", action="store_true", help="only the stairwells with one stair per storey")
    ap.add_argument("--data", type=Path, default=None,
                    help="the shared data folder (default ../shared/data beside the checkout; a git worktree "
                         "elsewhere names it here)")
    args = ap.parse_args(argv)
    if args.data is not None:
        SHARED = ifc_scenes.SHARED = args.data
    if not SHARED.is_dir():
        print(f"{SHARED} is absent: nothing to measure")
        return 0
    from scan2ifc.pipeline import run_pipeline
    from scan2ifc.stairs import extract_stairs

    if args.stacks_only:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            stacked_rows(int(args.points), args.noise, args.seed, tmp)
        return 0
    hdr = (f"{'model':<34} {'mode':<9} {'risers':>11} {'riser mm':>15} {'going mm':>15} {'width mm':>15} {'s':>5}"
           "  template / worst")
    print(hdr)
    print("-" * len(hdr))
    errs = {"pipeline": [], "labels": []}
    for exp in EXPECTED:
        if not (SHARED / exp.file).is_file():
            continue
        cloud = scan_stair(exp, int(args.points), args.noise, args.seed)
        for mode in ("labels", "pipeline"):
            t0 = time.perf_counter()
            fits = ""
            try:
                if mode == "pipeline":
                    r = run_pipeline(cloud.with_attributes(label=np.zeros(len(cloud), np.uint8)), None)
                    got = summarise(r.stairs)
                    fits = ", ".join(f"{m.template} {_worst(m)}" for m in r.models)
                else:
                    got = summarise(extract_stairs(cloud, cloud.attributes["label"]))
            except Exception as exc:
                got = {"error": f"{type(exc).__name__}: {exc}"}
            dt = time.perf_counter() - t0
            name = f"{Path(exp.file).stem}[{exp.stair}]"
            if not got or "error" in got:
                print(f"{name:<34} {mode:<9} {'not found' if not got else got['error'][:80]}")
                continue
            errs[mode].append((got["risers"] == exp.risers, abs(got["riser_height"] - exp.riser_height),
                               abs(got["going"] - exp.going), abs(got["width"] - exp.width)))
            print(
                f"{name:<34} {mode:<9} {got['risers']:>4} / {exp.risers:<4} "
                f"{1000 * got['riser_height']:7.1f}/{1000 * exp.riser_height:<7.1f} "
                f"{1000 * got['going']:7.1f}/{1000 * exp.going:<7.1f} "
                f"{1000 * got['width']:7.0f}/{1000 * exp.width:<7.0f} {dt:5.1f}  {fits}"
            )
    for mode, rows in errs.items():
        if rows:
            a = np.array(rows, float)
            print(f"{mode}: risers exact {a[:, 0].mean():.0%}, MAE riser {1000 * a[:, 1].mean():.1f} mm, "
                  f"going {1000 * a[:, 2].mean():.1f} mm, width {1000 * a[:, 3].mean():.1f} mm over {len(a)} stairs")
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        stacked_rows(int(args.points), args.noise, args.seed, tmp)
    k = kinect_row()
    if k is not None:
        print("Kinect 0001_cloud.pcd (real RGB-D frame; published: 4 risers, 110/110/112/104 mm, goings 280/277/270/283 mm):")
        print("  ", k)
    return 0


if __name__ == "__main__":
    sys.exit(main())
