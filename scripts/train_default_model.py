#!/usr/bin/env python
"""Train the default point classifier shipped in scan2ifc/data/ from simulated scenes.

Reproducible: every scene and the forest are seeded. Scenes are split by
scene: the model never sees a held-out scene's points. Prints the held-out
metrics (overall accuracy, per-class scores, stair F1 with Stair and Railing
apart and together) and writes the model plus its metrics JSON.

    python scripts/train_default_model.py                  # the shipped model
    python scripts/train_default_model.py --scenes 12 --test-scenes 4 -o quick_model.npz   # a quick one
    python scripts/train_default_model.py --all-sources -o all_model.npz   # every source (issue 23)

``--all-sources`` trains on more than our clean scenes: rough surveys (people,
stray returns, mixed pixels), depth frames at a flight's foot, the scene builder's
wider variety of columns, furniture, wall features and railings (``props``), and
virtual scans of the public IFC buildings of ../shared/data (benchmarks/ifc_buildings.py,
labels from their IFC classes, horizontal slab faces Floor or Ceiling by how the scanner saw
them); points of no surface (code 0) are learned as a
class of their own, so the model can leave them unclassified instead of calling
them stair. The held-out scenes stay the same clean ones as the shipped model's.

Only coordinates are used (the simulator colours points by class, so rgb and
intensity would be a give-away; the features never read them).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from scan2ifc.classify import format_report, prepare_scene, train_model  # noqa: E402
from scan2ifc.classify.apply import default_model_path  # noqa: E402
from scan2ifc.synth import simulate  # noqa: E402

STAIR_TYPES = ("straight", "two_straight", "quarter_turn", "half_turn", "two_quarter_turn", "three_quarter_turn")
#: seeds of the training scenes start here, held-out scenes at TEST_SEED0 (disjoint)
TRAIN_SEED0 = 10_000
TEST_SEED0 = 90_000
#: the feature settings of the shipped model (compute_features keyword arguments;
#: the rest are the defaults, which include the surface-context features of
#: scan2ifc.features.context: the height of a vertical surface, the floors and
#: ceilings just above and below a point): a fourth, 1 m scale (whether the room
#: lies above or below a surface, how far a railing or step stands from the
#: wall), described at its own 0.25 m voxels so it costs little; normals oriented
#: so that a floor with nothing scanned below it keeps its free space above ("open")
FEATURES: dict = {"radii": (0.1, 0.25, 0.5, 1.0), "orient": "open", "coarse_radius": 1.0}
#: the shipped model averages its class probabilities over this radius (metres)
#: before taking the winner; it is scored that way and classify_cloud does the same
SMOOTH_RADIUS = 0.05
#: every NEGATIVE_EVERY-th scene has no staircase at all, so that walls, furniture,
#: columns and clutter are also learned where no stair is there to contrast them
NEGATIVE_EVERY = 8


def scene_spec(seed: int, i: int) -> dict:
    """Settings of scene ``i``, drawn widely so the model does not learn one
    scanner or one building: every stair type in turn plus stair-free scenes;
    TLS, mobile and RGB-D scans; densities over an order of magnitude; range
    noise from a survey scanner's to a depth camera's; open risers, uneven
    steps, two stairwells, and the furniture, columns, windows, clutter, storey
    heights, slab and wall thicknesses and orientation the scene builder draws."""
    rng = np.random.default_rng([seed, 0x5CA2])
    negative = i % NEGATIVE_EVERY == NEGATIVE_EVERY - 1
    mode = str(rng.choice(["tls", "mobile", "rgbd"], p=[0.55, 0.3, 0.15]))
    lo, hi = {"tls": (1e5, 8e5), "mobile": (1e5, 6e5), "rgbd": (6e4, 2.5e5)}[mode]
    noise = {"tls": (0.001, 0.006), "mobile": (0.003, 0.01), "rgbd": (0.002, 0.006)}[mode]
    spec = dict(
        stair_type="none" if negative else STAIR_TYPES[i % len(STAIR_TYPES)],
        seed=seed,
        n_points=int(np.exp(rng.uniform(np.log(lo), np.log(hi)))),
        mode=mode,
        noise=float(rng.uniform(*noise)),
        two_stairs=bool(not negative and rng.random() < 0.25),
        furniture=int(rng.integers(0, 7)),
    )
    if not negative:
        spec["open_risers"] = bool(rng.random() < 0.25)
        spec["step_irregularity"] = float(rng.choice([0.0, 0.0, 0.003, 0.008]))
    return spec


def all_sources_spec(seed: int, i: int) -> dict:
    """``scene_spec`` widened for ``--all-sources``: a fifth of the TLS scenes become rough
    surveys, half the RGB-D frames look up a flight from its foot, and every scene has the
    scene builder's wider ``props``; drawn from a random stream of its own."""
    spec = scene_spec(seed, i)
    rng = np.random.default_rng([seed, 0x5CA2, 23])
    spec["props"] = True
    if spec["mode"] == "tls" and spec["stair_type"] != "none" and rng.random() < 0.35:
        spec["mode"] = "rough"
    elif spec["mode"] == "rgbd" and spec["stair_type"] != "none" and rng.random() < 0.5:
        spec["camera"] = "foot"
    return spec


