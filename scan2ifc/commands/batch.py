"""``scan2ifc batch DIR|GLOB... -o OUTDIR``: many scans on Dask."""

from __future__ import annotations

NAME = "batch"
HELP = "process many scans on Dask (a local cluster, or --scheduler tcp://host:port)"


def add_arguments(parser) -> None:
    from ..io.units import UNIT_CHOICES

    parser.add_argument("inputs", nargs="+", help="folders, scan files or glob patterns")
    parser.add_argument("-o", "--output", required=True, help="output folder (IFC per scan, summary.csv/json)")
    parser.add_argument("--scheduler", help="address of an existing Dask scheduler, e.g. tcp://10.0.0.5:8786")
    parser.add_argument("--workers", type=int, help="worker processes of the local cluster (default: CPU count)")
    parser.add_argument("--memory-limit", default="auto", help="memory limit per local worker, e.g. 6GB")
    parser.add_argument("--config", help="pipeline.toml applied to every scan")
    parser.add_argument("--xlsx", action="store_true", help="also write the Excel sheet per scan")
    parser.add_argument("--dyn", action="store_true", help="also write the Dynamo graph (and its Excel sheet) per scan")
    parser.add_argument("--report", action="store_true", help="also write the HTML report per scan")
    parser.add_argument("--no-resume", action="store_true", help="reprocess scans already complete in the output folder")
    parser.add_argument("--units", choices=UNIT_CHOICES,
                        help="unit of every scan's coordinates (default auto: over 1000 units across is mm or cm)")


def run(args) -> int:
    from ..batch import run_batch

    s = run_batch(
        args.inputs, args.output, scheduler=args.scheduler, workers=args.workers, memory_limit=args.memory_limit,
        config=args.config, xlsx=args.xlsx, dyn=args.dyn, report=args.report, resume=not args.no_resume,
        units=args.units,
    )
    ok = sum(r["status"] == "ok" for r in s.rows)
    if not args.quiet:
        for r in s.rows:
            extra = f" {r.get('error')}" if r.get("error") else ""
            print(f"{r['status']:>9}  {r['scan']}{' (skipped, complete)' if r.get('skipped') else ''}{extra}")
        print(f"{len(s.rows)} scans: {ok} ok, {s.failed} failed, {s.skipped} skipped, {s.seconds:.1f} s on {s.workers} worker(s); {s.files['csv']}")
    return 1 if s.failed else 0
