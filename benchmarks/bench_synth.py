"""Benchmark: time to generate a 2-million-point simulated TLS scene.

    python benchmarks/bench_synth.py [--points 2e6] [--type half_turn] [--threads N]

Figures: scene building, ray casting + scanner effects, total, points/s and
rays/s. Baseline measured in the same run: naive area-weighted sampling of the
same mesh (no visibility, no scanner), i.e. what the scanner's realism costs.
The issue's target is "well under a minute on 2 cores".
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402


def naive_sampling(scene, n, seed=0):
    """Area-weighted uniform points on the triangles (the baseline)."""
    rng = np.random.default_rng(seed)
    v = scene.vertices[scene.triangles]
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    tri = rng.choice(len(area), n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    w = np.column_stack([1 - s, s * (1 - r2), s * r2])
    return np.einsum("ij,ijk->ik", w, v[tri]), scene.triangle_label[tri]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=float, default=2e6)
    ap.add_argument("--type", default="half_turn")
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args(argv)
    n = int(args.points)

    from scan2ifc.synth import build_scene, scan_scene, scene_stations

    t0 = time.perf_counter()
    scene = build_scene(args.type, seed=args.seed)
    t1 = time.perf_counter()
    stations = scene_stations(scene)
    cloud = scan_scene(scene, stations=stations, n_points=n, seed=args.seed)
    t2 = time.perf_counter()
    naive_sampling(scene, n)
    t3 = time.perf_counter()

    total = t2 - t0
    print(f"cores available: {os.cpu_count()}")
    print(f"scene: {args.type} seed {args.seed}, {len(scene.triangles)} triangles, {len(stations)} stations")
    print(f"build_scene:              {t1 - t0:8.3f} s")
    print(f"scan (rays + effects):    {t2 - t1:8.3f} s  -> {len(cloud):,} points")
    print(f"total simulate:           {total:8.3f} s  ({len(cloud) / total / 1e6:.2f} M points/s)")
    print(f"baseline naive sampling:  {t3 - t2:8.3f} s  (no visibility, no scanner)")
    print(f"ratio simulate / naive:   {total / (t3 - t2):8.1f} x")
    print(f"target < 60 s: {'met' if total < 60 else 'MISSED'} ({60 / total:.1f}x margin)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
