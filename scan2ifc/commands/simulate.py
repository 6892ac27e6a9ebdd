"""``scan2ifc simulate``: a synthetic scan of a stairwell scene with its truth."""

from __future__ import annotations

import math

from ..atomic import staged

NAME = "simulate"
HELP = "make a synthetic laser scan of a stairwell scene (PLY) and its ground-truth stair parameters (JSON)"

_TYPES = ("straight", "two_straight", "quarter_turn", "half_turn", "two_quarter_turn",
          "three_quarter_turn", "none", "random")


def add_arguments(parser) -> None:
    parser.add_argument("--type", dest="stair_type", default="half_turn", choices=_TYPES, help="staircase type")
    parser.add_argument("--turn", choices=["left", "right"], help="turn direction walking up (default random)")
    parser.add_argument("--seed", type=int, default=7, help="seed of the scene and the scan (default 7)")
    parser.add_argument("-o", "--output", required=True, help="point cloud to write (PLY, or any format scan2ifc writes)")
    parser.add_argument("--truth", help="ground-truth JSON to write")
    parser.add_argument("--stations", type=int, help="number of scanner stations (default: the mode's default)")
    parser.add_argument("--noise", type=float, default=0.003, help="range noise, 1 sigma, metres (default 0.003)")
    parser.add_argument("--points", type=float, default=2e6, help="target number of points (default 2e6)")
    parser.add_argument("--mode", choices=["tls", "mobile", "rgbd", "rough", "elevation"], default="tls",
                        help="scanner kind (default tls); rough: a one- or two-station survey with people, a data gap, "
                             "strays and mixed pixels; elevation: a 2.5D elevation map, one height per 2 cm cell")
    parser.add_argument("--camera", choices=["foot"], help="with --mode rgbd: the depth camera at the first flight's foot, "
                                                         "looking up it (default: in front of the stair)")
    parser.add_argument("--variety", action="store_true",
                        help="stair styles drawn widely: flights against or 2-8 cm off their walls, wall handrails, "
                             "concrete / steel-stringer / stone / wood")
    parser.add_argument("--two-stairs", action="store_true", help="a second stairwell across the corridor")
    parser.add_argument("--offset", type=float, nargs=3, metavar=("X", "Y", "Z"), help="world offset (default random)")
    parser.add_argument("--rotation", type=float, help="rotation about z, degrees (default random)")


def run(args) -> int:

    from ..outputs import check_outputs
    from ..synth import simulate, write_scan, write_truth

    check_outputs([], [("-o", args.output), ("--truth", args.truth)])
    scan = simulate(
        args.stair_type, args.turn, args.seed, n_points=int(args.points), stations=args.stations,
        noise=args.noise, mode=args.mode, two_stairs=args.two_stairs, offset=args.offset,
        rotation=None if args.rotation is None else math.radians(args.rotation), camera=args.camera,
        **({"variety": True} if args.variety else {}),
    )
    with staged():  # the scan and its truth appear together
        write_scan(scan.cloud, args.output)
        if args.truth:
            write_truth(scan.truth, args.truth)
    print(f"{args.output}: {len(scan.cloud)} points, {len(scan.truth['stairs'])} staircase(s)")
    return 0
