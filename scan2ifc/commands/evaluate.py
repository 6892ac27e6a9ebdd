"""``scan2ifc evaluate RESULT --truth TRUTH``: the deviation table of the thesis's Table 12."""

from __future__ import annotations

import argparse
import json

from ..atomic import write_text

NAME = "evaluate"
HELP = "compare a result (IFC or parameters JSON) with a simulator truth or tape measurements"


EPILOG = """\
measured.csv holds tape measurements, one row per flight, in metres ('#' starts a comment):

  stair,flight,width,riser_height,going
  1,a,1.91,0.150,0.300
  1,b,1.86,,0.300

stair: the staircase's number in RESULT (1, 2, ...) or its name; flight: a, b, c ... or
1, 2, 3 ... bottom to top; a blank cell is not measured. A truth.json (from
'scan2ifc simulate --truth') is matched by position instead.
"""


def add_arguments(parser) -> None:

    parser.epilog = EPILOG
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument("result", help="the pipeline's result: RESULT.ifc, or params.json (list of StairParameters or {'stairs': [...]})")
    parser.add_argument(
        "--truth", required=True,
        help="truth.json from the simulator ({'stairs': [...]}) or measured.csv with columns stair,flight,width,riser_height,going (metres)",
    )
    parser.add_argument("--json", dest="json_out", help="also write the table as JSON")
    parser.add_argument("--max-distance", type=float, default=3.0, help="metres; farther staircases/flights stay unmatched (default 3)")
    parser.add_argument(
        "--max-error", type=float,
        help="metres; exit 1 when the mean error is larger, a flight of the truth is missing or a riser count differs (for CI)",
    )


def run(args) -> int:

    from ..outputs import check_outputs
    from ..report import evaluate, read_stairs, read_truth_or_measurements

    check_outputs([args.result, args.truth], [("--json", args.json_out)])
    table = evaluate(read_stairs(args.result), read_truth_or_measurements(args.truth), max_distance=args.max_distance)
    print(table.to_text())
    if args.json_out:
        write_text(args.json_out, json.dumps(table.to_dict(), indent=2, allow_nan=False, default=str) + "\n")
    if args.max_error is not None:
        if not table.rows or table.mean_error > args.max_error or table.unmatched_truth or table.riser_count_errors:
            return 1
    return 0
