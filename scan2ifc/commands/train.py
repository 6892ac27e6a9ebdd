"""``scan2ifc train LABELLED... -o MODEL.npz``: train a point classifier on labelled clouds."""

from __future__ import annotations

from pathlib import Path

from ..atomic import staged

NAME = "train"
HELP = "train a point classifier on labelled clouds; print and save held-out metrics"


def add_arguments(parser) -> None:
    from ..io.options import add_read_arguments

    parser.add_argument("clouds", nargs="+", metavar="LABELLED", help="labelled point clouds, one scene each")
    parser.add_argument("-o", "--output", required=True, help="model file to write (.npz)")
    parser.add_argument("--label-field", default="label", help="the field holding class codes (default: label)")
    parser.add_argument("--label-map", help="recode labels, e.g. '1:11,2:55' (11 wall, 22 ceiling, 33 floor, "
                        "44 furniture, 55 stair, 66 column, 77 railing); other codes are ignored")
    parser.add_argument("--split", choices=("scene", "points"), default="scene",
                        help="hold out whole scenes (default, honest) or 20%% of the points (the thesis)")
    parser.add_argument("--test-size", type=float, default=0.2, help="held-out fraction (default 0.2)")
    parser.add_argument("--estimator", choices=("random_forest", "decision_tree", "gradient_boosting"),
                        default="random_forest")
    parser.add_argument("--trees", type=int, default=40, help="trees / boosting iterations (default 40)")
    parser.add_argument("--max-depth", type=int, default=20, help="tree depth limit (default 20)")
    parser.add_argument("--report", help="metrics JSON (default: MODEL.metrics.json)")
    parser.add_argument("--png", help="confusion-matrix PNG (default: MODEL.confusion.png)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the split and the trees (default 0)")
    add_read_arguments(parser, units=True)


def run(args) -> int:

    from ..classify import format_report, train_to_files
    from ..io.options import read_kwargs
    from ..outputs import check_outputs

    out = Path(args.output)
    stem = out.name[:-4] if out.name.endswith(".npz") else out.name  # the defaults of train_to_files
    check_outputs(args.clouds, [("-o", out), ("--report", args.report or out.with_name(stem + ".metrics.json")),
                                ("--png", args.png or out.with_name(stem + ".confusion.png"))])
    with staged():  # the model, its metrics and its figure appear together
        result = train_to_files(
            args.clouds, args.output, report=args.report, png=args.png, label_field=args.label_field,
            label_map=args.label_map, split=args.split, test_size=args.test_size, estimator=args.estimator,
            n_estimators=args.trees, max_depth=args.max_depth, random_state=args.seed,
            read_options=read_kwargs(args),
        )
    print(f"trained on {len(result.train_scenes)} scene(s), {result.n_train_rows} representatives; "
          f"held out: {', '.join(result.test_scenes) or '20% of the points'}")
    print(format_report(result.metrics))
    print("wrote " + ", ".join(result.metrics["files"].values()))
    return 0
