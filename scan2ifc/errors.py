"""Exception hierarchy of scan2ifc.

Library code raises these; only :func:`scan2ifc.cli.main` turns them into a
one-line message and an exit code. Messages name the file and the problem and,
where possible, suggest the fix.
"""

from __future__ import annotations

import signal


class Scan2IfcError(Exception):
    """Base class of every error scan2ifc raises on purpose."""

    #: exit code the CLI uses for this kind of error
    exit_code = 2


class ReadError(Scan2IfcError):
    """A point cloud, model or IFC file could not be read (missing, corrupt, empty, unsupported)."""


class WriteError(Scan2IfcError):
    """An output file could not be written."""


class ParameterError(Scan2IfcError, ValueError):
    """A parameter given at a public boundary is out of its valid range.

    Messages follow one format: "The 'radius' parameter of compute_features must
    be a float in (0, inf). Got -0.1 instead."
    """


class ModelError(Scan2IfcError):
    """A classifier model file is unsafe, tampered with, or does not match the features."""


class ExtractionError(Scan2IfcError):
    """Stair parameters could not be measured from the points."""


class NoStairFound(ExtractionError):
    """The scan holds no staircase the pipeline could find."""

    exit_code = 3


def check_param(ok: bool, name: str, func: str, expected: str, got) -> None:
    """Raise :class:`ParameterError` in the project's one message format unless ``ok``."""
    if not ok:
        raise ParameterError(
            f"The {name!r} parameter of {func} must be {expected}. Got {got!r} instead."
        )


class Terminated(KeyboardInterrupt):
    """The process was asked to stop (SIGTERM, SIGHUP): unwinds like Ctrl-C, removing temporary files."""

    def __init__(self, signum: int):

        self.signum = int(signum)
        try:
            name = signal.Signals(self.signum).name
        except ValueError:  # pragma: no cover
            name = f"signal {self.signum}"
        super().__init__(f"terminated by {name}; temporary files removed")
