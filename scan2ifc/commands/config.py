"""``scan2ifc config --print``: the pipeline's settings, one TOML section per stage."""

from __future__ import annotations

NAME = "config"
HELP = "print the default pipeline configuration (or a pipeline.toml merged over it)"


def add_arguments(parser) -> None:
    parser.add_argument("--print", action="store_true", dest="print_", help="print the configuration as TOML")
    parser.add_argument("--config", help="a pipeline.toml to merge over the defaults (validated)")


def run(args) -> int:
    from ..pipeline import config_to_toml, load_config

    print(config_to_toml(load_config(args.config)))
    return 0
