"""Every setting of the stair measurement, once: :class:`ExtractionSettings`.

The keyword arguments of :func:`scan2ifc.stairs.extract_stairs` (and so the
``[extract]`` section of ``pipeline.toml`` and ``scan2ifc config --print``)
are the fields of this dataclass, in its order: :func:`with_settings` adds
them to a function's signature, so that they are written nowhere else.
"""

from __future__ import annotations

import dataclasses
import inspect
from dataclasses import dataclass

#: the extraction methods: ours (:mod:`scan2ifc.stairs.measure`) and the thesis's (:mod:`scan2ifc.stairs.thesis`)
METHODS = ("planes", "thesis")


@dataclass(frozen=True)
class ExtractionSettings:
    """The settings of the stair measurement (lengths in metres, angles in radians).

    voxel : thinning before normals.
    k_normals : neighbours of the normal estimate.
    horizontal_angle : normals within it of vertical are on horizontal surfaces.
    level_bin, level_band : elevation histogram bin and the half-band of a level.
    cell : plan grid of the patch components.
    min_patch_points : a patch needs at least this many (thinned) points.
    min_riser, max_riser : plausible riser heights.
    min_going : a flight whose mean going is shorter is no stair (building codes ask for
        goings of 0.22 m and up, a foot's length; the margin is for measurement error:
        a stepped shelf or display rack has the rise of a stair but not its going).
    max_going : plausible largest going.
    max_missing : at most this many consecutive treads may be missing (occluded).
    landing_min_depth : a patch whose smaller extent reaches this is a landing, not a tread.
    adjacency : consecutive patches must come this close in plan...
    skip_slope : ...plus this times their rise beyond ``min_riser`` (a step over a missing tread).
    max_overlap : a patch may stand over at most this fraction of the one below.
    floor_buffer : Floor points within this plan distance of the stair are its storey context.
    riser_min_points : a riser face needs this many points to place the riser; fewer falls back to tread edges.
    min_risers : a staircase has at least this many risers in all (a stair is three
        steps or more in building practice; one or two are a threshold or a podium,
        and a chain that short is as often a misclassified shelf or box).
    min_mean_riser : a flight whose mean riser is lower is no stair (building practice
        builds risers of 0.10 m and up; the margin is for measurement error).
    thesis_cell, thesis_group_gap : grid cell and z-group gap of ``method="thesis"``.
    """

    voxel: float = 0.01
    k_normals: int = 12
    horizontal_angle: float = 0.26
    level_bin: float = 0.004
    level_band: float = 0.012
    cell: float = 0.03
    min_patch_points: int = 8
    min_riser: float = 0.05
    max_riser: float = 0.25
    min_going: float = 0.18
    max_going: float = 0.5
    max_missing: int = 16
    landing_min_depth: float = 0.6
    adjacency: float = 0.12
    skip_slope: float = 2.0
    max_overlap: float = 0.35
    floor_buffer: float = 0.8
    riser_min_points: int = 12
    min_risers: int = 3
    min_mean_riser: float = 0.09
    thesis_cell: float = 0.05
    thesis_group_gap: float = 0.05

    def as_dict(self) -> dict:
        """The settings by name (keyword arguments of :func:`scan2ifc.stairs.extract_stairs`)."""
        return dataclasses.asdict(self)


def with_settings(func):
    """Give ``func`` (whose settings arrive in ``**settings``) a signature that
    names every field of :class:`ExtractionSettings` as a keyword argument with
    its default, in place of ``**settings``: :func:`inspect.signature` (and so
    the pipeline's configuration, ``help()`` and the documentation) sees them.
    """
    sig = inspect.signature(func)
    params = [p for p in sig.parameters.values() if p.kind is not p.VAR_KEYWORD]
    fields = [
        inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default, annotation=f.type)
        for f in dataclasses.fields(ExtractionSettings)
    ]
    func.__signature__ = sig.replace(parameters=params + fields)
    return func


def settings_from(options: dict, func: str) -> ExtractionSettings:
    """The settings of ``options`` (keyword arguments of ``func``), the others at their defaults."""
    names = {f.name for f in dataclasses.fields(ExtractionSettings)}
    for key in options:
        if key not in names:
            raise TypeError(f"{func}() got an unexpected keyword argument {key!r}")
    return ExtractionSettings(**options)
