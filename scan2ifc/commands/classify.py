"""``scan2ifc classify SCAN -o LABELLED.ply``: label every point of a scan."""

from __future__ import annotations

NAME = "classify"
HELP = "label every point of a scan (wall, ceiling, floor, furniture, stair, column, railing)"


def add_arguments(parser) -> None:
    from ..io.options import add_read_arguments

    parser.add_argument("scan", help="point cloud: PLY, LAS/LAZ, E57, PCD, XYZ/TXT/CSV/PTS")
    parser.add_argument("-o", "--output", required=True, help="labelled cloud to write (integer 'label' field; coordinates in metres)")
    parser.add_argument("--model", help="classifier model file (default: the shipped model)")
    parser.add_argument("--proba", action="store_true", help="also write every class probability (proba_<class>)")
    parser.add_argument("--voxel", type=float, dest="voxel_size", help="base voxel size in metres (default: the model's)")
    smooth = parser.add_mutually_exclusive_group()
    smooth.add_argument("--smooth", action="store_true", default=None,
                        help="average class probabilities over the model's radius (10 cm if it has none) first")
    smooth.add_argument("--no-smooth", action="store_false", dest="smooth",
                        help="take each representative's own most probable class (default: as the model was scored)")
    add_read_arguments(parser, units=True)


def run(args) -> int:
    import numpy as np

    from ..classify import classify_file
    from ..classify.metrics import _name
    from ..io.options import read_kwargs
    from ..outputs import check_outputs
    from ..resources import check_classify_memory

    check_outputs([args.scan, args.model], [("-o", args.output)])
    check_classify_memory(args.scan, read_kwargs(args), voxel_size=args.voxel_size)
    result = classify_file(args.scan, args.output, model=args.model, proba=args.proba, voxel_size=args.voxel_size,
                           smooth=args.smooth, read_options=read_kwargs(args))
    if not args.quiet:
        codes, counts = np.unique(result.labels, return_counts=True)
        print(f"{args.output}: {len(result.labels)} points; " +
              ", ".join(f"{_name(int(c))} {n}" for c, n in zip(codes, counts)))
    return 0
