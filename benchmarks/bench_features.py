#!/usr/bin/env python
"""Feature throughput: scan2ifc.features against pgeof (and scipy) on the same cloud, same run.

    python benchmarks/bench_features.py                 # 1 M points, one core
    python benchmarks/bench_features.py --points 5000000            # 5 scenes side by side
    python benchmarks/bench_features.py --points 5000000 --dense    # one scene, 5x denser
    python benchmarks/bench_features.py --points 5000000 --memory   # + peak memory of each of ours

A cloud of more than a million points is, by default, several simulated
buildings of about a million points each in a row, 2 m apart: a bigger scan at the
same density, so each point has the neighbours it has at 1 M (about 45 in a
5 cm sphere) and the figure shows how the code scales with the cloud's size.
``--dense`` puts all the points in one scene instead: five times the
neighbours per point, a different workload (a scan taken with a finer step).

Prints points/s of
  * ours, one scale at full resolution (radius 5 cm), every feature;
  * ours, the same with only the descriptors pgeof also computes (eigen
    features, verticality, normals): the like-for-like comparison;
  * ours, the same over the k = 20 nearest points (like for like with pgeof's kNN);
  * ours, as the classifier computes them (the shipped model's settings, one
    row per voxel representative), and compute_features' default multi-scale
    pyramid (a row for every point);
  * pgeof: radius_search (5 cm, max 64 neighbours) + compute_features, on the
    cloud as given and Morton-sorted (pgeof's best case), and knn_search (k = 20);
  * scipy cKDTree (k = 20) + numpy eigh, on a subsample (it is slow);
and the ratio ours / best pgeof. Thread counts are pinned before the libraries load,
and the process is held to that many cores (pgeof starts threads of its own).
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
ap.add_argument("--points", type=int, default=1_000_000)
ap.add_argument("--threads", type=int, default=1)
ap.add_argument("--radius", type=float, default=0.05)
ap.add_argument("--no-pgeof", action="store_true")
ap.add_argument("--dense", action="store_true",
                help="all points in one scene (more neighbours per point) instead of 1 M-point scenes side by side")
ap.add_argument("--memory", action="store_true",
                help="also measure each of ours' peak memory over the cloud, each in a fresh process")
ap.add_argument("--memory-child", nargs=2, metavar=("CLOUD_NPY", "CONFIG"), help=argparse.SUPPRESS)
ap.add_argument("--stages", action="store_true",
                help="also time the stages of one more full-resolution run (informative only)")
args = ap.parse_args()
for var in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[var] = str(args.threads)
# and the process onto that many cores: pgeof starts its own threads whatever the
# variables say (on 2 cores it used twice its wall time in CPU), which would make
# "one thread" ours against two of theirs
if hasattr(os, "sched_setaffinity"):
    _cores = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, _cores[: max(1, args.threads)])

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from scan2ifc.classify.apply import load_default_model, model_feature_config  # noqa: E402
from scan2ifc.features import ALL_FEATURES, compute_features, compute_voxel_features  # noqa: E402
from scan2ifc.features.compute import spatial_order  # noqa: E402
from scan2ifc.types import PointCloud  # noqa: E402

#: the descriptors pgeof's compute_features also returns (its length, surface,
#: volume and curvature are our linearity ... sphericity under other names)
PGEOF_LIKE = ("linearity", "planarity", "sphericity", "omnivariance", "anisotropy", "eigenentropy",
              "surface_variation", "verticality", "normal_x", "normal_y", "normal_z")


def make_cloud(n: int, dense: bool = False) -> PointCloud:
    try:
        from scan2ifc.synth import simulate

        per_scene = 1_000_000
        if dense or n <= 1.5 * per_scene:
            return simulate("half_turn", seed=11, n_points=n, mode="tls").cloud
        # buildings in a row, 2 m apart: a bigger scan at the density of one
        scenes = int(round(n / per_scene))
        parts, offset, x_end = [], None, 0.0
        for k in range(scenes):
            c = simulate("half_turn", seed=11 + k, n_points=n // scenes + (k < n % scenes), mode="tls").cloud
            local = c.xyz - c.offset
            offset = c.offset if offset is None else offset
            shift = x_end - local[:, 0].min() + (2.0 if k else 0.0)
            parts.append(local + offset + [shift, 0.0, 0.0])
            x_end = local[:, 0].max() + shift
        return PointCloud(np.vstack(parts), offset=offset, source=f"synth:half_turn x{scenes}")
    except ImportError:  # the simulator is optional here: the six faces of a box room
        rng = np.random.default_rng(0)
        size = np.array([8.0, 6.0, 3.0])
        xyz = rng.random((n, 3)) * size
        axis = rng.integers(0, 3, n)
        xyz[np.arange(n), axis] = np.where(rng.random(n) < 0.5, 0.0, size[axis])
        return PointCloud(xyz + 1e5)


def timed(fn, repeat=1):
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def pgeof_radius(xyz, r):
    import pgeof

    nn, _ = pgeof.radius_search(xyz, xyz, r, 64)
    k = (nn >= 0).sum(axis=1)
    ptr = np.r_[0, np.cumsum(k)].astype(np.uint32)
    return pgeof.compute_features(xyz, nn[nn >= 0].astype(np.uint32), ptr, k_min=3)


def pgeof_knn(xyz, k):
    import pgeof

    nn, _ = pgeof.knn_search(xyz, xyz, k)
    ptr = np.arange(0, k * len(xyz) + 1, k, dtype=np.uint32)
    return pgeof.compute_features(xyz, nn.reshape(-1), ptr, k_min=3)


def scipy_knn(xyz, k):
    from scipy.spatial import cKDTree

    _, nn = cKDTree(xyz).query(xyz, k=k, workers=args.threads)
    nb = xyz[nn]
    nb = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", nb, nb) / k
    return np.linalg.eigh(cov)[0]


def stage_times(cloud, radius):
    """Seconds per stage of one full-resolution run (wrapping the stage functions;
    nested stages are counted in their callers too)."""
    import scan2ifc.features.compute as C

    K = C.K
    times = {}

    def wrap(mod, name):
        fn = getattr(mod, name)

        def timed_fn(*a, **kw):
            t0 = time.perf_counter()
            r = fn(*a, **kw)
            times[name] = times.get(name, 0.0) + time.perf_counter() - t0
            return r

        setattr(mod, name, timed_fn)
        return fn

    saved = [(C, nm, wrap(C, nm)) for nm in ("spatial_order", "_column_bounds", "_radius_scale", "_column_gaps",
                                              "_reorient_to_free_space", "vertical_runs", "surface_sandwich")
             if hasattr(C, nm)]
    saved += [(K, nm, wrap(K, nm)) for nm in ("radius_kernel", "stable_argsort", "column_gaps", "column_z_order")]
    try:
        t0 = time.perf_counter()
        vf = C.compute_voxel_features(cloud, radii=(radius,), voxels_per_radius=None, features=ALL_FEATURES)
        t1 = time.perf_counter()
        vf.per_point()
        t2 = time.perf_counter()
    finally:
        for mod, nm, fn in saved:
            setattr(mod, nm, fn)
    times["per_point (undo the sort)"] = t2 - t1
    return t2 - t0, times


MEMORY_CONFIGS = ("full resolution, 30 features", "full resolution, pgeof's descriptors", "as the classifier, per representative")


def _compute(cloud, config):
    if config == MEMORY_CONFIGS[0]:
        return compute_features(cloud, radii=(args.radius,), voxels_per_radius=None, features=ALL_FEATURES).values.nbytes
    if config == MEMORY_CONFIGS[1]:
        return compute_features(cloud, radii=(args.radius,), voxels_per_radius=None, features=PGEOF_LIKE,
                                orient="cloud").values.nbytes
    return compute_voxel_features(cloud, **model_feature_config(load_default_model())).features.values.nbytes


def _peak_mb() -> float:
    # this process's own high-water mark: ru_maxrss of an exec'd child starts
    # from its parent's peak on Linux, VmHWM does not
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def memory_child(path, config) -> int:
    """One configuration on the saved cloud: peak RSS before and after (MB), output size."""
    xyz = np.load(path)
    cloud = PointCloud(xyz, offset=xyz.min(axis=0))
    _compute(cloud.select(np.arange(min(len(cloud), 20000))), config)  # compile outside the measurement
    before = _peak_mb()
    nbytes = _compute(cloud, config)
    after = _peak_mb()
    print(f"{before:.0f} {after:.0f} {nbytes / 2**20:.0f}")
    return 0


def memory_rows(cloud) -> None:
    import subprocess
    import tempfile

    print(f"\npeak memory over the cloud's own (each in a fresh process; the cloud is {cloud.xyz.nbytes / 2**20:.0f} MB of float64):")
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / "cloud.npy")
        np.save(path, cloud.xyz)
        for config in MEMORY_CONFIGS:
            out = subprocess.run([sys.executable, __file__, "--threads", str(args.threads), "--radius", str(args.radius),
                                  "--memory-child", path, config], capture_output=True, text=True, check=True)
            before, after, table = (float(v) for v in out.stdout.split()[-3:])
            print(f"  {config:<40} +{after - before:>6.0f} MB (of it the output table {table:.0f} MB)")


def main() -> int:
    if args.memory_child:
        return memory_child(*args.memory_child)
    cloud = make_cloud(args.points, args.dense)
    n = len(cloud)
    print(f"cloud: {n} points ({cloud.source or 'generated'}), {args.threads} thread(s), radius {args.radius} m")
    # warm up the compiled kernels (numba caches them on disk; loading costs once per process)
    small = cloud.select(np.arange(min(n, 20000)))
    compute_features(small, radii=(args.radius,), voxels_per_radius=None)
    compute_features(small, radii=(args.radius,), k=20, voxels_per_radius=None, features=PGEOF_LIKE)
    compute_features(small)
    compute_voxel_features(small, **model_feature_config(load_default_model()))
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    rows = []
    t, tab = timed(lambda: compute_features(cloud, radii=(args.radius,), voxels_per_radius=None,
                                            features=ALL_FEATURES), repeat=2)
    rows.append((f"ours: 1 scale, full resolution, {len(tab.names)} features", t, n))
    k_med = np.median(tab.column(f"density_r{int(round(args.radius * 1000))}mm")) * 4 / 3 * np.pi * args.radius**3
    del tab
    # like for like: the descriptors pgeof also computes (eigen features, verticality,
    # normals), normals oriented to the barycenter (pgeof does not orient them)
    t, tab = timed(lambda: compute_features(cloud, radii=(args.radius,), voxels_per_radius=None,
                                            features=PGEOF_LIKE, orient="cloud"), repeat=2)
    rows.append((f"ours: same, pgeof's {len(tab.names)} descriptors", t, n))
    del tab
    # the same descriptors over the k = 20 nearest points: like for like with pgeof's kNN
    t, tab = timed(lambda: compute_features(cloud, radii=(args.radius,), k=20, voxels_per_radius=None,
                                            features=PGEOF_LIKE, orient="cloud"), repeat=2)
    rows.append(("ours: same, k=20 nearest", t, n))
    del tab
    # the classifier describes one representative per voxel, with the shipped
    # model's settings, and never spreads the table to every point
    cfg = model_feature_config(load_default_model())
    t, vf = timed(lambda: compute_voxel_features(cloud, **cfg), repeat=2)
    rows.append((f"ours: as the classifier, {len(vf.features.names)} features", t, n))
    del vf
    # compute_features' default pyramid does, a row for every point
    t, tab = timed(lambda: compute_features(cloud), repeat=2)
    rows.append((f"ours: default pyramid, {len(tab.names)} features", t, n))
    del tab
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    best_pgeof = None
    if not args.no_pgeof:
        xyz = cloud.local_xyz()
        t, _ = timed(lambda: pgeof_radius(xyz, args.radius))
        rows.append(("pgeof radius (as given)", t, n))
        best_pgeof = t
        xs = np.ascontiguousarray(xyz[spatial_order(xyz, args.radius)])
        t, _ = timed(lambda: pgeof_radius(xs, args.radius))
        rows.append(("pgeof radius (Morton-sorted)", t, n))
        best_pgeof = min(best_pgeof, t)
        radius_pgeof = best_pgeof
        t, _ = timed(lambda: pgeof_knn(xs, 20))
        rows.append(("pgeof knn k=20 (Morton-sorted)", t, n))
        knn_pgeof = t
        best_pgeof = min(best_pgeof, t)
        m = min(n, 200_000)
        t, _ = timed(lambda: scipy_knn(xs[:m].astype(np.float64), 20))
        rows.append(("scipy cKDTree k=20 + numpy eigh", t, m))
    print(f"\n{'method':<44}{'seconds':>10}{'M points/s':>12}")
    for name, t, m in rows:
        print(f"{name:<44}{t:>10.3f}{m / t / 1e6:>12.3f}")
    ours = rows[0][1]
    if k_med is not None:
        print(f"\nmedian neighbours at {args.radius} m: {k_med:.0f}")
    if best_pgeof:
        print(f"ratio ours (1 scale, full res.) / best pgeof: {best_pgeof / ours:.2f}x")
        print(f"ratio ours (1 scale, pgeof's descriptors) / best pgeof: {best_pgeof / rows[1][1]:.2f}x")
        print(f"ratio ours (as the classifier) / best pgeof:   {best_pgeof / rows[3][1]:.2f}x")
        print("like for like, the same neighbourhood:")
        print(f"  radius {args.radius} m, pgeof's descriptors: ours / pgeof radius (best order) {radius_pgeof / rows[1][1]:.2f}x")
        print(f"  k = 20 nearest, pgeof's descriptors:   ours / pgeof knn {knn_pgeof / rows[2][1]:.2f}x")
    print(f"peak RSS: {rss1 / 1024:.0f} MB after ours (cloud + features; {rss0 / 1024:.0f} MB before)")
    if args.memory:
        memory_rows(cloud)
    if args.stages:
        total, times = stage_times(cloud, args.radius)
        print(f"\nstages of one more full-resolution run ({total:.3f} s in all; nested stages also count in their callers):")
        for name, t in sorted(times.items(), key=lambda kv: -kv[1]):
            print(f"  {name:<34}{t:>8.3f} s{100 * t / total:>6.0f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
