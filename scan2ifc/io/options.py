"""Command-line options for reading point clouds, shared by every subcommand that reads one.

    >>> import argparse
    >>> from scan2ifc.io.options import add_read_arguments, read_kwargs
    >>> p = argparse.ArgumentParser()
    >>> add_read_arguments(p)
    >>> read_kwargs(p.parse_args(["--columns", "x,y,z,_,intensity", "--max-memory", "4G"]))
    {'columns': 'x,y,z,_,intensity', 'max_memory_bytes': 4294967296}
"""

from __future__ import annotations

import argparse

from ._common import parse_bytes


def _size(text: str) -> int:
    try:
        return parse_bytes(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _rows(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text!r}")
    return value


def add_read_arguments(parser: argparse.ArgumentParser, memory: bool = True, units: bool = False) -> None:
    """Add ``--columns``, ``--delimiter``, ``--skip-rows``, (``memory``) ``--max-memory`` and (``units``)
    ``--units`` to ``parser``."""
    g = parser.add_argument_group("reading the point cloud")
    if units:
        from .units import UNIT_CHOICES

        g.add_argument("--units", choices=UNIT_CHOICES, default="auto", dest="read_units",
                       help="unit of the scan's coordinates (default auto: a scan over 1000 units across is read "
                            "as mm or cm, with a warning; feet and inches must be given)")
    g.add_argument(
        "--columns", metavar="NAMES",
        help="text files: name every column in order, e.g. 'x,y,z,r,g,b,intensity,label' ('_' skips one); "
        "overrides the header",
    )
    g.add_argument(
        "--delimiter", choices=("space", "tab", "comma", "semicolon"),
        help="text files: column separator (detected by default)",
    )
    g.add_argument("--skip-rows", type=_rows, metavar="N", help="text files: lines to skip at the start")
    if not memory:
        return
    g.add_argument(
        "--max-memory", type=_size, metavar="SIZE", dest="max_memory_bytes",
        help="refuse scans needing more memory than this, e.g. 8G (default: 60%% of the available memory)",
    )


def read_kwargs(args: argparse.Namespace) -> dict:
    """The keyword arguments of :func:`scan2ifc.io.read` the user set on the command line."""
    out = {}
    for name in ("columns", "delimiter", "skip_rows", "max_memory_bytes"):
        value = getattr(args, name, None)
        if value is not None:
            out[name] = value
    if getattr(args, "read_units", None) is not None:
        out["units"] = args.read_units
    return out
