"""End-to-end speed and memory: scan -> IFC at 1, 2, 5, 10, 20 million points.

Each size is a synthetic TLS scan of a half-turn stairwell (scan2ifc.synth), written as binary PLY,
then processed by ``run_pipeline`` in a fresh process (so peak memory is that run's own). Prints each
stage's time, points/s and peak RSS, and the cost per million points relative to the smallest size
(the linearity check: a ratio near 1.0 means cost grows linearly with points).

    python benchmarks/bench_pipeline.py                 # 1 2 5 10 20 M
    python benchmarks/bench_pipeline.py --sizes 1 2     # quicker
    python benchmarks/bench_pipeline.py --sizes 2 --two-stairs --mode mobile
    python benchmarks/bench_pipeline.py --sizes 2 --mode rough
    python benchmarks/bench_pipeline.py --sizes 2 --building bimserver-testfiles/AC11-Institute-Var-2-IFC.ifc
    python benchmarks/bench_pipeline.py --first-run     # also: the README's sample in an empty kernel cache

``--building`` scans a whole public IFC building (rooms and stairs, ``benchmarks/ifc_buildings.py``;
its tessellation is cached in ``$SCAN2IFC_IFC_CACHE``). Wall and CPU seconds are both printed:
on a shared machine the CPU time is the figure to compare.

``--first-run`` runs the README's main command on ``samples/half_turn.laz`` twice in fresh processes:
first with an empty kernel cache (``SCAN2IFC_CACHE_DIR`` set to a new folder: what a new user waits,
compilation included), then again with that cache warm (the baseline, same data, same run).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = r"""
import json, sys, time, resource
from scan2ifc.pipeline import run_pipeline
t = time.perf_counter()
c = time.process_time()
r = run_pipeline(sys.argv[1], sys.argv[2])
wall = time.perf_counter() - t
print(json.dumps({"timings": dict(r.timings), "wall": wall, "cpu": time.process_time() - c, "points": r.point_count,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "stairs": len(r.stairs), "risers": [f.risers for s in r.stairs for f in s.flights]}))
"""


ROOT = Path(__file__).resolve().parents[1]


def first_run(tmp: Path) -> None:
    """The README's command on the sample with an empty kernel cache, then warm."""
    import os

    cache = tmp / "kernel-cache"
    env = {**os.environ, "SCAN2IFC_CACHE_DIR": str(cache)}
    cmd = [sys.executable, "-m", "scan2ifc", str(ROOT / "samples" / "half_turn.laz"), "-o", str(tmp / "first.ifc")]
    walls = []
    for label in ("empty cache (first run)", "warm cache (baseline)"):
        t = time.perf_counter()
        c = _children_cpu()
        out = subprocess.run(cmd, env=env, capture_output=True, text=True)
        walls.append(time.perf_counter() - t)
        stage = [ln.strip() for ln in out.stdout.splitlines() if ln.strip().startswith("time:")]
        # CPU of the command's own process (the warm-ahead compiler it starts runs detached, not counted)
        print(f"  {label:<26} {walls[-1]:6.1f} s wall, {_children_cpu() - c:6.1f} s CPU  exit {out.returncode}  "
              f"{stage[0] if stage else ''}")
    print(f"  first run / warm run: {walls[0] / walls[1]:.2f}x; compilation costs {walls[0] - walls[1]:.1f} s")


def _children_cpu() -> float:
    import resource

    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def make_scan(n_points: int, path: Path, seed: int, two_stairs: bool = False, mode: str = "tls",
              building: str | None = None) -> float:
    """Write a synthetic scan to ``path``: the generator's stairwell and corridor, or with ``building`` a
    virtual scan of that public IFC model (``benchmarks/ifc_buildings.py``: the whole building, rooms and
    stairs, from a surveyor's stations; ``two_stairs`` is then the model's own)."""
    from scan2ifc.io import write

    t = time.perf_counter()
    if building:
        import ifc_buildings as B

        cloud, _ = B.scan_building(B.tessellate(B.SHARED / building), seed=seed, n_points=n_points, mode=mode)
        write(cloud, path)  # its truth labels are not read: the pipeline classifies the scan itself
        return time.perf_counter() - t
    from scan2ifc.synth import simulate

    scan = simulate(stair_type="half_turn", seed=seed, n_points=n_points, noise=0.002, two_stairs=two_stairs, mode=mode)
    write(scan.cloud, path)
    return time.perf_counter() - t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=float, nargs="+", default=[1, 2, 5, 10, 20], help="millions of points")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--two-stairs", action="store_true", help="a second stairwell across the corridor")
    ap.add_argument("--mode", default="tls", choices=("tls", "mobile", "rough"), help="virtual scanner")
    ap.add_argument("--building", default=None, metavar="MODEL",
                    help="a public IFC building under ../shared/data to scan instead (e.g. "
                         "bimserver-testfiles/AC11-Institute-Var-2-IFC.ifc; tls or rough)")
    ap.add_argument("--first-run", action="store_true", help="also time the README's command on a cold kernel cache")
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        if args.first_run:
            print("README's main command on samples/half_turn.laz:")
            first_run(Path(tmp))
        for m in args.sizes:
            n = int(m * 1e6)
            scan = Path(tmp) / f"scan_{m:g}M.ply"
            gen = make_scan(n, scan, args.seed, args.two_stairs, args.mode, args.building)
            out = subprocess.run(
                [sys.executable, "-c", CHILD, str(scan), str(Path(tmp) / "out.ifc")],
                capture_output=True, text=True,
            )
            if out.returncode != 0:
                print(f"{m:g} M: pipeline failed: {out.stderr.strip().splitlines()[-1:]}")
                continue
            r = json.loads(out.stdout.strip().splitlines()[-1])
            r["size_m"] = m
            r["generate_s"] = gen
            rows.append(r)
            scan.unlink()
    if not rows:
        return 1
    stages = list(rows[0]["timings"])
    print(f"{'points':>10} {'wall s':>8} {'CPU s':>8} {'pts/s':>10} {'peak MB':>8}  " + " ".join(f"{s:>9}" for s in stages)
          + "  stairs risers")
    base = rows[0]["wall"] / rows[0]["points"]
    for r in rows:
        print(
            f"{r['points']:>10,} {r['wall']:8.1f} {r.get('cpu', 0):8.1f} {r['points'] / r['wall']:10,.0f} {r['peak_mb']:8.0f}  "
            + " ".join(f"{r['timings'].get(s, 0):9.2f}" for s in stages)
            + f"  {r['stairs']} {r['risers']}"
        )
    print("cost per point relative to the smallest size (1.0 = linear):")
    for r in rows:
        print(f"  {r['size_m']:g} M: {r['wall'] / r['points'] / base:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
