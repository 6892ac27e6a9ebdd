"""scan2ifc check FILE: stair-code checks of an IFC file (ours or anyone's) or a params JSON."""

from __future__ import annotations

import json
from pathlib import Path

from ..atomic import write_text
from ..errors import ReadError

NAME = "check"
HELP = "check the stairs of an IFC file or params JSON against stair codes (exit 0 pass, 1 a rule fails)"


def add_arguments(parser) -> None:
    from ..rules import DEFAULT_CODES, available_codes

    codes = [c for c in available_codes() if c != "model"]
    parser.add_argument("file", metavar="FILE", help="an .ifc file (IFC4 / IFC2X3) or a params .json")
    parser.add_argument("--code", action="append", metavar="CODE",
                        help=f"a code to check ({', '.join(codes)}, or a code .json); repeatable; "
                             f"default: {' '.join(DEFAULT_CODES)}")
    parser.add_argument("--json", metavar="OUT.json", help="write the report as JSON (lengths in metres)")
    parser.add_argument("--bcf", metavar="OUT.bcfzip", help="IFC: write the failing and indeterminate rules as BCF issues")
    parser.add_argument("--coverage", type=float, default=2.0,
                        help="coverage factor k: indeterminate when value +- k sigma straddles a limit (default 2)")
    parser.add_argument("--no-constraints", action="store_true", help="skip the model's own constraints")
    parser.add_argument("--all", action="store_true", help="list every result, not only the failures")
    parser.add_argument("--headroom", action="store_true",
                        help="IFC: measure each flight's headroom under the slabs, beams, ceilings and stairs above "
                             "(tessellates those elements of the whole model)")
    parser.add_argument("--no-stored", action="store_true", help="IFC: skip the constraints the file stores")
    parser.add_argument("--no-railings", action="store_true",
                        help="IFC: take the railings' stated heights without measuring their geometry (faster)")


def run(args) -> int:

    from ..outputs import check_outputs
    from ..rules import DEFAULT_CODES, render_table
    from ..rules.files import check_file

    if Path(args.file).is_dir():
        raise ReadError(f"{args.file}: is a directory; give an .ifc file or a params .json")
    check_outputs([args.file, *[c for c in (args.code or ()) if c.endswith(".json")]], [("--json", args.json), ("--bcf", args.bcf)])
    checks, report = check_file(args.file, args.code or DEFAULT_CODES, coverage=args.coverage,
                                constraints=not args.no_constraints, railings=not args.no_railings,
                                headroom=args.headroom, stored=not args.no_stored)
    for c in checks:
        flights = "; ".join(f"{f['risers']} x {f['riser_height'] * 1000:.1f} mm, going {f['going'] * 1000:.0f} mm, "
                            f"width {f['width'] * 1000:.0f} mm ({f['source']})" for f in c.flights)
        shown = c.results if args.all else [r for r in c.results if r.status != "pass"]
        gid = f" [{c.global_id}]" if c.global_id else ""
        print(render_table(shown, title=f"{c.name}{gid}: {flights}", width=0 if args.all else 110, totals=c.results))
        print()
    s = report["summary"]
    print(f"{report['status'].upper()}: {len(checks)} stair(s), {s['pass']} passed, {s['fail']} failed, "
          f"{s['indeterminate']} indeterminate")
    if args.json:
        write_text(args.json, json.dumps(report, indent=2))
    if args.bcf:
        from ..export.bcf import export_check_bcf

        export_check_bcf(args.bcf, args.file, checks)
    return 1 if report["status"] == "fail" else 0
