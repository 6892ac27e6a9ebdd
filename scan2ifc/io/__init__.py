"""Point-cloud files: ``read(path) -> PointCloud`` and ``write(cloud, path)``.

One module per format, chosen by the file's extension through a small
registry (:func:`register`, :func:`formats`)::

    >>> from scan2ifc import io
    >>> cloud = io.read("scan.ply")                       # doctest: +SKIP
    >>> io.write(cloud, "scan.laz")                       # doctest: +SKIP
    >>> io.read("scan.txt", columns="x,y,z,_,intensity")  # doctest: +SKIP

Formats: PLY (ascii, binary little/big endian), text (XYZ, TXT, CSV, PTS, ASC),
LAS/LAZ, E57, PCD (ascii, binary, binary_compressed). Every reader gives xyz
float64 with a rounded local origin in ``offset`` for float32 work, drops
points with non-finite coordinates (with a warning that counts them), and
raises :class:`scan2ifc.errors.ReadError` with one line ``"<path>: <problem>"``
for bad input. Writers go through a temporary file renamed into place, so a
failed write leaves no file behind.
"""

from __future__ import annotations

from .core import Format, formats, read, register, stream, supported_extensions, write
from .info import CloudInfo, info
from .units import UNIT_CHOICES, UNIT_SCALE, convert_units

__all__ = ["read", "write", "info", "CloudInfo", "stream", "formats", "register", "Format", "supported_extensions",
           "UNIT_CHOICES", "UNIT_SCALE", "convert_units"]
