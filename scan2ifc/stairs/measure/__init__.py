"""The "planes" method: a staircase measured from the planes of its treads,
one stage per module, frozen dataclasses between them.

Stages, in the order they run (:func:`.planes.measure_planes` drives them;
:func:`scan2ifc.stairs.extract_stairs` is the public entry)::

    settings.py    ExtractionSettings: every setting, once (extract_stairs' keywords,
                   pipeline.toml [extract], config --print)
    scene.py       PointCloud, labels, index -> Scene: local frame, voxel thinning,
                   storey context (Floor points), normals, raw-point lookup,
                   the scan about the stair by elevation layers (Scene.band)
    patches.py     Scene -> PatchSet: horizontal patches (geometry.horizontal_patches),
                   undersides dropped, coplanar pieces joined; a patch's kind
                   (floor / landing / tread)
    surfaces.py    walking surfaces: a patch's raw points out to its edges,
                   what stands above a point (walls, stringers, posts)
    chain.py       PatchSet -> chain (list of patch indices): longest path up,
                   patches between whole risers dropped, storey levels beyond
                   the ends from riser faces; the stair's own up direction
    flights.py     chain -> [FlightNodes] and the reference riser: cut at floors
                   and landings, and at turns (a landing seen in part, between,
                   or placed from the riser faces when nobody saw it)
    risers.py      Run (a flight's plan frame) -> RiserFaces -> settled riser
                   positions; open risers
    flight.py      FlightNodes -> Flight + FlightFrame: levels with missing treads,
                   run direction refined from the riser faces, width, goings
    nosing.py      RiserFaces + the treads' front edges -> the flight's nosing (Measured)
    landing.py     two FlightFrames + a patch -> Landing
    handrail.py    railing points + FlightFrames -> handrail height (Measured)
    stair.py       chain -> MeasuredStair (StairParameters + its FlightFrames)
    acceptance.py  MeasuredStair -> accepted or not (steps seen as steps, plausible,
                   regular); the longest acceptable part of a rejected chain
    planes.py      PointCloud -> PlanesResult: up to max_stairs stairs, their chains
    lines.py       helpers: unit vectors, pooled minor axis, Theil-Sen line, linear fill

Data between them: ``Scene`` (points, normals, raw lookup; frozen), ``PatchSet``
(the patches by index; the one mutable object: inferred patches are appended and
floor patches demoted to treads as the chains are measured), ``FlightNodes``
(start / treads / arrival patch indices), ``Run`` (d, n, t_mid, width),
``RiserFaces``, ``FlightFrame``, ``MeasuredStair``, ``PlanesResult``; out come
:class:`~scan2ifc.types.Flight`, :class:`~scan2ifc.types.Landing` and
:class:`~scan2ifc.types.StairParameters`. Local frame throughout
(``world = local + scene.origin``) until the world values of the results.
"""

from .planes import PlanesResult, measure_planes  # noqa: F401
from .settings import ExtractionSettings  # noqa: F401
