"""The real Kinect V2 frame 0001 (../shared/data/stair-perception-kinect2) levelled three ways, and
why its first riser is not the authors' 110 mm: a height profile of its points along the flight.

Levellings: ``floor`` (``up_hint="auto"``, the big low plane), ``imu`` (the IMU reading alone, no
refinement), ``imu + treads`` (what ``scan2ifc SCAN --imu IMU.txt`` does: the IMU's level, then the
stair measured in its own treads' frame). Per levelling: the risers and goings (mm) and the angle
between that up and the treads' own normal. Then the median height of the horizontal points in a
0.5 m strip along the flight's centre line, in 4 cm bins from the foot of the first riser, in the
IMU's frame and in the treads' frame (heights from the first bin).

    python benchmarks/bench_kinect_imu.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from scan2ifc.io import read
from scan2ifc.io.imu import read_imu
from scan2ifc.stairs.geometry import estimate_normals
from scan2ifc.stairs.level import level_cloud, level_with_imu, rotation_between
from scan2ifc.stairs.measure.chain import stair_up
from scan2ifc.stairs.measure.planes import measure_planes
from scan2ifc.stairs.measure.settings import ExtractionSettings

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "stair-perception-kinect2"
AUTHORS = "authors: 4 steps, heights 110/110/112/104 mm, depths 280/277/270/283 mm (5 risers with the platform's)"


def _measured(cloud):
    """The first stair measured on ``cloud`` as levelled, and the up of its own treads there."""
    res = measure_planes(cloud, None, np.arange(len(cloud)), ExtractionSettings(), strict=True, max_stairs=1)
    if not res.stairs:
        return None, None
    return res.stairs[0], stair_up(res.scene, res.patches, res.paths[0])


def _line(name, stair, up):
    f = stair.flights[0]
    tilt = np.degrees(np.arccos(np.clip(up[2], -1.0, 1.0)))
    print(f"{name:<14} {f.risers} risers {np.round(np.array(f.riser_heights) * 1000, 1).tolist()}  goings "
          f"{np.round(np.array(f.goings) * 1000, 1).tolist()}  treads' normal {tilt:.2f} deg off this up")


def _profile(name, xyz, start, direction):
    """Median height of the horizontal points along the flight's centre strip."""
    n, flat = estimate_normals(xyz, k=12)
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    rel = xyz[:, :2] - np.asarray(start, float)[:2]
    s, lat = rel @ d, rel @ np.array([-d[1], d[0]])
    keep = (np.abs(n[:, 2]) > 0.97) & (flat > 0.8) & (np.abs(lat) < 0.25)
    print(f"\n{name}: s from the first riser [m], points, median height [mm], IQR [mm]")
    z0 = None
    for b in np.arange(-0.6, 1.4, 0.04):
        m = keep & (s >= b) & (s < b + 0.04)
        if m.sum() < 15:
            continue
        z = float(np.median(xyz[m, 2]))
        z0 = z if z0 is None else z0
        iqr = np.subtract(*np.percentile(xyz[m, 2], [75, 25])) * 1000
        print(f"  {b:+.2f}..{b + 0.04:+.2f}  {int(m.sum()):5d}  {1000 * (z - z0):7.1f}  {iqr:5.1f}")


def main() -> int:
    if not DATA.is_dir():
        print(f"{DATA} is absent")
        return 0
    cloud = read(DATA / "0001_cloud.pcd")
    reading = read_imu(DATA / "0001_imu.txt")
    print(AUTHORS)
    floor, _ = level_cloud(cloud, None, up_hint="auto")
    imu, _ = level_with_imu(cloud, reading)
    for name, levelled in (("floor", floor), ("imu", imu)):
        stair, up = _measured(levelled)
        if stair is None:
            print(f"{name:<14} no stair")
            continue
        _line(name, stair, up)
        if name != "imu":
            continue
        rot = rotation_between(up, [0.0, 0.0, 1.0])
        treads = levelled.with_xyz((levelled.xyz - levelled.offset) @ rot.T + levelled.offset)
        on_treads, up2 = _measured(treads)
        _line("imu + treads", on_treads, up2)
        f, g = stair.flights[0], on_treads.flights[0]
        _profile("IMU's frame", imu.xyz - imu.offset, np.asarray(f.start) - imu.offset, f.direction)
        _profile("treads' frame", treads.xyz - treads.offset, np.asarray(g.start) - treads.offset, g.direction)
    return 0


if __name__ == "__main__":
    sys.exit(main())
