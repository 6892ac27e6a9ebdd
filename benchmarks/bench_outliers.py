"""Benchmark: the pipeline on a sample scan with random outliers added (issue 22).

Reads ``samples/half_turn.laz``, adds 10 % and 30 % outliers (seeded, uniform in the
scan's bounding box: returns in free space, as a bad scan has them) and runs
:func:`scan2ifc.run_pipeline` on the clean scan and on each noisy one, in this process.
The outliers carry no special label: the pipeline drops the file's label field and its
classifier labels every point, the outliers included. Prints per case the risers per
flight, each stage's time and the extract stage's time against the clean run's
(measured in the same run: the baseline). Issue 22 asks for the 30 % case to be under
3x the clean one, with the same risers.

    python benchmarks/bench_outliers.py
    python benchmarks/bench_outliers.py --fractions 0.3 --sample samples/straight.laz
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from scan2ifc.io import read
from scan2ifc.pipeline import run_pipeline
from scan2ifc.types import PointCloud

ROOT = Path(__file__).resolve().parents[1]


def with_outliers(cloud: PointCloud, fraction: float, seed: int = 0) -> PointCloud:
    """The cloud with ``fraction * len(cloud)`` points added, uniform in its bounding box.

    Their attributes are drawn like the scan's (random colour and intensity, the
    truth fields 0 = stray return); the pipeline ignores the file's labels anyway.
    """
    rng = np.random.default_rng(seed)
    n = int(round(fraction * len(cloud)))
    lo, hi = cloud.xyz.min(axis=0), cloud.xyz.max(axis=0)
    extra = lo + rng.random((n, 3)) * (hi - lo)
    attrs = {}
    for name, values in cloud.attributes.items():
        values = np.asarray(values)
        if name in ("rgb", "intensity"):
            new = rng.integers(0, 256, size=(n,) + values.shape[1:]).astype(values.dtype)
        else:
            new = np.zeros((n,) + values.shape[1:], dtype=values.dtype)
        attrs[name] = np.concatenate([values, new])
    return PointCloud(np.vstack([cloud.xyz, extra]), attrs, cloud.offset, f"{cloud.source}+{fraction:.0%} outliers")


def run_case(cloud: PointCloud, seed: int) -> dict:
    t = time.perf_counter()
    r = run_pipeline(cloud, seed=seed)
    return {"wall": time.perf_counter() - t, "timings": dict(r.timings),
            "risers": [[f.risers for f in s.flights] for s in r.stairs], "points": len(cloud)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", default=str(ROOT / "samples" / "half_turn.laz"))
    ap.add_argument("--fractions", type=float, nargs="+", default=[0.1, 0.3], help="outliers per scan point")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    clean = read(args.sample)
    cases = [("clean", clean)] + [(f"{f:.0%} outliers", with_outliers(clean, f, args.seed)) for f in args.fractions]
    # a first small run compiles the kernels, so the clean run (the baseline) is not charged for it
    run_pipeline(clean, seed=args.seed)
    results = [(name, run_case(c, args.seed)) for name, c in cases]

    stages = [k for k in results[0][1]["timings"]]
    for _, r in results[1:]:
        stages += [k for k in r["timings"] if k not in stages]
    base = results[0][1]["timings"].get("extract", float("nan"))
    head = f"{'case':<14} {'points':>9} {'risers':<14}" + "".join(f"{s:>10}" for s in stages) + f"{'wall':>8} {'extract/clean':>14}"
    print(f"{Path(args.sample).name}: times in seconds")
    print(head)
    for name, r in results:
        row = f"{name:<14} {r['points']:>9,} {' | '.join('+'.join(map(str, s)) for s in r['risers']):<14}"
        row += "".join(f"{r['timings'].get(s, float('nan')):>10.2f}" for s in stages)
        row += f"{r['wall']:>8.1f} {r['timings'].get('extract', float('nan')) / base:>13.2f}x"
        print(row)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
