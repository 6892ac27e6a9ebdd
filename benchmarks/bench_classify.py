#!/usr/bin/env python
"""Classification quality and speed of the shipped default model on held-out simulated scenes.

    python benchmarks/bench_classify.py                     # 8 fresh scenes
    python benchmarks/bench_classify.py --big 10000000      # + a 10 M point scan: time and peak memory

Scenes come from seeds no training scene uses (the training script draws
10000+ and 90000+; these are 70000+), every stair type in turn. Prints overall
accuracy, per-class scores and the stair F1 with Stair and Railing apart and
together ("stair instance" points), as the model classifies (with its own
smoothing radius, if any) and unsmoothed; then the
prediction speed of the compact forest against scikit-learn's own
RandomForestClassifier predicting the same trees' kind of model on the same rows
(both with one thread), and the end-to-end classify_cloud throughput.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
ap.add_argument("--scenes", type=int, default=8)
ap.add_argument("--points", type=int, default=300_000)
ap.add_argument("--threads", type=int, default=1)
ap.add_argument("--model", help="model file (default: the shipped one)")
ap.add_argument("--e2e-points", type=int, default=2_000_000, help="points of the end-to-end timing scene")
ap.add_argument("--big", type=int, default=0, help="also classify one scan of this many points")
args = ap.parse_args()
for var in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[var] = str(args.threads)

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from scan2ifc.classify import classify_cloud, evaluate, format_report, load_default_model, load_model  # noqa: E402
from scan2ifc.classify.apply import model_feature_config  # noqa: E402
from scan2ifc.features import compute_voxel_features  # noqa: E402
from scan2ifc.synth import simulate  # noqa: E402
from scan2ifc.types import PointCloud  # noqa: E402

STAIR_TYPES = ("straight", "two_straight", "quarter_turn", "half_turn", "two_quarter_turn", "three_quarter_turn")
SEED0 = 70_000


_CHILD = r"""
import resource, sys, time
import numpy as np
from scan2ifc.classify import classify_cloud, load_model, load_default_model
from scan2ifc.types import PointCloud
xyz = np.load(sys.argv[1], mmap_mode="r")
cloud = PointCloud(np.asarray(xyz), offset=np.load(sys.argv[2]))
model = load_model(sys.argv[3]) if sys.argv[3] != "-" else load_default_model()
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
out = classify_cloud(cloud, model)
dt = time.perf_counter() - t0
rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
assert out.labels.shape == (len(cloud),)
print(f"{len(cloud)} points: classify_cloud {dt:.1f} s ({len(cloud) / dt / 1e6:.2f} M points/s); "
      f"peak RSS {rss1 / 1024:.0f} MB (before classifying {rss0 / 1024:.0f} MB: interpreter, libraries "
      f"and the cloud's {cloud.xyz.nbytes / 1e6:.0f} MB of coordinates)")
