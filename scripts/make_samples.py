"""Regenerate the sample scans in samples/: clouds (LAZ), truth JSON and pictures.

    python scripts/make_samples.py [--out samples] [--points 600000]

Each sample is a simulated TLS scan (scan2ifc.synth.simulate) with a fixed
seed, so the files are reproducible.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from scan2ifc.atomic import atomic_path  # noqa: E402
from scan2ifc.constants import Label  # noqa: E402
from scan2ifc.synth import simulate, write_truth  # noqa: E402

#: name -> simulate() arguments
SAMPLES = {
    "straight": dict(stair_type="straight", seed=11, storey_height=3.0, width=1.2),
    # like TUM-F2: two flights, one landing
    "half_turn": dict(stair_type="half_turn", turn="left", seed=7, storey_height=3.6, width=1.3),
    # like TUM-F0: three flights, +x, -y, -x, two landings
    "two_quarter_turn": dict(stair_type="two_quarter_turn", turn="right", seed=5, storey_height=4.2, width=1.4),
    # two stairwells share the points: give it more (still under 10 MB)
    "two_stairs": dict(stair_type="half_turn", seed=21, two_stairs=True, second_stair_type="quarter_turn",
                       storey_height=3.3, n_points=1_000_000),
}

CLASS_COLORS = {
    int(Label.UNCLASSIFIED): "#000000", int(Label.WALL): "#b8b8b8", int(Label.CEILING): "#7fb3d5",
    int(Label.FLOOR): "#c8a165", int(Label.FURNITURE): "#2ca02c", int(Label.STAIR): "#d62728",
    int(Label.COLUMN): "#9467bd", int(Label.RAILING): "#ff7f0e",
}
CLASS_NAMES = {int(v): v.name.title() for v in Label}


def write_laz(cloud, path) -> None:
    """LAZ 1.4, point format 7: classification = label code, extra dims label and instance."""
    import laspy

    header = laspy.LasHeader(point_format=7, version="1.4")
    header.offsets = np.floor(cloud.xyz.min(axis=0))
    header.scales = np.array([0.0005, 0.0005, 0.0005])
    header.add_extra_dims([laspy.ExtraBytesParams(name="label", type=np.uint8),
                           laspy.ExtraBytesParams(name="instance", type=np.int32)])
    las = laspy.LasData(header)
    las.x, las.y, las.z = cloud.xyz[:, 0], cloud.xyz[:, 1], cloud.xyz[:, 2]
    a = cloud.attributes
    las.red, las.green, las.blue = (a["rgb"][:, i].astype(np.uint16) * 257 for i in range(3))
    las.intensity = np.round(a["intensity"] * 65535).astype(np.uint16)
    las.classification = a["label"]
    las.label = a["label"]
    las.instance = a["instance"]
    las.point_source_id = a["scan_index"].astype(np.uint16) + 1
    with atomic_path(path) as tmp:
        las.write(str(tmp))


def _building_frame(scan):
    xyz = scan.cloud.xyz - scan.cloud.offset
    a = -scan.scene.rotation
    c, s = np.cos(a), np.sin(a)
    return c * xyz[:, 0] - s * xyz[:, 1], s * xyz[:, 0] + c * xyz[:, 1], xyz[:, 2]


def plot_scan(scan, path, title: str = "") -> None:
    """Top view, side section and an oblique cut-away view coloured by class, and
    the cut-away in the scanner's RGB (matplotlib, Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cloud = scan.cloud
    x, y, z = _building_frame(scan)
    lab = cloud.attributes["label"]
    palette = np.zeros((256, 3))
    for k, hexcol in CLASS_COLORS.items():
        palette[k] = matplotlib.colors.to_rgb(hexcol)
    col = palette[lab]
    rng = np.random.default_rng(0)
    order = rng.permutation(len(x))
    fig, axes = plt.subplots(2, 2, figsize=(16, 13))
    ax = axes[0, 0]
    o = order[(lab != 22)[order]]
    ax.scatter(x[o], y[o], c=col[o], s=0.3, linewidths=0, rasterized=True)
    ax.set_title("top view (ceilings hidden)")
    ax.set_aspect("equal")
    ax = axes[0, 1]
    stair = np.isin(lab, [55, 77])
    yr = np.percentile(y[stair], [1, 99]) if stair.any() else np.percentile(y, [30, 70])
    sec = (y > yr[0] - 0.3) & (y < yr[1] + 0.3) & (lab != 11)
    o = order[sec[order]]
    ax.scatter(x[o], z[o], c=col[o], s=0.3, linewidths=0, rasterized=True)
    ax.set_title("side view (a slice through the stair, walls hidden)")
    ax.set_aspect("equal")
    # oblique cut-away: cut the building 1.3 m above the top storey's floor, look from the south-west
    elev = scan.truth["scene"]["storey_elevations"]
    cut = elev[1] - elev[0] + 1.3
    keep = (z < cut) & (lab != 22)
    az, el = np.radians(-35.0), np.radians(40.0)
    u = x * np.cos(az) + y * np.sin(az)
    depth = -x * np.sin(az) + y * np.cos(az)
    v = z * np.cos(el) + depth * np.sin(el)
    far_first = np.argsort(-(depth * np.cos(el) - z * np.sin(el))[keep], kind="stable")
    idx = np.flatnonzero(keep)[far_first]
    rgb = cloud.attributes["rgb"] / 255.0
    shade = 0.55 + 0.45 * np.clip(cloud.attributes["intensity"] / max(cloud.attributes["intensity"].max(), 1e-6), 0, 1)
    wall = lab[idx] == 11
    for ax, colours, name in ((axes[1, 0], col * shade[:, None], "by class"), (axes[1, 1], rgb, "scanner RGB")):
        # walls drawn faintly (x-ray) so the stair inside shows
        w_, o_ = idx[wall], idx[~wall]
        ax.scatter(u[w_], v[w_], c=colours[w_], s=0.35, linewidths=0, alpha=0.06, rasterized=True)
        ax.scatter(u[o_], v[o_], c=colours[o_], s=0.35, linewidths=0, rasterized=True)
        ax.set_title(f"cut-away view, 1.3 m above the upper floor ({name})")
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
    for ax in axes[0]:
        ax.set_xlabel("m")
    handles = [plt.Line2D([], [], marker="o", ls="", color=CLASS_COLORS[k], label=CLASS_NAMES[k])
               for k in sorted(CLASS_COLORS) if np.any(lab == k)]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), markerscale=1.5)
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.03, 1, 0.97))
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "samples"))
    ap.add_argument("--points", type=int, default=600_000)
    ap.add_argument("--only", nargs="*", default=None)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, kw in SAMPLES.items():
        if args.only and name not in args.only:
            continue
        t0 = time.perf_counter()
        kw = dict(kw)
        scan = simulate(n_points=kw.pop("n_points", args.points), **kw)
        write_laz(scan.cloud, out / f"{name}.laz")
        write_truth(scan.truth, out / f"{name}.truth.json")
        types = ", ".join(s["stair_type"] for s in scan.truth["stairs"])
        plot_scan(scan, out / f"{name}.png", f"{name}: {types} - {len(scan.cloud):,} points, "
                  f"{len(scan.truth['scene']['stations'])} stations")
        size = (out / f"{name}.laz").stat().st_size
        print(f"{name}: {len(scan.cloud)} points, {size / 1e6:.2f} MB, {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
