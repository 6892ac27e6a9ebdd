"""``scan2ifc extract SCAN -o params.json``: measure the staircases of a labelled scan."""

from __future__ import annotations

from ..errors import NoStairFound

NAME = "extract"
HELP = "measure every staircase of a labelled scan (its 'label' field) and write the parameters as JSON"


def add_arguments(parser) -> None:
    from ..io.options import add_read_arguments

    parser.add_argument("scan", metavar="SCAN", help="a point cloud with a per-point 'label' field (e.g. labelled.ply)")
    parser.add_argument("-o", "--output", required=True, metavar="PARAMS.json", help="where to write the parameters")
    parser.add_argument("--method", choices=("planes", "thesis"), default="planes",
                        help="planes: per-step plane fits (default); thesis: the thesis's grid/min-max baseline")
    parser.add_argument("--unlabelled", action="store_true",
                        help="the scan has no labels (a raw RGB-D frame): level it on its floor and look for "
                             "tread chains among all points")
    add_read_arguments(parser, units=True)


def run(args) -> int:
    from ..outputs import check_outputs
    from ..stairs import write_stair_parameters

    check_outputs([args.scan], [("-o", args.output)])
    try:
        stairs = write_stair_parameters(args.scan, args.output, method=args.method, unlabelled=args.unlabelled,
                                        read_options=_read_options(args))
    except NoStairFound as exc:
        raise NoStairFound(f"{exc}{_unit_hint(args)}") from None
    for s in stairs:
        flights = ", ".join(f"{f.risers} x {f.riser_height.value * 1000:.1f} mm / going {f.going.value * 1000:.0f} mm"
                            for f in s.flights)
        print(f"{s.name}: {s.stair_type} ({s.turn}), {flights}, width {s.flights[0].width.value:.3f} m")
    return 0


def _unit_hint(args) -> str:
    """The unit hint for "no staircase found", from the scan's bounds (read again: only on that failure)."""
    from ..io import read
    from ..io.units import unit_hint

    try:
        return unit_hint(read(args.scan, **_read_options(args)))
    except Exception:  # the hint is a courtesy; the failure it explains stands
        return ""


def _read_options(args) -> dict:
    from ..io.options import read_kwargs

    return read_kwargs(args)
