"""Tiled vs untiled: time, points/s and peak memory of classifying a scan and measuring its stairs.

A synthetic TLS scan (two stairwells across a corridor, scan2ifc.synth) is written as LAZ with
coordinates only, then processed in a fresh process each (so each peak RSS is that run's own):

* ``untiled``: read -> convert_units -> level_cloud -> classify_cloud -> extract_stairs
  (what ``run_pipeline`` does before fitting);
* ``tiled``: ``scan2ifc.tiling.extract_stairs_tiled`` (one streaming pass into tiles,
  per-tile classification, one extract_stairs on the kept stairwells).

Prints wall time, points/s, peak RSS, the points one tile held, the points kept, the stairs each
found (risers, riser height, going) against the truth, and a linear extrapolation to 50 M and
200 M points (the untiled RSS grows with the scan, the tiled one with the densest tile).

    python benchmarks/bench_tiling.py                       # 5 M points, 5 m tiles
    python benchmarks/bench_tiling.py --points 1e6 --tile-size 4
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = r"""
import json, sys, time, resource
import numpy as np
mode, path, tile, overlap = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
from scan2ifc.classify import load_default_model
model = load_default_model()
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
t = time.perf_counter()
extra = {}
if mode == "untiled":
    from scan2ifc.io import read
    from scan2ifc.pipeline import convert_units
    from scan2ifc.stairs import level_cloud, extract_stairs
    from scan2ifc.classify import classify_cloud
    cloud = read(path)
    cloud, _ = convert_units(cloud, "auto")
    cloud, _ = level_cloud(cloud)
    labels = classify_cloud(cloud, model).labels
    classified = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    stairs = extract_stairs(cloud, labels)
    n = len(cloud)
else:
    from scan2ifc.tiling import classify_tiled
    from scan2ifc.stairs import extract_stairs
    tiled = classify_tiled(path, model, tile_size=tile, overlap=overlap)
    classified = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    stairs = extract_stairs(tiled.cloud, tiled.labels) if len(tiled.cloud) else []
    n = tiled.point_count
    extra = {"tiles": tiled.tiles, "max_tile_points": tiled.max_tile_points, "kept": len(tiled.cloud),
             "timings": dict(tiled.timings)}
wall = time.perf_counter() - t
print(json.dumps({"wall": wall, "points": n, "base_mb": base, "classified_mb": classified,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "stairs": [[(f.risers, f.riser_height.value, f.going.value) for f in s.flights] for s in stairs],
                  **extra}))
"""


def make_scan(n_points: int, path: Path, seed: int):
    from scan2ifc.io import write
    from scan2ifc.synth import simulate, stairs_from_truth
    from scan2ifc.types import PointCloud

    scan = simulate(stair_type="half_turn", seed=seed, n_points=n_points, two_stairs=True)
    # coordinates only: neither run may level or classify with the simulator's labels
    write(PointCloud(scan.cloud.xyz, {}, scan.cloud.offset, "bench"), path)
    truth = [[(f.risers, f.riser_height.value, f.going.value) for f in s.flights] for s in stairs_from_truth(scan.truth)]
    return truth


def _fmt_stairs(stairs) -> str:
    return "; ".join(" + ".join(f"{r}x{h * 1000:.1f}/{g * 1000:.1f}" for r, h, g in s) for s in stairs) or "none"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=float, default=5e6)
    ap.add_argument("--tile-size", type=float, default=5.0, help="metres (the scene is about 16 x 16 m)")
    ap.add_argument("--overlap", type=float, default=2.0)
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args(argv)
    n = int(args.points)
    env = dict(os.environ, OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scan.laz"
        t = time.perf_counter()
        # in a child too: Linux carries a parent's peak RSS over into the ru_maxrss of its children
        made = subprocess.run(
            [sys.executable, "-c", f"import json, sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
             f"from bench_tiling import make_scan; from pathlib import Path; "
             f"print(json.dumps(make_scan({n}, Path({str(path)!r}), {args.seed})))"],
            capture_output=True, text=True, env=env, check=True,
        )
        truth = json.loads(made.stdout.strip().splitlines()[-1])
        print(f"scene: {n:,} points, {path.stat().st_size / 1e6:.0f} MB LAZ, made in {time.perf_counter() - t:.0f} s")
        for mode in ("untiled", "tiled"):
            out = subprocess.run(
                [sys.executable, "-c", CHILD, mode, str(path), str(args.tile_size), str(args.overlap)],
                capture_output=True, text=True, env=env, check=False,
            )
            if out.returncode != 0:
                print(f"{mode}: failed: {out.stderr.strip().splitlines()[-1:]}")
                return 1
            rows[mode] = json.loads(out.stdout.strip().splitlines()[-1])
    print(f"truth   : {_fmt_stairs(truth)}   (risers x riser mm / going mm)")
    print(f"{'run':8} {'wall s':>8} {'Mpts/s':>8} {'peak MB':>9} {'classify':>9} {'tile pts':>10} {'kept':>10}  stairs")
    for mode, r in rows.items():
        print(
            f"{mode:8} {r['wall']:8.1f} {r['points'] / r['wall'] / 1e6:8.3f} {r['peak_mb']:9.0f} {r['classified_mb']:9.0f} "
            f"{r.get('max_tile_points', r['points']):10,} {r.get('kept', r['points']):10,}  {_fmt_stairs(r['stairs'])}"
        )
    tiled = rows["tiled"]
    print("tiled stages (s): " + ", ".join(f"{k} {v:.1f}" for k, v in tiled["timings"].items()), f"; {tiled['tiles']} tiles")
    u = rows["untiled"]
    # peak RSS up to the end of classification ("classify" column): extraction then works on the
    # kept stairwells, which in this small scene are nearly the whole scan but in a building are not
    per_pt_u = (u["classified_mb"] - u["base_mb"]) / u["points"]  # MB a point
    per_pt_t = (tiled["classified_mb"] - tiled["base_mb"]) / tiled["max_tile_points"]
    print(f"memory to the end of classification: untiled {per_pt_u * 1e6:.0f} B/point of the scan; tiled {per_pt_t * 1e6:.0f} B/point of the densest tile")
    print("extrapolation (linear in points; tiled memory at this density and tile size):")
    for big in (50e6, 200e6):
        f = big / u["points"]
        kept = tiled["kept"] * f * 25 / 1e6  # kept stairwell points, 24 B xyz + 1 B label
        print(
            f"  {big / 1e6:.0f} M: untiled {u['wall'] * f / 60:.0f} min, {u['base_mb'] + per_pt_u * big:,.0f} MB;"
            f" tiled {tiled['wall'] * f / 60:.0f} min, {tiled['base_mb'] + per_pt_t * tiled['max_tile_points'] + kept:,.0f} MB"
            f" (+{kept:,.0f} MB kept if the stairs grow with the scan), {big * 25 * (1 + 2 * args.overlap / args.tile_size) ** 2 / 1e9:.1f} GB temp disk"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