def ifc_scenes(feature_config: dict | None, n_points: int = 400_000, models: int = 0) -> list:
    """Virtual scans of every public IFC building benchmarks/ifc_buildings.py knows (absent
    files skipped): one TLS survey and one rough survey each, labelled from the IFC classes."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    import ifc_buildings as ib

    from scan2ifc.synth.truth import floor_or_ceiling_by_view
    from scan2ifc.types import PointCloud

    out = []
    for rel in ib.MODELS[:models] if models else ib.MODELS:
        path = ib.SHARED / rel
        if not path.is_file():
            continue
        b = ib.tessellate(path)
        for mode in ("tls", "rough"):
            cloud, st = ib.scan_building(b, seed=1, n_points=n_points, mode=mode)
            a = cloud.attributes
            # a slab is labelled Floor on both sides there: its underside is the ceiling the scanner saw
            lab = floor_or_ceiling_by_view(a["label"], cloud.xyz, st, a["scan_index"], a["triangle"], b.vertices,
                                           b.triangles)
            cloud = PointCloud(cloud.xyz, {**a, "label": lab}, cloud.offset, cloud.source)
            out.append(prepare_scene(cloud, name=f"ifc-{mode}-{Path(rel).stem}", feature_config=feature_config))
    return out


def make_scene(seed: int, i: int, feature_config: dict | None, all_sources: bool = False):
    spec = all_sources_spec(seed, i) if all_sources else scene_spec(seed, i)
    scan = simulate(**spec)
    name = f"{spec['stair_type']}-{spec['mode']}-seed{seed}"
    return prepare_scene(scan.cloud, name=name, feature_config=feature_config)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", type=int, default=144, help="training scenes")
    ap.add_argument("--test-scenes", type=int, default=12, help="held-out scenes")
    ap.add_argument("--estimator", default="random_forest")
    ap.add_argument("--trees", type=int, default=24)
    ap.add_argument("--max-depth", type=int, default=20)
    ap.add_argument("--min-samples-leaf", type=int, default=3)
    ap.add_argument("--class-balance", type=float, default=0.0,
                    help="weight rows by class share ** -this (0: as they come, 1: balanced)")
    ap.add_argument("--point-weight", type=float, default=0.0,
                    help="weight representatives by their point count ** this")
    ap.add_argument("--smooth-radius", type=float, default=SMOOTH_RADIUS,
                    help="score (and classify) with class probabilities averaged over this radius in metres "
                         "(0: no smoothing)")
    ap.add_argument("--max-train-rows", type=int, default=4_500_000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--radii", default=None, help="feature radii in metres, e.g. 0.06,0.1,0.25,0.5")
    ap.add_argument("--voxel-size", type=float, default=None, help="base voxel size in metres")
    ap.add_argument("--orient", default=None, help="normal orientation reference (default: the features' default)")
    ap.add_argument("--coarse-radius", type=float, default=None,
                    help="describe scales of at least this radius at their own voxel centroids (faster)")
    ap.add_argument("--all-sources", action="store_true",
                    help="train on every source: rough surveys, foot depth frames, wider props, the public IFC "
                         "buildings; code 0 (no surface) learned as a class")
    ap.add_argument("--ifc-points", type=int, default=400_000, help="points per IFC building scan (--all-sources)")
    ap.add_argument("--ifc-models", type=int, default=0, help="only the first this many IFC buildings (0: all)")
    ap.add_argument("-o", "--output", type=Path, default=default_model_path())
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    fc = dict(FEATURES)
    if args.radii:
        fc["radii"] = tuple(float(r) for r in args.radii.split(","))
    if args.orient:
        fc["orient"] = args.orient
    if args.voxel_size:
        fc["voxel_size"] = args.voxel_size
    if args.coarse_radius:
        fc["coarse_radius"] = args.coarse_radius
    train = [make_scene(TRAIN_SEED0 + i, i, fc, args.all_sources) for i in range(args.scenes)]
    if args.all_sources:
        train += ifc_scenes(fc, args.ifc_points, args.ifc_models)
    test = [make_scene(TEST_SEED0 + i, i, fc) for i in range(args.test_scenes)]
    t1 = time.perf_counter()
    print(f"simulated and featurised {len(train)} + {len(test)} scenes in {t1 - t0:.0f} s", flush=True)
    res = train_model(None, scenes=train, test_sources=test, estimator=args.estimator, n_estimators=args.trees,
                      max_depth=args.max_depth, min_samples_leaf=args.min_samples_leaf,
                      class_balance=args.class_balance, point_weight=args.point_weight,
                      smooth_radius=args.smooth_radius or None,
                      max_train_rows=args.max_train_rows, random_state=0, n_jobs=args.jobs,
                      unclassified=args.all_sources)
    m = res.metrics
    print(f"trained on {res.n_train_rows} representatives in {time.perf_counter() - t1:.0f} s "
          f"({res.model.ensemble_.n_nodes} nodes)")
    print(format_report(m))
    stair, rail = m["per_class"].get("stair", {}), m["per_class"].get("railing", {})
    print(f"\nheld-out scenes: overall accuracy {m['accuracy']:.4f}; F1 stair {stair.get('f1', 0):.4f}, "
          f"railing {rail.get('f1', 0):.4f}, stair+railing {m['stair_instance']['f1']:.4f}")
    res.model.metadata_["script"] = "scripts/train_default_model.py " + " ".join(argv if argv is not None else sys.argv[1:])
    res.model.metadata_["held_out_metrics"] = {k: m[k] for k in ("accuracy", "mean_iou", "per_class", "stair_instance")}
    res.model.save(args.output)
    report = args.output.with_name(args.output.name.replace(".npz", "") + ".metrics.json")
    from scan2ifc.atomic import write_text

    write_text(report, json.dumps(m, indent=1))
    print(f"wrote {args.output} ({args.output.stat().st_size / 1e6:.2f} MB) and {report}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
