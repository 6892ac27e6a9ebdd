"""``scan2ifc evaluate RESULT --truth TRUTH``: the deviation table of the thesis's Table 12."""

from __future__ import annotations

NAME = "evaluate"
HELP = "compare a result (IFC or parameters JSON) with a simulator truth or tape measurements"


def add_arguments(parser) -> None:
    parser.add_argument("result", help="the pipeline's result: RESULT.ifc, or params.json (list of StairParameters or {'stairs': [...]})")
    parser.add_argument(
        "--truth", required=True,
        help="truth.json from the simulator ({'stairs': [...]}) or measured.csv with columns stair,flight,width,riser_height,going (metres)",
    )
    parser.add_argument("--json", dest="json_out", help="also write the table as JSON")
    parser.add_argument("--max-distance", type=float, default=3.0, help="metres; farther staircases/flights stay unmatched (default 3)")


def run(args) -> int:
    import json

    from ..atomic import write_text
    from ..report import evaluate, read_stairs, read_truth_or_measurements

    table = evaluate(read_stairs(args.result), read_truth_or_measurements(args.truth), max_distance=args.max_distance)
    print(table.to_text())
    if args.json_out:
        write_text(args.json_out, json.dumps(table.to_dict(), indent=2, allow_nan=False, default=str) + "\n")
    return 0
