"""``scan2ifc info SCAN``: point count, bounds, fields and density of a point-cloud file."""

from __future__ import annotations

import json

NAME = "info"
HELP = "show a point cloud's point count, bounds, fields and density (without reading it all)"


def add_arguments(parser) -> None:
    from ..io.options import add_read_arguments

    parser.add_argument("scan", metavar="SCAN", help="point-cloud file (.ply .las .laz .e57 .pcd .xyz .txt .csv .pts .asc)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--seed", type=int, default=0, help="seed of the density sample (default 0)")
    add_read_arguments(parser, memory=False)  # info streams: no memory budget to set


def run(args) -> int:
    from ..io import info
    from ..io.options import read_kwargs

    summary = info(args.scan, seed=args.seed, **read_kwargs(args))
    if args.json:
        print(json.dumps(summary.to_dict(), indent=2))
    else:
        print(summary.summary())
    return 0
