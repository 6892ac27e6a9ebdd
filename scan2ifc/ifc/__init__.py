"""IFC output: the only package of scan2ifc that imports ifcopenshell.

    from scan2ifc.ifc import write_ifc, build_ifc
    write_ifc([model], "stair.ifc", guid_seed="scan.ply")

See :mod:`scan2ifc.ifc.writer` for what the file holds.
"""

from __future__ import annotations

from .writer import SCHEMAS, build_ifc, flight_profile, write_ifc  # noqa: F401

__all__ = ["build_ifc", "write_ifc", "flight_profile", "SCHEMAS"]