"""


def big_scan(model_path) -> None:
    """Classify one big simulated scan in a fresh process, so its peak memory is its own."""
    import subprocess
    import tempfile

    scan = simulate("half_turn", seed=SEED0 + 500, n_points=args.big)
    with tempfile.TemporaryDirectory() as tmp:
        np.save(Path(tmp) / "xyz.npy", scan.cloud.xyz)
        np.save(Path(tmp) / "offset.npy", scan.cloud.offset)
        del scan
        env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
        r = subprocess.run([sys.executable, "-c", _CHILD, str(Path(tmp) / "xyz.npy"), str(Path(tmp) / "offset.npy"),
                            model_path or "-"], env=env, capture_output=True, text=True)
        print("\n" + (r.stdout.strip() or r.stderr.strip()[-2000:]))


def main() -> int:
    model = load_model(args.model) if args.model else load_default_model()
    print(f"model: {model.estimator}, {model.ensemble_.n_trees} trees, {model.ensemble_.n_nodes} nodes, "
          f"{model.n_features_in_} features")
    truth, pred, pred_s = [], [], []
    t_cls = n_cls = 0
    for i in range(args.scenes):
        seed = SEED0 + i
        scan = simulate(STAIR_TYPES[i % len(STAIR_TYPES)], seed=seed, n_points=args.points,
                        mode="mobile" if i % 4 == 3 else "tls")
        c = scan.cloud
        t0 = time.perf_counter()
        out = classify_cloud(c, model)
        t_cls += time.perf_counter() - t0
        n_cls += len(c)
        sm = classify_cloud(c, model, smooth=False)
        lab = c.attributes["label"]
        ok = lab > 0  # 0: the simulator's stray points, no class
        truth.append(lab[ok])
        pred.append(out.labels[ok])
        pred_s.append(sm.labels[ok])
        e = evaluate(lab[ok], out.labels[ok], model.classes_)
        print(f"  scene {seed} {STAIR_TYPES[i % len(STAIR_TYPES)]:<20} accuracy {e['accuracy']:.4f}  "
              f"stair+railing F1 {e['stair_instance']['f1']:.4f}")
    m = evaluate(np.concatenate(truth), np.concatenate(pred), model.classes_)
    ms = evaluate(np.concatenate(truth), np.concatenate(pred_s), model.classes_)
    print("\n" + format_report(m))
    radius = (model.metadata_ or {}).get("smooth_radius")
    shipped = f"as the model classifies (smoothing {radius * 100:.0f} cm)" if radius else "as the model classifies (no smoothing)"
    for name, r in ((shipped, m), ("smoothing off", ms)):
        print(f"\n{name}: overall accuracy {r['accuracy']:.4f}; F1 stair {r['per_class']['stair']['f1']:.4f}, "
              f"railing {r['per_class']['railing']['f1']:.4f}, stair+railing {r['stair_instance']['f1']:.4f}")
    print(f"\nclassify_cloud end to end (features + prediction): {n_cls / t_cls / 1e6:.2f} M points/s "
          f"({args.threads} thread(s))")

    # end to end on one dense scene (the per-scene fixed costs amortised as on a real scan)
    c = simulate("half_turn", seed=SEED0 + 98, n_points=args.e2e_points).cloud
    classify_cloud(PointCloud(c.xyz[:50_000]), model)  # compile and load outside the timing
    t0 = time.perf_counter()
    out = classify_cloud(c, model)
    t_all = time.perf_counter() - t0
    t0 = time.perf_counter()
    vf = compute_voxel_features(c, **model_feature_config(model))
    t_feat = time.perf_counter() - t0
    t0 = time.perf_counter()
    model.predict_proba(vf.features)
    t_pred = time.perf_counter() - t0
    print(f"classify_cloud on one {len(c) / 1e6:.1f} M point scene: {t_all:.2f} s = {len(c) / t_all / 1e6:.2f} M points/s "
          f"(features {t_feat:.2f} s, predict on {len(vf.points)} representatives {t_pred:.2f} s = "
          f"{len(vf.points) / t_pred / 1e6:.2f} M rows/s)")
    del out, c, vf

    # prediction alone: compact forest vs scikit-learn, same rows, same kind of forest
    c = simulate("half_turn", seed=SEED0 + 99, n_points=1_000_000).cloud
    vf = compute_voxel_features(c, **model_feature_config(model))
    X = vf.features
    from scan2ifc.classify import PointClassifier
    from scan2ifc.types import FeatureTable

    lab = c.attributes["label"]
    rep = np.zeros(len(vf.points), np.uint8)
    rep[vf.inverse] = lab  # any point's label per representative: enough to grow comparable trees
    p = model.get_params()
    clf = PointClassifier(**{**p, "n_jobs": args.threads}).fit(X, rep)
    sk = clf._make().set_params(n_jobs=args.threads).fit(X.values, rep)
    rows = np.ascontiguousarray(np.resize(X.values, (1_000_000, X.values.shape[1])))
    ft = FeatureTable(rows, X.names)
    clf.predict(FeatureTable(rows[:1000], X.names))
    t0 = time.perf_counter()
    a = clf.predict(ft)
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    b = sk.predict(rows)
    t_sk = time.perf_counter() - t0
    print(f"\nprediction of 1 M rows, {p['n_estimators']} trees (depth {p['max_depth']}):")
    print(f"  compact numba forest      {1e6 / t_ours / 1e6:8.2f} M rows/s")
    print(f"  scikit-learn predict      {1e6 / t_sk / 1e6:8.2f} M rows/s   ratio {t_sk / t_ours:.1f}x; "
          f"identical labels: {np.mean(a == b):.4f}")
    print(f"  representatives per point on this scan: {len(vf.points) / len(c):.2f} "
          f"(predicting per voxel multiplies the per-point rate by {len(c) / len(vf.points):.1f})")

    if args.big:
        del c, vf, X, rows, ft, clf, sk
        big_scan(args.model)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
