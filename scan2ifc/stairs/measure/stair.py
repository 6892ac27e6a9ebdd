"""One chain measured: flights, landings, storey levels, IFC type, handrail
(:func:`measure_chain` -> :class:`MeasuredStair`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ...types import StairParameters
from ..stair_type import ifc_stair_type
from .chain import close_ends, regular, walk_faces
from .flight import FlightFrame, measure_flight
from .flights import split_flights
from .handrail import handrail_height
from .landing import measure_landing
from .patches import PatchSet
from .scene import Scene
from .settings import ExtractionSettings


@dataclass(frozen=True)
class MeasuredStair:
    """A chain measured: the stair and the frame of each of its flights (what the acceptance checks read)."""

    stair: StairParameters
    frames: tuple[FlightFrame, ...]


def measure_chain(scene: Scene, ps: PatchSet, path: list[int], settings: ExtractionSettings) -> MeasuredStair:
    """Measure the stair along a chain of patches (raises ExtractionError when it cannot be)."""
    path = close_ends(scene, ps, walk_faces(scene, ps, regular(ps, path, settings), settings), settings)
    nodes, h_ref = split_flights(scene, ps, path, settings)
    flights, frames = [], []
    prev_dir = None
    for f in nodes:
        flight, frame = measure_flight(scene, ps, f, settings, h_ref=h_ref, prev_dir=prev_dir)
        flights.append(flight)
        frames.append(frame)
        prev_dir = np.array(flight.direction)
    # one design: when a flight shows open risers and none shows riser faces, all are open
    if any(f.open_risers for f in flights) and not any(fr.closed_evidence for fr in frames):
        flights = [dataclasses.replace(f, open_risers=True) for f in flights]
    landings = [measure_landing(scene, ps[nodes[fi].arrival], frames[fi], frames[fi + 1], fi, fi + 1)
                for fi in range(len(nodes) - 1)]
    stair_type, turn = ifc_stair_type(flights, landings)
    stair = StairParameters(
        flights=tuple(flights),
        landings=tuple(landings),
        bottom_elevation=frames[0].start_level,
        top_elevation=frames[-1].end_level,
        stair_type=stair_type,
        turn=turn,
        handrail_height=handrail_height(scene.railing, flights, frames),
        point_count=int(scene.point_count),
        method="planes",
    )
    return MeasuredStair(stair, tuple(frames))
