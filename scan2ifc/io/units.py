"""The unit of a scan's coordinates: read every scan in metres, whatever the file holds.

Building interiors have a plausible size: a scan over 1000 units across is in
millimetres (or centimetres), and ``units="auto"`` reads it so, with a warning.
Feet and inches cannot be told from the extent alone; where no staircase is
found, :func:`unit_hint` says when the scale looks wrong.
"""

from __future__ import annotations

import logging

import numpy as np

from ..errors import ParameterError
from ..types import PointCloud

log = logging.getLogger(__name__)

UNIT_SCALE = {"m": 1.0, "cm": 0.01, "mm": 0.001, "ft": 0.3048, "in": 0.0254}
#: the choices of every command's --units
UNIT_CHOICES = ("auto", *UNIT_SCALE)

# a scan in metres that is taller than this, or wider than _WIDE, is unusual for a stairwell (four
# storeys, a whole floor plate); in feet an ordinary two-storey stairwell is 20-30 units tall
_TALL = 12.0
_WIDE = 60.0
_SMALL = 1.0


def convert_units(cloud: PointCloud, units: str = "auto") -> tuple[PointCloud, float]:
    """Scale a cloud to metres; return it with the factor applied.

    ``auto`` trusts metres unless the extent is implausible for a building
    interior scan: over 1000 units across means millimetres (or centimetres
    when the millimetre reading would be under 5 m). Feet cannot be told from
    the extent alone: pass ``units="ft"``; the pipeline warns afterwards when the
    measured risers look like feet.
    """
    if units not in UNIT_SCALE and units != "auto":
        raise ParameterError(
            f"The 'units' parameter of convert_units must be one of auto, {', '.join(UNIT_SCALE)}. Got {units!r} instead."
        )
    if units == "auto":
        extent = float(np.max(np.ptp(cloud.xyz, axis=0))) if len(cloud) else 0.0
        if extent > 1000.0:
            units = "mm" if extent / 1000.0 >= 5.0 else "cm"
            log.warning(
                "%s: the scan is %.0f units across, implausible in metres for a building interior; "
                "reading it as %s (use --units to override)", cloud.source or "scan", extent, units,
            )
        else:
            units = "m"
    scale = UNIT_SCALE[units]
    if scale == 1.0:
        return cloud, 1.0
    return PointCloud(cloud.xyz * scale, cloud.attributes, np.round(cloud.offset * scale), cloud.source), scale


def unit_hint(cloud: PointCloud | None, scale: float = 1.0) -> str:
    """A hint to append to "no staircase found" when the scan's size in metres looks wrong ('' when it looks right).

    ``scale`` is the factor already applied (1.0: the coordinates were taken as metres).
    """
    if cloud is None or not len(cloud) or scale != 1.0:
        return ""
    ext = np.ptp(cloud.xyz, axis=0)
    if ext[2] > _TALL or max(ext[0], ext[1]) > _WIDE or max(ext) < _SMALL:
        dims = " x ".join(f"{v:.3g}" for v in ext)
        return (f"; the scan is {dims} units, an unusual size in metres: if its coordinates are in another unit, "
                "pass --units ft, in, cm or mm")
    return ""
