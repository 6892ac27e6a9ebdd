"""Benchmark: rendering the HTML report of a large scan.

    python benchmarks/bench_report.py [--points 2e6] [--max-points 200000]

Figures: time to render the report of a simulated stairwell scan (classified cloud,
z histogram, flights, model over points, tables) with the points subsampled to
``--max-points`` per figure, and its file size. Baseline measured in the same run:
the same report drawing every point (``max_points = points``), i.e. what the
subsampling saves. The subsampled report should cost about the same whatever the
scan's size.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=float, default=2e6)
    ap.add_argument("--max-points", type=int, default=200_000)
    ap.add_argument("--type", default="half_turn")
    args = ap.parse_args()

    from scan2ifc.design.fit import fit_template
    from scan2ifc.report import render_report
    from scan2ifc.synth import simulate

    t0 = time.perf_counter()
    scan = simulate(args.type, None, 7, n_points=int(args.points))
    t_sim = time.perf_counter() - t0
    stairs = list(scan.stairs)  # the truth stands in for the extraction: only the report is timed
    models = [fit_template(s) for s in stairs]
    cloud, labels = scan.cloud, scan.cloud.labels
    print(f"scene: {len(cloud):,} points, {len(stairs)} staircase(s), simulated in {t_sim:.1f} s")

    with tempfile.TemporaryDirectory() as tmp:
        results = {}
        for name, mp in (("subsampled", args.max_points), ("every point (baseline)", max(len(cloud), 1000))):
            path = os.path.join(tmp, f"{name.split()[0]}.html")
            t0 = time.perf_counter()
            render_report(path, cloud=cloud, labels=labels, stairs=stairs, models=models, timings={"simulate": t_sim}, max_points=mp)
            dt = time.perf_counter() - t0
            results[name] = (dt, os.path.getsize(path))
            print(f"{name:<24} max_points={mp:>9,}  {dt:6.2f} s  {os.path.getsize(path) / 1e6:5.2f} MB")
    sub, base = results["subsampled"][0], results["every point (baseline)"][0]
    print(f"speed-up of subsampling: {base / sub:.1f}x ({len(cloud) / 1e6:.1f} M points)")


if __name__ == "__main__":
    main()
