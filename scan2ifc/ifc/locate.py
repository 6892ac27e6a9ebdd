"""Where a stair's elements are in an IFC file: their GlobalIds and world bounding boxes.

What a BCF issue needs of the model it is about (see :mod:`scan2ifc.export.bcf`):
which element a rule result concerns (the ``IfcStair`` for a whole-stair rule,
the ``IfcStairFlight`` for a rule on one flight) and where it is, to aim a
viewpoint's camera at it. Boxes are axis-aligned, in the file's world
(engineering) coordinates in metres, as BCF viewpoints expect them.

>>> targets = stair_targets("stair.ifc")                      # doctest: +SKIP
>>> targets[0].flights[0]           # GlobalId of the first flight of the first stair
>>> element_boxes("stair.ifc", [targets[0].global_id])
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .read import _open, _parts, _tessellate

Box = tuple[tuple[float, float, float], tuple[float, float, float]]


@dataclass(frozen=True)
class StairTarget:
    """One ``IfcStair`` (or lone ``IfcStairFlight``): its GlobalId, name and its flights' GlobalIds.

    flights : the flights' GlobalIds in the order the rules number them (0-based ``RuleResult.flight``).
    """

    global_id: str
    name: str
    flights: tuple[str, ...] = ()

    def element(self, flight: int | None) -> str:
        """GlobalId of the element a rule on ``flight`` (None: the whole stair) concerns."""
        if flight is not None and 0 <= flight < len(self.flights) and self.flights[flight]:
            return self.flights[flight]
        return self.global_id


def _index(flight) -> int | None:
    """``Scan2Ifc_StairFlight.Index`` (1-based) of one of our flights, or None."""
    import ifcopenshell.util.element as ue

    v = ue.get_pset(flight, "Scan2Ifc_StairFlight", "Index")
    return int(v) if isinstance(v, (int, float)) else None


def stair_targets(path: str | os.PathLike) -> list[StairTarget]:
    """Every ``IfcStair`` of a file written by scan2ifc, with its flights by their ``Index``.

    Flights without our ``Scan2Ifc_StairFlight.Index`` keep the file's aggregation order.
    For a third-party file prefer the check's own records (``StairCheck.stair.flights``),
    whose flight order is the one its rule results use.
    """
    f = _open(path)
    out = []
    for stair in f.by_type("IfcStair"):
        flights = [p for p in _parts(stair) if p.is_a("IfcStairFlight")]
        keyed = [(_index(fl), k, fl) for k, fl in enumerate(flights)]
        keyed.sort(key=lambda t: (t[0] if t[0] is not None else 1 << 30, t[1]))
        out.append(StairTarget(str(stair.GlobalId), str(stair.Name or ""), tuple(str(fl.GlobalId) for *_, fl in keyed)))
    return out


def project_global_id(path: str | os.PathLike) -> str:
    """GlobalId of the file's ``IfcProject`` ("" when it has none)."""
    projects = _open(path).by_type("IfcProject")
    return str(projects[0].GlobalId) if projects else ""


def element_boxes(path: str | os.PathLike, guids: Iterable[str]) -> dict[str, Box]:
    """World bounding boxes (metres) of the elements with these GlobalIds.

    An element's box covers its own body and those of the parts it aggregates
    (our ``IfcStair`` has no body of its own: its flights, landings and railings
    make it). Elements with no geometry, and GlobalIds not in the file, are left out.
    """
    import ifcopenshell.geom

    f = _open(path)
    settings = ifcopenshell.geom.settings()
    settings.set("use-world-coords", True)
    cache: dict[int, np.ndarray | None] = {}

    def points(el) -> list[np.ndarray]:
        if el.id() not in cache:
            tris = _tessellate(f, el, settings) if getattr(el, "Representation", None) is not None else None
            cache[el.id()] = None if tris is None else tris.reshape(-1, 3)
        own = [cache[el.id()]] if cache[el.id()] is not None else []
        for part in _parts(el):
            own += points(part)
        return own

    boxes: dict[str, Box] = {}
    for gid in dict.fromkeys(guids):
        try:
            el = f.by_guid(gid)
        except RuntimeError:
            continue
        pts = points(el)
        if pts:
            a = np.concatenate(pts)
            boxes[gid] = (tuple(float(v) for v in a.min(0)), tuple(float(v) for v in a.max(0)))
    return boxes
