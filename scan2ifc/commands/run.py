"""``scan2ifc [run] SCAN -o OUT.ifc``: the whole pipeline."""

from __future__ import annotations

from pathlib import Path

NAME = "run"
HELP = "scan to IFC: read, level, classify, extract, fit, check and write (the default command)"


def add_arguments(parser) -> None:
    from ..io.options import add_read_arguments
    from ..io.units import UNIT_CHOICES

    parser.add_argument("scan", help="point cloud: PLY, LAS/LAZ, E57, PCD, XYZ/TXT/CSV/PTS")
    parser.add_argument("-o", "--output", required=True, help="IFC file to write")
    parser.add_argument("--xlsx", help="also write the Excel parameter sheet (for Revit/Dynamo)")
    parser.add_argument("--dyn", help="also write the Dynamo graph that reads the Excel sheet")
    parser.add_argument("--json", dest="json_path", help="also write the measured parameters as JSON")
    parser.add_argument("--report", help="also write an HTML report with figures")
    parser.add_argument("--bcf", help="also write the failing and indeterminate checks as BCF issues (.bcfzip)")
    parser.add_argument("--into", metavar="MODEL.ifc",
                        help="add the stairs to this IFC2X3 / IFC4 model (written to -o; the model itself is not changed)")
    parser.add_argument("--deviation", help="also write the stair points with their signed distance to the model "
                        "(a 'deviation' scalar field, metres, outside +): .laz, .las, .ply, ...")
    parser.add_argument("--report-timings", action="store_true",
                        help="put the run time of each stage into the report (it then differs from run to run)")
    parser.add_argument("--model", help="classifier model file (default: the shipped model)")
    parser.add_argument("--template", help="force a stair template (name or file)")
    parser.add_argument("--config", help="pipeline.toml with per-stage settings (see 'scan2ifc config --print')")
    parser.add_argument("--code", action="append", dest="codes", help="stair-code rule set to check (repeatable)")
    parser.add_argument("--units", choices=UNIT_CHOICES,
                        help="unit of the scan's coordinates (default auto: over 1000 units across is mm or cm)")
    parser.add_argument("--seed", type=int, help="seed for everything random (default 0)")
    parser.add_argument("--material", choices=["auto", "concrete", "steel", "timber"],
                        help="the stair's material in the IFC (default auto: concrete on a waist slab, steel "
                             "for stringers with open risers; the [ifc] material setting)")
    parser.add_argument("--imu", metavar="IMU.txt",
                        help="a depth frame's IMU reading (e.g. 0001_imu.txt: a header line, then Euler, Acc, ... "
                             "values): its gravity levels the frame (the stair's own treads then refine it)")
    parser.add_argument("--imu-axes", choices=("auto", "camera", "x-down"), default="auto",
                        help="the frame's axes for --imu: camera (x right, y down, z forward), x-down (already "
                             "turned by the IMU, as the stair-perception tool writes them); default auto")
    add_read_arguments(parser)


def outputs(args) -> list[tuple[str, object]]:
    """Every file this run writes, by the option that names it (other outputs are added here)."""

    implied = Path(args.dyn).with_suffix(".xlsx") if args.dyn and not args.xlsx else None
    return [("-o", args.output), ("--json", args.json_path), ("--xlsx", args.xlsx), ("--dyn", args.dyn),
            ("the --dyn's sheet", implied), ("--report", args.report), ("--bcf", args.bcf),
            ("--deviation", args.deviation)]


def inputs(args) -> list:
    """Every file this run reads."""

    template = args.template if args.template and Path(args.template).is_file() else None
    return [args.scan, args.config, args.model, template, args.into, args.imu]


def run(args) -> int:
    from ..io.options import read_kwargs
    from ..outputs import check_outputs
    from ..pipeline import run_pipeline, summary_lines

    config = args.config
    if args.material:  # one [ifc] setting over the configuration
        from ..pipeline import load_config

        config = load_config(config, {"ifc": {"material": args.material}})
    check_outputs(inputs(args), outputs(args))
    scan = args.scan
    if args.imu:
        scan, config = _imu_levelled(args, config)
    result = run_pipeline(
        scan,
        args.output,
        config=config,
        model=args.model,
        template=args.template,
        codes=args.codes,
        units=args.units,
        seed=args.seed,
        xlsx=args.xlsx,
        dyn=args.dyn,
        json_path=args.json_path,
        report=args.report,
        deviation=args.deviation,
        read_options=read_kwargs(args),
        bcf=args.bcf,
        into=args.into,
        report_timings=args.report_timings,
    )
    if not args.quiet:
        print("\n".join(summary_lines(result)))
    failed = any(
        (getattr(r, "status", None) or r.get("status")) == "fail" for checks in result.checks for r in checks
    )
    # the model is written either way; a failing code check is information, not a crash
    return 0 if not failed or not args.codes else 1


def _imu_levelled(args, config):
    """The scan, read, and the configuration with the IMU's up as the levelling's hint."""
    from ..io import read
    from ..io.imu import read_imu
    from ..io.options import read_kwargs
    from ..pipeline import load_config
    from ..stairs.level import imu_up

    cloud = read(args.scan, **read_kwargs(args))
    up, _ = imu_up(cloud, read_imu(args.imu), args.imu_axes)
    if not isinstance(config, dict):  # a pipeline.toml or none: its settings, with the IMU's over them
        config = load_config(config, None)
    # (the IMU's up as it is: an unlabelled frame's stair is then measured in its own treads' frame anyway,
    # and a refinement on every horizontal surface of a cluttered frame can move it off the stair's)
    config["level"]["up_hint"] = [float(v) for v in up]
    config["level"]["refine"] = False
    return cloud, config
