"""scan2ifc: from a laser scan of a building interior to a parametric IFC staircase.

The short public surface::

    import scan2ifc
    cloud = scan2ifc.read("scan.ply")          # PointCloud
    result = scan2ifc.run_pipeline("scan.ply", "stair.ifc")

Each stage is also usable on its own from its subpackage (``scan2ifc.io``,
``scan2ifc.features``, ``scan2ifc.classify``, ``scan2ifc.stairs``,
``scan2ifc.ifc``, ``scan2ifc.rules``, ``scan2ifc.export``, ``scan2ifc.synth``).
"""

from __future__ import annotations

import logging

from . import _jit
from ._version import __version__  # noqa: F401

_jit.configure()  # before any module of ours imports numba: the kernels' cache is per user

from .errors import (  # noqa: F401
    ExtractionError,
    ModelError,
    NoStairFound,
    ParameterError,
    ReadError,
    Scan2IfcError,
    WriteError,
)
from .types import (  # noqa: F401
    Classification,
    FeatureTable,
    Flight,
    FlightModel,
    Landing,
    LandingModel,
    Measured,
    PointCloud,
    StairModel,
    StairParameters,
)

logging.getLogger(__name__).addHandler(logging.NullHandler())


def read(path, **kwargs):
    """Read a point cloud file; see :func:`scan2ifc.io.read`."""
    from .io import read as _read

    return _read(path, **kwargs)


def write(cloud, path, **kwargs):
    """Write a point cloud file; see :func:`scan2ifc.io.write`."""
    from .io import write as _write

    return _write(cloud, path, **kwargs)


def run_pipeline(*args, **kwargs):
    """Scan to IFC in one call; see :func:`scan2ifc.pipeline.run_pipeline`."""
    from .pipeline import run_pipeline as _run

    return _run(*args, **kwargs)
