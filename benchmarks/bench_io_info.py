"""Benchmark: `info` and `read` on a 20-million-point binary PLY.

Writes a synthetic room scan (floor, walls, a flight of steps; x y z double,
red green blue uchar, intensity float, survey coordinates) to a temporary
folder, then runs each operation in a fresh Python process and reports its
wall time and peak resident memory (``ru_maxrss`` of the child). Baseline in
the same run: plyfile's ``PlyData.read`` of the same file (a full read with
the common PLY library).

    python benchmarks/bench_io_info.py [--points 20000000] [--keep DIR]

The acceptance figure (issue 2): ``scan2ifc info`` under 2 GB of memory and
taking seconds.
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

import numpy as np

CHILD = r"""
import json, sys, time
op, path = sys.argv[1], sys.argv[2]
t0 = time.perf_counter()
if op == "info":
    from scan2ifc.io import info
    s = info(path)
    extra = {"points": s.point_count, "density": s.density, "spacing_mm": 1000 * s.spacing}
elif op == "read":
    from scan2ifc.io import read
    c = read(path)
    extra = {"points": len(c), "attributes": sorted(c.attributes)}
elif op == "cli":
    from scan2ifc.cli import main
    import contextlib, io
    with contextlib.redirect_stdout(io.StringIO()):
        rc = main(["info", path])
    extra = {"rc": rc}
elif op == "plyfile":
    import numpy as np, plyfile
    v = plyfile.PlyData.read(path)["vertex"].data
    xyz = np.stack([v["x"], v["y"], v["z"]], axis=1)
    extra = {"points": len(xyz)}
elif op == "python":
    extra = {}
wall = time.perf_counter() - t0
# VmHWM: the peak of this process image (ru_maxrss would include the parent's RSS, kept across exec)
with open("/proc/self/status") as f:
    rss = next(int(l.split()[1]) * 1024 for l in f if l.startswith("VmHWM:"))
print(json.dumps({"wall_s": wall, "peak_rss": rss, **extra}))
"""


def make_scene(n: int, path: Path, seed: int = 0) -> None:
    """Write ``n`` points of a room with a stair as binary PLY, in chunks (low memory)."""
    rng = np.random.default_rng(seed)
    origin = np.array([512_000.0, 5_403_000.0, 300.0])
    dtype = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("red", "u1"), ("green", "u1"),
                      ("blue", "u1"), ("intensity", "<f4")])
    header = "\n".join(
        ["ply", "format binary_little_endian 1.0", "comment synthetic room with a stair (bench_io_info)",
         f"element vertex {n}"]
        + [f"property {t} {nm}" for nm, t in [("x", "double"), ("y", "double"), ("z", "double"), ("red", "uchar"),
                                               ("green", "uchar"), ("blue", "uchar"), ("intensity", "float")]]
        + ["end_header"]
    ) + "\n"
    chunk = 2_000_000
    with open(path, "wb") as f:
        f.write(header.encode())
        left = n
        while left > 0:
            k = min(chunk, left)
            left -= k
            part = rng.integers(0, 4, k)  # 0 floor, 1-2 walls, 3 stair
            u, v = rng.random(k), rng.random(k)
            xyz = np.empty((k, 3))
            xyz[:, 0] = np.where(part == 1, 0.0, u * 8.0)
            xyz[:, 1] = np.where(part == 2, 6.0, np.where(part == 1, u * 6.0, v * 6.0))
            xyz[:, 2] = np.where(part == 0, 0.0, v * 3.0)
            stair = part == 3
            xyz[stair, 0] = 2.0 + u[stair] * 3.08
            xyz[stair, 1] = 1.0 + v[stair] * 1.2
            xyz[stair, 2] = 0.17 * np.minimum((u[stair] * 3.08 / 0.28).astype(int) + 1, 11)
            xyz += rng.normal(scale=0.002, size=(k, 3)) + origin
            rec = np.empty(k, dtype)
            rec["x"], rec["y"], rec["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
            rgb = rng.integers(60, 200, (k, 3)).astype(np.uint8)
            rec["red"], rec["green"], rec["blue"] = rgb[:, 0], rgb[:, 1], rgb[:, 2]
            rec["intensity"] = rng.random(k).astype(np.float32)
            rec.tofile(f)


def run_child(op: str, path: Path) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, op, str(path)], capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"{op} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=20_000_000)
    ap.add_argument("--keep", type=Path, help="write the PLY here and keep it (default: a temporary folder)")
    ap.add_argument("--skip-baseline", action="store_true", help="skip plyfile's full read")
    args = ap.parse_args(argv)

    tmp = None
    if args.keep:
        args.keep.mkdir(parents=True, exist_ok=True)
        folder = args.keep
    else:
        tmp = tempfile.TemporaryDirectory(prefix="bench_io_info_")
        folder = Path(tmp.name)
    path = folder / f"room_{args.points // 1_000_000}M.ply"
    t0 = time.perf_counter()
    make_scene(args.points, path)
    size = os.path.getsize(path)
    print(f"wrote {path.name}: {args.points:,} points, {size / 1e9:.2f} GB in {time.perf_counter() - t0:.1f} s")

    ops = [("python", "bare interpreter"), ("info", "scan2ifc.io.info"), ("cli", "scan2ifc info (CLI)"),
           ("read", "scan2ifc.io.read")]
    if not args.skip_baseline:
        ops.append(("plyfile", "baseline: plyfile.PlyData.read"))
    results = {}
    for op, label in ops:
        r = run_child(op, path)
        results[op] = r
        extra = {k: v for k, v in r.items() if k not in ("wall_s", "peak_rss")}
        print(f"{label:34s} {r['wall_s']:7.2f} s   peak RSS {r['peak_rss'] / 2**20:8.0f} MiB   {extra}")
    info = results["info"]
    print()
    print(f"info: {info['wall_s']:.2f} s, {info['peak_rss'] / 2**30:.2f} GiB peak "
          f"({'PASS' if info['peak_rss'] < 2 * 2**30 and info['wall_s'] < 60 else 'FAIL'}: < 2 GB, seconds)")
    print(f"read: {results['read']['wall_s']:.2f} s, {results['read']['peak_rss'] / 2**30:.2f} GiB peak "
          f"(arrays alone: {args.points * (24 + 3 + 4) / 2**30:.2f} GiB)")
    if "plyfile" in results:
        b = results["plyfile"]
        print(f"ratios to the plyfile baseline (time, peak memory): "
              f"info {info['wall_s'] / b['wall_s']:.2f}x, {info['peak_rss'] / b['peak_rss']:.2f}x; "
              f"read {results['read']['wall_s'] / b['wall_s']:.2f}x, {results['read']['peak_rss'] / b['peak_rss']:.2f}x")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
