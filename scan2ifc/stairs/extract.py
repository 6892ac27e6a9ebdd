"""Stair parameter extraction: from the points of one staircase to measured
flights and landings (thesis sections 3.3.1 and 4.2-4.4, done step by step).

Method ``"planes"`` (ours):

1. thin the points to a voxel grid, estimate normals; take the floor points
   within ``floor_buffer`` of the stair as its storey context;
2. find the horizontal planar patches (z-histogram peaks of the points with
   near-vertical normals, split into plan-connected components, each with a
   robust plane fit); drop the downward faces seen from below (a patch with
   another a few centimetres above it: soffits, nosing bars) and join coplanar
   pieces (a landing cut by a post's shadow);
3. chain the patches into the stair: the longest path up through them where
   each step rises a plausible riser (or whole risers over occluded treads),
   touches the patch below in plan and does not stand over it; clutter,
   shelves and strips weigh less than treads and fall out; patches that sit
   between whole risers are dropped;
4. cut the chain into flights at the landings and floors, and where the
   treads turn without a landing seen (then the landing is placed where the
   riser faces stop facing the lower flight);
5. per flight: the run direction from the riser faces (pooled covariance of
   their points) or the treads; every riser's plan position from its face low
   down (a nosing bar stands proud at the top), else from the tread's front
   edge shifted by the nosing, on a robust (Theil-Sen) line of the flight's
   spacing; every riser height from the plane elevations, the first and last
   from the floor or landing measured at the flight; the width from the
   treads' and risers' side edges (the second point from either end: the
   rims are thinly covered, balusters shade them);
6. landings (outline square to the flight below, spanning both riser lines),
   storey elevations, turn, IFC stair type, handrail height above the pitch
   line. Every value is a :class:`~scan2ifc.types.Measured` with its
   uncertainty, support and residual.

Without labels (a raw RGB-D frame) the cloud is levelled on its floor, the
stair measured among all points, the cloud re-levelled on the stair's own
treads and measured again; a chain counts only when treads were seen on at
least half its steps and its risers are regular.

Method ``"thesis"``: the thesis's own algorithm (see :mod:`.thesis`).

This module is the public entry (:func:`extract_stairs`, :func:`extract_stair`,
:func:`write_stair_parameters`); each step above is a module of
:mod:`scan2ifc.stairs.measure` (its docstring lists them and the data between
them), and every setting is a field of
:class:`~scan2ifc.stairs.measure.settings.ExtractionSettings`.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math

import numpy as np

from ..atomic import write_text
from ..constants import Label
from ..errors import ExtractionError, NoStairFound, ReadError, check_param
from ..io import read
from ..progress import progress
from ..types import SCHEMA_VERSION, PointCloud, StairParameters, to_dict
from .instances import find_stair_instances, regrow_instance
from .level import is_camera_frame, level_cloud, rotation_between, up_candidates
from .measure.chain import stair_up
from .measure.planes import measure_planes
from .measure.settings import METHODS, ExtractionSettings, settings_from, with_settings
from .stair_type import classify_stair, ifc_stair_type  # noqa: F401  (public here since before the split)
from .thesis import extract_stair_thesis

log = logging.getLogger(__name__)

#: an unlabelled frame is measured again in the stair's own frame when its treads tilt by more than this (radians)
STAIR_TILT = 0.002


# --------------------------------------------------------------------------- public API
@with_settings
def extract_stair(
    cloud: PointCloud,
    labels: np.ndarray | None,
    index: np.ndarray | None = None,
    *,
    method: str = "planes",
    name: str = "",
    **settings,
) -> StairParameters:
    """Measure one staircase.

    Parameters
    ----------
    cloud : PointCloud
        The whole (levelled) scan, world coordinates.
    labels : (n,) class codes or None
        With labels, the Floor points near the stair give the storey levels and
        Railing points the handrail height. ``None``: every point of ``index``
        is a candidate and the storey levels are the patches the chain starts
        and ends on.
    index : (m,) int array, optional
        The points of this staircase (one entry of :func:`find_stair_instances`);
        default all Stair and Railing points (or all points without labels).
    method : "planes" or "thesis"
    name : stored in the result.
    **settings
        The fields of :class:`~scan2ifc.stairs.measure.settings.ExtractionSettings`
        (``voxel``, ``min_riser``, ... ``thesis_group_gap``), each with its default.

    Returns
    -------
    StairParameters in world coordinates (see the flight convention in :mod:`scan2ifc.types`).

    Raises
    ------
    ExtractionError
        When no chain of treads is found or the points cannot be measured.
    """
    return _extract_one(cloud, labels, index, method, settings_from(settings, "extract_stair"), name)


def _extract_one(cloud: PointCloud, labels, index, method: str, s: ExtractionSettings, name: str) -> StairParameters:
    check_param(method in METHODS, "method", "extract_stair", '"planes" or "thesis"', method)
    check_param(s.voxel >= 0, "voxel", "extract_stair", "a float in [0, inf)", s.voxel)
    check_param(0 < s.min_riser < s.max_riser, "min_riser", "extract_stair", f"a float in (0, max_riser={s.max_riser})", s.min_riser)
    if labels is None:
        labels = cloud.labels
    if index is None:
        index = np.arange(len(cloud)) if labels is None else np.flatnonzero(
            np.isin(np.asarray(labels), (int(Label.STAIR), int(Label.RAILING)))
        )
    index = np.asarray(index)
    if index.dtype == bool:
        index = np.flatnonzero(index)
    if len(index) == 0:
        raise ExtractionError(f"{cloud.source or 'cloud'}: no stair points to measure")
    if method == "thesis":
        return extract_stair_thesis(cloud, labels, index, cell=s.thesis_cell, group_gap=s.thesis_group_gap, name=name)
    stairs = measure_planes(cloud, labels, index, s, max_stairs=1).stairs
    if not stairs:
        raise ExtractionError(f"{cloud.source or 'cloud'}: no chain of treads among the {len(index)} stair points")
    out = stairs[0]
    return out if not name else _renamed(out, name)


@with_settings
def extract_stairs(
    cloud: PointCloud,
    labels: np.ndarray | None = None,
    *,
    method: str = "planes",
    level: bool = True,
    up_hint="z",
    eps: float = 0.13,
    min_points: int = 4,
    auto_eps: bool = False,
    min_cluster_points: int = 500,
    railing_gap: float = 1.2,
    merge_gap: float = 0.5,
    regrow: bool = False,
    max_unlabelled_stairs: int = 3,
    **settings,
) -> list[StairParameters]:
    """Every staircase of a scan, measured; ``[]`` when there is none.

    With labels (the ``label`` attribute by default): the Stair and Railing
    points are split into instances (:func:`find_stair_instances` with ``eps``,
    ``min_points``, ``auto_eps``, ``min_cluster_points``, ``railing_gap``,
    ``merge_gap``), optionally regrown over its own walking surfaces
    (``regrow``, :func:`regrow_instance`: the tread rims a classifier called
    wall are stair again; off by default until the chain is robust to the
    changed patches, see the note there) and measured with :func:`extract_stair`;
    an instance that cannot be measured is logged and skipped. Without labels (a raw RGB-D frame): the cloud is levelled
    (``up_hint="auto"`` unless a vector is given: the floor is the big low plane)
    and up to ``max_unlabelled_stairs`` tread chains are measured among all points.

    The parameters are in the frame of the levelled cloud (identical to the
    input's when it is level, see :func:`level_cloud`). The other keyword
    arguments (``**settings``) are the fields of
    :class:`~scan2ifc.stairs.measure.settings.ExtractionSettings`, as for :func:`extract_stair`.
    """
    check_param(method in METHODS, "method", "extract_stairs", '"planes" or "thesis"', method)
    s = settings_from(settings, "extract_stairs")
    if labels is None:
        labels = cloud.labels
    if labels is None:
        if level:
            cloud, _ = level_cloud(cloud, None, up_hint="auto" if up_hint == "z" else up_hint)
        return _extract_unlabelled(cloud, method, s, max_unlabelled_stairs)
    labels = np.asarray(labels)
    if level:
        cloud, _ = level_cloud(cloud, labels, up_hint=up_hint)
    instances = find_stair_instances(
        cloud, labels, eps=eps, min_points=min_points, auto_eps=auto_eps, min_cluster_points=min_cluster_points,
        railing_gap=railing_gap, merge_gap=merge_gap,
    )
    out = []
    for i, idx in enumerate(progress(instances, "extract stairs")):
        lab = labels
        if regrow and method == "planes":
            extra = regrow_instance(cloud, labels, idx)
            if len(extra):
                lab = labels.copy()
                lab[extra] = int(Label.STAIR)
                idx = np.union1d(idx, extra)
        try:
            out.append(_extract_one(cloud, lab, idx, method, s, f"stair {i + 1}"))
        except ExtractionError as exc:
            log.warning("instance %d (%d points) skipped: %s", i + 1, len(idx), exc)
    return out


def _extract_unlabelled(cloud: PointCloud, method: str, s: ExtractionSettings, max_stairs: int) -> list[StairParameters]:
    """Up to ``max_stairs`` stairs of a levelled cloud without labels (a raw RGB-D frame)."""
    everything = np.arange(len(cloud))
    result = measure_planes(cloud, None, everything, s, strict=True, max_stairs=max_stairs)
    if not result.stairs and is_camera_frame(cloud):
        cloud, result = _other_ups(cloud, s, max_stairs, result)
    if result.stairs:
        # an RGB-D frame is levelled on its floor; the stair may stand a degree
        # or two off it (sensor distortion, a sloped floor): measure the stair
        # in its own frame, where its treads are level and its risers plumb
        up = stair_up(result.scene, result.patches, result.paths[0])
        if math.acos(min(1.0, abs(float(up[2])))) > STAIR_TILT:
            rot = rotation_between(up, [0.0, 0.0, 1.0])
            cloud = cloud.with_xyz((cloud.xyz - cloud.offset) @ rot.T + cloud.offset)
            result = measure_planes(cloud, None, everything, s, strict=True, max_stairs=max_stairs)
    if method == "thesis":
        out = []
        for i, idx in enumerate(result.chain_indices):
            try:
                out.append(extract_stair_thesis(cloud, None, idx, cell=s.thesis_cell, group_gap=s.thesis_group_gap, name=f"stair {i + 1}"))
            except ExtractionError as exc:
                log.warning("%s", exc)
        return out
    return [_renamed(st, f"stair {i + 1}") for i, st in enumerate(result.stairs)]


def _other_ups(cloud: PointCloud, s: ExtractionSettings, max_stairs: int, result):
    """A frame levelled on the wrong plane family (at the foot of a flight between
    walls a side wall can show more points than the floor) measured again on the
    next candidate up directions; the first on which a stair is found wins."""
    everything = np.arange(len(cloud))
    for up in up_candidates(cloud):
        if abs(float(up[2])) > math.cos(0.35):  # the level it was measured on already
            continue
        rot = rotation_between(up, [0.0, 0.0, 1.0])
        turned = cloud.with_xyz((cloud.xyz - cloud.offset) @ rot.T + cloud.offset)
        found = measure_planes(turned, None, everything, s, strict=True, max_stairs=max_stairs)
        if found.stairs:
            log.info("levelled again on another plane family (up %s): a stair found there", np.round(up, 3).tolist())
            return turned, found
    return cloud, result


def _renamed(s: StairParameters, name: str) -> StairParameters:
    return dataclasses.replace(s, name=name)


# --------------------------------------------------------------------------- files
def write_stair_parameters(scan, output, *, method: str = "planes", unlabelled: bool = False,
                           read_options: dict | None = None, **extract_options) -> list[StairParameters]:
    """Read a scan, measure its stairs and write them as JSON (``schemas/stair_parameters.schema.json``).

    The file is ``{"schema_version", "source", "method", "stairs": [StairParameters...]}``
    and is written even when no staircase is found (``stairs: []``); then
    :class:`~scan2ifc.errors.NoStairFound` is raised so that the CLI exits 3.

    Raises
    ------
    ReadError
        The scan cannot be read, or has no ``label`` field and ``unlabelled`` is false.
    NoStairFound
        No staircase in the scan (after the file is written).
    """
    cloud = read(scan, **(read_options or {}))
    labels = cloud.labels
    if labels is None and not unlabelled:
        raise ReadError(
            f"{scan}: no 'label' field; classify the scan first (scan2ifc classify) "
            "or pass --unlabelled for a raw RGB-D frame"
        )
    stairs = extract_stairs(cloud, None if unlabelled else labels, method=method, **extract_options)
    doc = {
        "schema_version": SCHEMA_VERSION,
        "source": str(scan),
        "method": method,
        "stairs": [to_dict(s) for s in stairs],
    }
    write_text(output, json.dumps(doc, indent=1) + "\n")
    if not stairs:
        raise NoStairFound(f"{scan}: no staircase found (wrote {output} with no stairs)")
    return stairs
