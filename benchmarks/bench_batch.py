"""Batch throughput on Dask: the same simulated scans with 1 and with 2 local workers.

Writes ``--scans`` simulated TLS scans (every stair type in turn, ``--points`` each) as LAZ to a
temporary folder, then runs :func:`scan2ifc.batch.run_batch` on a fresh local Dask cluster with each
worker count (no resume: every scan is processed each time). Prints scans/min, points/s and the
speed-up against the 1-worker run (the baseline).

    python benchmarks/bench_batch.py                    # 8 scans of 500k points
    python benchmarks/bench_batch.py --scans 4 --points 3e5
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

TYPES = ("straight", "half_turn", "quarter_turn", "two_quarter_turn", "two_straight", "three_quarter_turn")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scans", type=int, default=8)
    ap.add_argument("--points", type=float, default=5e5)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args(argv)

    from scan2ifc.batch import run_batch
    from scan2ifc.io import write
    from scan2ifc.synth import simulate

    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "scans"
        src.mkdir()
        total = 0
        for i in range(args.scans):
            scan = simulate(stair_type=TYPES[i % len(TYPES)], seed=100 + i, n_points=int(args.points))
            write(scan.cloud, src / f"scan{i:03d}.laz")
            total += len(scan.cloud)
        print(f"{args.scans} scans, {total:,} points in all")
        print(f"{'workers':>7} {'seconds':>8} {'scans/min':>10} {'points/s':>11} {'failed':>6} {'speed-up':>9}")
        base = None
        for w in args.workers:
            s = run_batch([src], Path(tmp) / f"out{w}", workers=w, resume=False)
            base = base or s.seconds
            print(f"{w:>7} {s.seconds:8.1f} {60 * args.scans / s.seconds:10.2f} {total / s.seconds:11,.0f} "
                  f"{s.failed:>6} {base / s.seconds:8.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
