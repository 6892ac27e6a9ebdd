#!/usr/bin/env python
"""Leave-one-source-out validation of the point classifier: does it hold on scenes it was not trained on?

    python benchmarks/bench_loso.py                        # the five sources, ~11 min on a shared 2-core machine
    python benchmarks/bench_loso.py --scenes 6 --points 150000 --ifc-models 0 --trees 12 --rows 500000   # larger
    python benchmarks/bench_loso.py --unclassified         # also learn code 0 (no surface) as a class
    python benchmarks/bench_loso.py --variety              # our generator's scenes with wider variety
    python benchmarks/bench_loso.py --shipped              # also score the shipped model on every source

Sources (each a few scenes, subsampled so the whole run stays small):

* ``synth``: our generator, clean TLS survey (every stair type in turn, furniture, columns);
* ``rough``: rough TLS surveys of it (:mod:`scan2ifc.synth.rough`: 1-2 stations near the stair,
  people, a data gap, 5-10 % stray returns, mixed pixels at depth edges);
* ``mobile``: mobile-scanner walks through it;
* ``rgbd``: single depth frames (half the scene's own camera, half at a flight's foot looking up it);
* ``ifc``: virtual TLS scans of the public IFC buildings of ../shared/data, labelled from their
  IFC classes (:mod:`ifc_buildings`; ``SCAN2IFC_IFC_CACHE`` speeds the tessellation up), horizontal
  faces of slabs, roofs and coverings Floor or Ceiling by whether the scanner looked down or up at
  them (ifc_buildings labels a slab Floor on both sides; ``--ifc-slab-labels`` keeps that).

For each source a forest is trained on all the others and scored on it, per original point,
with the shipped model's features and smoothing: per-class precision / recall / F1, the
confusion matrix, and what the points of no class (code 0: stray returns, people; the
simulator gives a mixed pixel the class of the surface it lands nearer to) were called. The
headline is the worst source, not the mean. Seeds are fixed (scenes 60000+, none the training
script or the other benchmarks use), so a rerun gives the same figures.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
ap.add_argument("--scenes", type=int, default=3, help="scenes per simulated source")
ap.add_argument("--points", type=int, default=60_000, help="points per simulated scene")
ap.add_argument("--ifc-points", type=int, default=120_000, help="points per IFC building scan")
ap.add_argument("--ifc-models", type=int, default=6, help="only the first this many IFC models (0: all)")
ap.add_argument("--sources", default="synth,rough,mobile,rgbd,ifc")
ap.add_argument("--ifc-slab-labels", action="store_true",
                help="keep ifc_buildings' labels (a slab Floor on both sides) instead of Floor / Ceiling by view")
ap.add_argument("--trees", type=int, default=8)
ap.add_argument("--max-depth", type=int, default=20)
ap.add_argument("--rows", type=int, default=150_000, help="training representatives per fold (random subsample)")
ap.add_argument("--unclassified", action="store_true", help="train code 0 (no surface) as a class")
ap.add_argument("--variety", action="store_true", help="simulated scenes with the scene builder's wider stair variety")
ap.add_argument("--props", type=int, default=0,
                help="add this many scenes of our generator with the wider props (columns, furniture, wall "
                     "features, railings; TLS and rough) to every fold's training, never held out, so the "
                     "test sets stay those of a run without it")
ap.add_argument("--shipped", action="store_true", help="also score the shipped model on every source")
ap.add_argument("--props-off", action="store_true",
                help="the --props scenes without the props (the same buildings and scans): a control for the "
                     "extra training data")
ap.add_argument("--jobs", type=int, default=2)
ap.add_argument("--quiet", action="store_true", help="only the summary table, not every fold's report")
args = ap.parse_args()

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from scan2ifc.classify import evaluate, format_report, load_default_model, prepare_scene, train_model  # noqa: E402
from scan2ifc.classify.train import no_surface_report, scene_predictions  # noqa: E402
from scan2ifc.synth import simulate  # noqa: E402

STAIR_TYPES = ("straight", "two_straight", "quarter_turn", "half_turn", "two_quarter_turn", "three_quarter_turn")
SEED0 = 60_000
#: the shipped model's feature settings (scripts/train_default_model.py) and smoothing
FEATURES = {"radii": (0.1, 0.25, 0.5, 1.0), "orient": "open", "coarse_radius": 1.0}
SMOOTH = 0.05
#: every simulated source draws its own buildings (seeds SEED0 + 1000 * index + scene)
SOURCE_INDEX = {"synth": 0, "rough": 1, "mobile": 2, "rgbd": 3, "props": 4}
CLASS_ORDER = ("wall", "ceiling", "floor", "furniture", "stair", "column", "railing")


def _spec(source: str, i: int) -> dict:
    """simulate() settings of scene ``i`` of a simulated source."""
    rng = np.random.default_rng([SEED0 + i, 0x1050, SOURCE_INDEX[source]])
    spec = {"stair_type": STAIR_TYPES[i % len(STAIR_TYPES)], "seed": SEED0 + 1000 * SOURCE_INDEX[source] + i,
            "n_points": args.points, "furniture": int(rng.integers(0, 7)), "noise": float(rng.uniform(0.001, 0.006))}
    if args.variety:
        spec["variety"] = True
    if source == "synth":
        spec["mode"] = "tls"
    elif source == "rough":
        spec["mode"] = "rough"
    elif source == "mobile":
        spec.update(mode="mobile", noise=float(rng.uniform(0.003, 0.01)))
    elif source == "props":
        spec.update(props=not args.props_off, mode="rough" if i % 3 == 2 else "tls")
    elif source == "rgbd":
        spec.update(mode="rgbd", n_points=min(args.points, 120_000))
        if i % 2:
            spec["camera"] = "foot"
    return spec


def simulated_source(source: str, count: int | None = None) -> list:
    out = []
    for i in range(args.scenes if count is None else count):
        spec = _spec(source, i)
        scan = simulate(**spec)
        out.append(prepare_scene(scan.cloud, feature_config=FEATURES, name=f"{source}-{spec['stair_type']}-{spec['seed']}"))
    return out


def ifc_source() -> list:
    import ifc_buildings as ib

    out = []
    models = ib.MODELS[: args.ifc_models] if args.ifc_models else ib.MODELS
    for rel in models:
        path = ib.SHARED / rel
        if not path.is_file():
            continue
        b = ib.tessellate(path)
        cloud, st = ib.scan_building(b, seed=0, n_points=args.ifc_points)
        if not args.ifc_slab_labels:
            cloud = ib.view_labels(cloud, st, b)
        out.append(prepare_scene(cloud, feature_config=FEATURES, name=f"ifc-{Path(rel).stem[:24]}"))
    return out


def score(model, scenes: list) -> tuple[dict, dict]:
    """Per-point metrics of ``model`` on ``scenes`` (truth 0 left out) and what truth-0 points were called."""
    yt, yp = [], []
    for s in scenes:
        t, p = scene_predictions(model, s, SMOOTH)
        yt.append(t)
        yp.append(p)
    t, p = np.concatenate(yt), np.concatenate(yp)
    ok = t > 0
    # (a surface point called 0 counts as a miss: class 0 stays a column of the confusion matrix)
    return evaluate(t[ok], p[ok], model.classes_), no_surface_report(t, p)


def _row(name: str, m: dict, z: dict) -> str:
    f1 = [m["per_class"].get(c, {}).get("f1", float("nan")) if m["per_class"].get(c, {}).get("support") else float("nan")
          for c in CLASS_ORDER]
    share = z["stair_or_railing"] / z["n_points"] if z["n_points"] else float("nan")
    zero = z["unclassified"] / z["n_points"] if z["n_points"] else float("nan")
    return (f"{name:<10}{m['n_points']:>10d}{m['accuracy']:>8.4f}{m['stair_instance']['f1']:>8.4f}"
            + "".join(f"{v:>8.3f}" for v in f1) + f"{z['n_points']:>9d}{share:>8.3f}{zero:>8.3f}")


def summary(title: str, results: dict) -> None:
    print(f"\n== {title} ==")
    print(f"{'source':<10}{'points':>10}{'acc':>8}{'st+rl':>8}" + "".join(f"{c[:7]:>8}" for c in CLASS_ORDER)
          + f"{'no-surf':>9}{'->s/r':>8}{'->0':>8}")
    for name, (m, z) in results.items():
        print(_row(name, m, z))
    worst = min(results, key=lambda k: results[k][0]["accuracy"])
    m = results[worst][0]
    f1s = {c: v["f1"] for c, v in m["per_class"].items() if v["support"]}
    lo = {c: min((r[0]["per_class"][c]["f1"] for r in results.values()
                  if c in r[0]["per_class"] and r[0]["per_class"][c]["support"]), default=float("nan"))
          for c in CLASS_ORDER}
    print(f"headline (worst source by accuracy): {worst}: accuracy {m['accuracy']:.4f}, stair+railing F1 "
          f"{m['stair_instance']['f1']:.4f}, lowest class F1 {min(f1s.values()):.3f} ({min(f1s, key=f1s.get)})")
    sr = min(r[0]["stair_instance"]["f1"] for r in results.values())
    print(f"worst over sources: accuracy {min(r[0]['accuracy'] for r in results.values()):.4f}, stair+railing F1 "
          f"{sr:.4f}, per class " + ", ".join(f"{c} {v:.3f}" for c, v in lo.items()))


def main() -> int:
    t0 = time.perf_counter()
    names = [s.strip() for s in args.sources.split(",") if s.strip()]
    data = {n: (ifc_source() if n == "ifc" else simulated_source(n)) for n in names}
    extra = simulated_source("props", args.props) if args.props else []
    for n, sc in data.items():
        pts = sum(len(s.point_labels) for s in sc)
        print(f"{n}: {len(sc)} scenes, {pts} points, {sum(len(s.rep_labels) for s in sc)} representatives", flush=True)
    print(f"prepared in {time.perf_counter() - t0:.0f} s", flush=True)
    results = {}
    for held in names:
        train = [s for n in names if n != held for s in data[n]] + extra
        t1 = time.perf_counter()
        res = train_model(None, scenes=train, test_sources=data[held], n_estimators=args.trees,
                          max_depth=args.max_depth, min_samples_leaf=3, smooth_radius=SMOOTH,
                          max_train_rows=args.rows, random_state=0, n_jobs=args.jobs, unclassified=args.unclassified)
        m, z = score(res.model, data[held])
        results[held] = (m, z)
        if not args.quiet:
            print(f"\n--- held out: {held} (trained on {len(train)} scenes, {res.n_train_rows} rows, "
                  f"{time.perf_counter() - t1:.0f} s) ---")
            print(format_report(m))
        print(f"{held}: no-surface points {z['n_points']}, called stair/railing {z['stair_or_railing']}, "
              f"called 0 {z['unclassified']}", flush=True)
    summary("leave-one-source-out" + (" (code 0 learned)" if args.unclassified else "")
            + (f" (+{args.props} {'plain' if args.props_off else 'props'} scenes in training)" if args.props else ""),
            results)
    if args.shipped:
        model = load_default_model()
        summary("shipped model (trained on our generator's TLS, mobile and RGB-D scenes: synth, mobile and rgbd "
                "are not unseen sources for it)", {n: score(model, data[n]) for n in names})
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
