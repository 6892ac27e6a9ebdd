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
"""

from __future__ import annotations

import logging
import math

import numpy as np
from scipy.spatial import cKDTree

from ..constants import Label
from ..errors import ExtractionError, check_param
from ..progress import progress
from ..types import Flight, Landing, Measured, PointCloud, StairParameters
from .geometry import (
    _CELL_SPAN,
    Patch,
    _keys_ij,
    cell_keys,
    fit_patch,
    estimate_normals,
    horizontal_patches,
    plan_gap,
    plan_overlap,
    robust_centre,
    robust_extent,
    spread_uncertainty,
    voxel_thin,
)

log = logging.getLogger(__name__)

METHODS = ("planes", "thesis")


# --------------------------------------------------------------------------- public API
def extract_stair(
    cloud: PointCloud,
    labels: np.ndarray | None,
    index: np.ndarray | None = None,
    *,
    method: str = "planes",
    voxel: float = 0.01,
    k_normals: int = 12,
    horizontal_angle: float = 0.26,
    level_bin: float = 0.004,
    level_band: float = 0.012,
    cell: float = 0.03,
    min_patch_points: int = 8,
    min_riser: float = 0.05,
    max_riser: float = 0.25,
    min_going: float = 0.18,
    max_going: float = 0.5,
    max_missing: int = 16,
    landing_min_depth: float = 0.6,
    adjacency: float = 0.12,
    skip_slope: float = 2.0,
    max_overlap: float = 0.35,
    floor_buffer: float = 0.8,
    riser_min_points: int = 12,
    min_risers: int = 3,
    min_mean_riser: float = 0.09,
    thesis_cell: float = 0.05,
    thesis_group_gap: float = 0.05,
    name: str = "",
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
    voxel : thinning before normals, metres.
    k_normals : neighbours of the normal estimate.
    horizontal_angle : radians; normals within it of vertical are on horizontal surfaces.
    level_bin, level_band : elevation histogram bin and the half-band of a level (metres).
    cell : plan grid of the patch components (metres).
    min_patch_points : a patch needs at least this many (thinned) points.
    min_riser, max_riser : plausible riser heights (metres).
    min_going : a flight whose mean going is shorter is no stair (building codes ask for
        goings of 0.22 m and up, a foot's length; the margin is for measurement error:
        a stepped shelf or display rack has the rise of a stair but not its going).
    max_going : plausible largest going (metres).
    max_missing : at most this many consecutive treads may be missing (occluded).
    landing_min_depth : a patch whose smaller extent reaches this (metres) is a landing, not a tread.
    adjacency : consecutive patches must come this close in plan (metres)...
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
    name : stored in the result.

    Returns
    -------
    StairParameters in world coordinates (see the flight convention in :mod:`scan2ifc.types`).

    Raises
    ------
    ExtractionError
        When no chain of treads is found or the points cannot be measured.
    """
    check_param(method in METHODS, "method", "extract_stair", '"planes" or "thesis"', method)
    check_param(voxel >= 0, "voxel", "extract_stair", "a float in [0, inf)", voxel)
    check_param(0 < min_riser < max_riser, "min_riser", "extract_stair", f"a float in (0, max_riser={max_riser})", min_riser)
    settings = dict(
        voxel=voxel, k_normals=k_normals, horizontal_angle=horizontal_angle, level_bin=level_bin,
        level_band=level_band, cell=cell, min_patch_points=min_patch_points, min_riser=min_riser,
        max_riser=max_riser, min_going=min_going, max_going=max_going, max_missing=max_missing,
        landing_min_depth=landing_min_depth, adjacency=adjacency, skip_slope=skip_slope,
        max_overlap=max_overlap, floor_buffer=floor_buffer, riser_min_points=riser_min_points,
        min_risers=min_risers, min_mean_riser=min_mean_riser,
    )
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
        from .thesis import extract_stair_thesis

        return extract_stair_thesis(cloud, labels, index, cell=thesis_cell, group_gap=thesis_group_gap, name=name)
    ctx = _Context(cloud, labels, index, settings)
    stairs = ctx.extract(max_stairs=1)
    if not stairs:
        raise ExtractionError(f"{cloud.source or 'cloud'}: no chain of treads among the {len(index)} stair points")
    out = stairs[0]
    return out if not name else _renamed(out, name)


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
    voxel: float = 0.01,
    k_normals: int = 12,
    horizontal_angle: float = 0.26,
    level_bin: float = 0.004,
    level_band: float = 0.012,
    cell: float = 0.03,
    min_patch_points: int = 8,
    min_riser: float = 0.05,
    max_riser: float = 0.25,
    min_going: float = 0.18,
    max_going: float = 0.5,
    max_missing: int = 16,
    landing_min_depth: float = 0.6,
    adjacency: float = 0.12,
    skip_slope: float = 2.0,
    max_overlap: float = 0.35,
    floor_buffer: float = 0.8,
    riser_min_points: int = 12,
    min_risers: int = 3,
    min_mean_riser: float = 0.09,
    thesis_cell: float = 0.05,
    thesis_group_gap: float = 0.05,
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
    arguments are those of :func:`extract_stair`.
    """
    from .instances import find_stair_instances, regrow_instance
    from .level import level_cloud

    check_param(method in METHODS, "method", "extract_stairs", '"planes" or "thesis"', method)
    if labels is None:
        labels = cloud.labels
    settings = dict(
        voxel=voxel, k_normals=k_normals, horizontal_angle=horizontal_angle, level_bin=level_bin,
        level_band=level_band, cell=cell, min_patch_points=min_patch_points, min_riser=min_riser,
        max_riser=max_riser, min_going=min_going, max_going=max_going, max_missing=max_missing,
        landing_min_depth=landing_min_depth, adjacency=adjacency, skip_slope=skip_slope,
        max_overlap=max_overlap, floor_buffer=floor_buffer, riser_min_points=riser_min_points,
        min_risers=min_risers, min_mean_riser=min_mean_riser,
    )
    if labels is None:
        if level:
            cloud, _ = level_cloud(cloud, None, up_hint="auto" if up_hint == "z" else up_hint)
        ctx = _Context(cloud, None, np.arange(len(cloud)), settings, strict=True)
        stairs = ctx.extract(max_stairs=max_unlabelled_stairs)
        if stairs:
            # an RGB-D frame is levelled on its floor; the stair may stand a degree
            # or two off it (sensor distortion, a sloped floor): measure the stair
            # in its own frame, where its treads are level and its risers plumb
            up = ctx.stair_up(ctx.paths[0])
            if math.acos(min(1.0, abs(float(up[2])))) > 0.002:
                from .level import rotation_between

                rot = rotation_between(up, [0.0, 0.0, 1.0])
                cloud = cloud.with_xyz((cloud.xyz - cloud.offset) @ rot.T + cloud.offset)
                ctx = _Context(cloud, None, np.arange(len(cloud)), settings, strict=True)
                stairs = ctx.extract(max_stairs=max_unlabelled_stairs)
        if method == "thesis":
            from .thesis import extract_stair_thesis

            out = []
            for i, idx in enumerate(ctx.chain_indices):
                try:
                    out.append(extract_stair_thesis(cloud, None, idx, cell=thesis_cell, group_gap=thesis_group_gap, name=f"stair {i + 1}"))
                except ExtractionError as exc:
                    log.warning("%s", exc)
            return out
        return [_renamed(s, f"stair {i + 1}") for i, s in enumerate(stairs)]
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
            out.append(
                extract_stair(cloud, lab, idx, method=method, thesis_cell=thesis_cell,
                              thesis_group_gap=thesis_group_gap, name=f"stair {i + 1}", **settings)
            )
        except ExtractionError as exc:
            log.warning("instance %d (%d points) skipped: %s", i + 1, len(idx), exc)
    return out


def _renamed(s: StairParameters, name: str) -> StairParameters:
    import dataclasses

    return dataclasses.replace(s, name=name)


# --------------------------------------------------------------------------- the planes method
def _run_into_structure(t: np.ndarray, keep: np.ndarray, join: float = 0.004) -> np.ndarray:
    """``keep`` again with the points restored that a surface running into a
    wall (or any structure flush with its side) loses to :meth:`_Context.free_above`.

    Where a tread butts against a wall, its points come right up to the wall's
    face and the last few millimetres are dropped with the wall standing over
    them. Where there is a gap to the wall, the dropped points (the wall's own,
    at the tread's level) lie beyond a void. So on each side, when the dropped
    points beyond the kept ones start within ``join`` of them (or one and a half
    point spacings at the edge, on a sparse scan), the surface runs on to the
    structure's face: the dropped points up to their median across are kept.
    """
    if keep.all() or not keep.any():
        return keep
    out = keep.copy()
    kt = np.sort(t[keep])
    for side in (-1.0, 1.0):
        edge = kt[-1] if side > 0 else kt[0]
        beyond = np.flatnonzero(~keep & (side * (t - edge) > 0))
        if len(beyond) == 0:
            continue
        rim = kt[-min(len(kt), 30):] if side > 0 else kt[:min(len(kt), 30)]
        spacing = float(np.median(np.diff(rim))) if len(rim) > 2 else 0.0
        gap = float(np.min(side * (t[beyond] - edge)))
        if gap <= max(join, 1.5 * spacing):
            face = float(np.median(t[beyond]))
            out[beyond[side * (t[beyond] - face) <= 0]] = True
    return out


class _Context:
    """The working state of one extraction: thinned local points, normals, patches."""

    def __init__(self, cloud: PointCloud, labels, index, settings, strict: bool = False):
        self.cloud = cloud
        self.s = settings
        self.strict = strict  # unlabelled: also require a plausible, regular stair
        self.source = cloud.source or "cloud"
        xyz = cloud.xyz[index]
        # local origin: the cloud's offset plus a whole-metre shift near the points,
        # so that nothing below works with survey-sized numbers
        self.origin = cloud.offset + np.round(np.median(xyz - cloud.offset, axis=0))
        railing = np.zeros(len(index), dtype=bool)
        floor_pts = np.zeros((0, 3))
        if labels is not None:
            lab = np.asarray(labels)
            railing = lab[index] == int(Label.RAILING)
        stair_local = xyz[~railing] - self.origin
        self.railing = xyz[railing] - self.origin
        if len(stair_local) < 10:
            raise ExtractionError(f"{self.source}: only {len(stair_local)} stair points")
        if labels is not None:
            floor_idx = np.flatnonzero(lab == int(Label.FLOOR))
            if len(floor_idx):
                fl = cloud.xyz[floor_idx] - self.origin
                zlo, zhi = stair_local[:, 2].min() - 0.6, stair_local[:, 2].max() + 0.6
                fl = fl[(fl[:, 2] >= zlo) & (fl[:, 2] <= zhi)]
                if len(fl):
                    thin, _ = voxel_thin(stair_local, 0.05)
                    d, _ = cKDTree(thin[:, :2]).query(fl[:, :2], k=1, distance_upper_bound=settings["floor_buffer"])
                    floor_pts = fl[np.isfinite(d)]
        stair_pts, inv_s = voxel_thin(stair_local, settings["voxel"])
        floor_thin, inv_f = voxel_thin(floor_pts, settings["voxel"]) if len(floor_pts) else (floor_pts, np.zeros(0, np.int64))
        self.pts = np.vstack([stair_pts, floor_thin])
        # the raw points behind each thinned point: extents come from them, because
        # voxel centroids sit up to half a voxel inside a surface's true edge
        self.raw = np.vstack([stair_local, floor_pts])
        inverse = np.r_[inv_s, inv_f + len(stair_pts)]
        self.raw_is_floor = np.r_[np.zeros(len(stair_local), bool), np.ones(len(floor_pts), bool)]
        self._raw_cells = cell_keys(self.raw[:, :2], settings["cell"])
        self._raw_order = np.argsort(inverse, kind="stable")
        self._raw_starts = np.searchsorted(inverse[self._raw_order], np.arange(len(self.pts) + 1))
        self.is_floor = np.r_[np.zeros(len(stair_pts), bool), np.ones(len(floor_thin), bool)]
        self.normals, _ = estimate_normals(self.pts, k=settings["k_normals"])
        self.vertical = np.abs(self.normals[:, 2]) < 0.35
        self.patches = horizontal_patches(
            self.pts,
            self.normals,
            floor_mask=self.is_floor if labels is not None else None,
            horizontal_angle=settings["horizontal_angle"],
            level_bin=settings["level_bin"],
            level_band=settings["level_band"],
            cell=settings["cell"],
            min_patch_points=settings["min_patch_points"],
        )
        self.patches = self._merge_coplanar(self._drop_undersides(self.patches))
        # what a tread looks like here: landings are patches well beyond it
        tread_like = [p for p in self.patches if not p.floor and p.minor < settings["landing_min_depth"] and p.support >= 30]
        # (the best-seen treads: upper treads seen at grazing angles are mere strips)
        self._tread_minor = float(np.quantile([p.minor for p in tread_like], 0.9)) if tread_like else 0.3
        self.point_count = len(index)
        self._demoted: set[int] = set()  # floor-labelled patches found to be treads (ids)
        self.chain_indices: list[np.ndarray] = []
        self.paths: list[list[int]] = []
        log.debug("%d horizontal patches", len(self.patches))

    def _drop_undersides(self, patches: list[Patch]) -> list[Patch]:
        """Remove the downward faces the scanner saw from below (landing soffits,
        nosing bars, tread plates): a horizontal patch with another patch a few
        centimetres above it over most of its plan is the bottom of a slab. The
        patch above may be a floor: the ceiling under the storey slab the flight
        arrives at, which a classifier may take for stair, is no step (nobody
        walks with a floor 35 cm over their head). A patch labelled floor is
        judged the same way, but only under a slab (a floor or a landing-deep
        plane): that ceiling is called floor as often as stair, while the floor
        seen on under an open flight's treads is a floor."""
        out = []
        self.undersides: list[Patch] = []  # kept to tell open risers (tread plates) apart
        for p in patches:
            # covered by the surfaces above taken together, not by one of them: a
            # soffit that runs on under the last tread (a plate's underside at the
            # landing soffit's level) has the tread over one part of it and the
            # storey slab over the rest, and neither covers most of it alone
            above = []
            for q in patches:
                if q is p:
                    continue
                if p.floor and not (q.floor or q.minor >= self.s["landing_min_depth"]):
                    continue
                if 0.015 < q.elevation - p.elevation < 0.35 and len(q.cells):
                    above.append(q.cells)
            under = bool(above) and len(p.cells) > 0 and float(np.isin(p.cells, np.concatenate(above)).mean()) > 0.5
            if under:
                self.undersides.append(p)
            else:
                out.append(p)
        return out

    def _open_risers(self, tread_ids, lower_faces: int, upper_faces: int, risers: int, start) -> bool:
        """Open risers: hardly any riser face seen low down, and either the
        plates' front faces seen where risers would end, a plate's bottom face a
        few centimetres under most treads, or the floor seen on under the first
        treads (a closed flight hides the floor it stands on)."""
        P = self.patches
        if not tread_ids or lower_faces > 0.3 * risers:
            return False
        if lower_faces <= 0.1 * risers and upper_faces >= 0.5 * risers:
            return True
        if start is not None and P[start].support:
            under = [plan_overlap(P[i], P[start]) for i in tread_ids[:2]]
            if max(under) >= 0.3:
                return True
        plates = 0
        for i in tread_ids:
            t = P[i]
            for u in self.undersides:
                if 0.015 < t.elevation - u.elevation < 0.1 and u.area >= 0.4 * t.area and plan_overlap(u, t) > 0.5:
                    plates += 1
                    break
        return plates >= 0.5 * len(tread_ids)

    def _merge_coplanar(self, patches: list[Patch], merge_gap: float = 0.3) -> list[Patch]:
        """Join patches at one elevation that nearly touch in plan: a landing cut
        in two by a railing post's shadow is one landing."""
        n = len(patches)
        parent = list(range(n))

        def root(i):
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        band = 1.5 * self.s["level_band"]
        for i in range(n):
            for j in range(i + 1, n):
                a, b = patches[i], patches[j]
                if a.floor != b.floor or abs(a.elevation - b.elevation) > band:
                    continue
                if _bbox_gap(_bbox(a, self.s["cell"]), _bbox(b, self.s["cell"])) > merge_gap:
                    continue
                if plan_gap(a, b, self.s["cell"]) <= merge_gap:
                    parent[root(j)] = root(i)
        groups: dict[int, list[int]] = {}
        for i in range(n):
            groups.setdefault(root(i), []).append(i)
        out = []
        for members in groups.values():
            if len(members) == 1:
                out.append(patches[members[0]])
                continue
            idx = np.concatenate([patches[i].index for i in members])
            merged = fit_patch(self.pts, idx, self.s["cell"], patches[members[0]].floor)
            out.extend([merged] if merged is not None else [patches[i] for i in members])
        out.sort(key=lambda p: p.elevation)
        return out

    def _reliable(self, p: Patch) -> bool:
        """A tread patch whose orientation can be trusted: enough points, clearly longer than deep."""
        return p.support >= 30 and p.major >= 2.0 * max(p.minor, 1e-3) and p.major >= 0.4

    def _turns(self, flight: list[int], b: Patch) -> bool:
        """Whether the flight (its treads so far) turns before tread ``b``: the
        long axes cross, or ``b`` lies beside the flight's line rather than on it."""
        P = self.patches
        a = P[flight[-1]]
        good = [P[i] for i in flight if self._reliable(P[i])]
        if self._reliable(b) and good:
            cosang = abs(float(good[-1].axes[0] @ b.axes[0]))
            if cosang < math.cos(math.radians(35)):
                return True
        if not good:
            return False
        # the flight's line: the run direction pooled over its reliable treads
        d = _pooled_minor_axis([self.pts[p.index, :2] for p in good])
        if d is None:
            return False
        n = np.array([-d[1], d[0]])
        width = float(np.median([p.major for p in good]))
        return abs(float((b.centroid - a.centroid) @ n)) > 0.75 * width

    def _landing_at_turn(self, flight: list[int], b: Patch) -> bool:
        """Whether the flight's last "tread", after which it turns towards ``b``,
        is the landing: at least twice as deep as the flight's other treads and
        square to the flight below or the one above (a rectangle seen in part;
        a winder is a wedge, skew to both). Its depth is the plane's own extent,
        whatever its points were labelled."""
        P = self.patches
        if len(flight) < 3:
            return False
        p = P[flight[-1]]
        rest = [P[i] for i in flight[:-1] if P[i].support >= 30]
        if len(rest) < 2 or p.support < 30:
            return False
        if p.minor < 2.0 * float(np.median([q.minor for q in rest])):
            return False
        refs = [q for q in (rest[-1], b) if self._reliable(q)]
        square = math.cos(math.radians(15))
        return any(abs(float(p.axes[0] @ q.axes[0])) >= square or abs(float(p.axes[1] @ q.axes[0])) >= square for q in refs)

    def _landing_between(self, a: Patch, b: Patch, used: set) -> int | None:
        """The biggest unchained patch between treads ``a`` and ``b`` in elevation and near both in plan."""
        best, best_area = None, 0.0
        for i, p in enumerate(self.patches):
            if i in used or p.floor:
                continue
            if not (a.elevation + self.s["min_riser"] <= p.elevation <= b.elevation - self.s["min_riser"]):
                continue
            if plan_gap(a, p, self.s["cell"]) > 1.0 or plan_gap(p, b, self.s["cell"]) > 1.0:
                continue
            if p.area > best_area:
                best, best_area = i, p.area
        return best

    def _virtual_landing(self, below: list[int], above: list[int], h_ref: float) -> int | None:
        """A landing nobody saw, between the last tread of one flight and the first
        of the next: its elevation is the level where the riser faces stop facing
        the lower flight's run and start facing the upper one's. Added to the
        patches (no points) and its index returned."""
        P = self.patches
        a, b = P[below[-1]], P[above[0]]
        m = int(round((b.elevation - a.elevation) / h_ref))
        if m < 2:
            return None

        def run_dir(p, nxt):
            d = p.axes[1]
            return d if float((nxt - p.centroid) @ d) >= 0 else -d

        da = run_dir(P[below[-2]], a.centroid) if len(below) >= 2 else run_dir(a, b.centroid)
        db = run_dir(b, P[above[1]].centroid) if len(above) >= 2 else run_dir(b, b.centroid + (b.centroid - a.centroid))
        xy, z = self.pts[:, :2], self.pts[:, 2]
        vert = self.vertical & ~self.is_floor

        def facing(p, d, ahead):
            sv = (xy - p.centroid) @ d
            tv = (xy - p.centroid) @ p.axes[0]
            side = sv > 0 if ahead else sv < 0
            return vert & (np.abs(self.normals[:, :2] @ d) > 0.8) & (np.abs(tv) < 0.4 * p.major) & side & (np.abs(sv) < 1.5)

        fa, fb = facing(a, da, True), facing(b, db, False)
        ca, cb = np.zeros(m), np.zeros(m)
        for j in range(m):
            band = (z > a.elevation + (j + 0.2) * h_ref) & (z < a.elevation + (j + 0.8) * h_ref)
            ca[j], cb[j] = np.count_nonzero(fa & band), np.count_nonzero(fb & band)
        scores = [ca[:k].sum() + cb[k:].sum() for k in range(1, m)]
        k = 1 + int(np.argmax(scores))
        elevation = a.elevation + k * (b.elevation - a.elevation) / m
        patch = Patch(
            index=np.zeros(0, np.int64), elevation=float(elevation), sigma=float(0.25 * h_ref), cells=np.zeros(0, np.int64),
            centroid=0.5 * (a.centroid + b.centroid), axes=np.eye(2), major=0.0, minor=0.0, area=0.0, floor=False,
        )
        self.patches.append(patch)
        log.info("landing not seen: placed at %.3f m from the riser faces (%d of %d risers below it)", elevation, k, m)
        return len(self.patches) - 1

    def _split_turns(self, flights_nodes, path, h_ref) -> list:
        P = self.patches
        used = set(path)
        out = []
        for start, treads, arrival in flights_nodes:
            cur_start, cur = start, []
            for ti, t in enumerate(treads):
                if cur and self._turns(cur, P[t]):
                    if self._landing_at_turn(cur, P[t]):
                        # the flight turns right after a "tread" deeper than its
                        # treads: that patch is the landing, seen only in part
                        # (a classifier calls the rest floor or misses it)
                        out.append((cur_start, cur[:-1], cur[-1]))
                        cur_start, cur = cur[-1], [t]
                        continue
                    landing = self._landing_between(P[cur[-1]], P[t], used)
                    if landing is None:
                        landing = self._virtual_landing(cur, list(treads[ti:]), h_ref)
                    if landing is not None:
                        used.add(landing)
                        out.append((cur_start, cur, landing))
                        cur_start, cur = landing, [t]
                        continue
                cur.append(t)
            out.append((cur_start, cur, arrival))
        return out

    def edge_xy(self, p: Patch) -> np.ndarray:
        """Plan coordinates of every raw point at a patch's elevation over its
        cells and their neighbours, whatever its normal: the normals of the
        last centimetre or two before a nosing lean towards the riser, so the
        patch itself stops short of the edge."""
        ij = _keys_ij(p.cells)
        ring = np.concatenate([(ij + [di, dj]) for di in (-1, 0, 1) for dj in (-1, 0, 1)])
        keys = np.unique(ring[:, 0] * _CELL_SPAN + ring[:, 1])
        band = max(3.0 * p.sigma, 0.006)
        m = (np.abs(self.raw[:, 2] - p.elevation) < band) & (self.raw_is_floor == p.floor)
        m &= np.isin(self._raw_cells, keys)
        return self.raw[m, :2]

    def walking_xy(self, p: Patch, headroom: tuple = (0.03, 0.3), across: float = 0.005, along: float = 0.03,
                   d: np.ndarray | None = None, min_over: int = 4) -> np.ndarray:
        """Plan coordinates of the walking surface of a tread: every point of the
        scan (whatever its label) at the patch's elevation over its cells and
        their neighbours, as :meth:`edge_xy`, less those with anything standing
        over them (``headroom`` above, within ``across`` metres sideways and
        ``along`` metres along ``d``, the run).

        The tread's side edges are measured on these. A tread is free above;
        a wall, a stringer, a baluster or a post crosses the tread's elevation
        and runs on up. Where a classifier calls the strip of wall beside a
        flight stair (or a railing's foot), those points at the tread's level
        would push the edge out to the wall; where it calls the tread's rim
        wall or floor, taking the stair-labelled points only would cut it off.
        (Against a wall the flight touches, the last ``across`` metres before
        the wall go: the wall stands over them.)"""
        band = max(3.0 * p.sigma, 0.006)
        xyz, keys = self._scene_band(p.elevation - band, p.elevation + band)
        ij = _keys_ij(p.cells)
        ring = np.concatenate([(ij + [di, dj]) for di in (-1, 0, 1) for dj in (-1, 0, 1)])
        ring_keys = np.unique(ring[:, 0] * _CELL_SPAN + ring[:, 1])
        cell = self.s["cell"]
        box = np.all((xyz[:, :2] >= ring.min(axis=0) * cell) & (xyz[:, :2] < (ring.max(axis=0) + 1) * cell), axis=1)
        box = np.flatnonzero(box)
        sel = box[(np.abs(xyz[box, 2] - p.elevation) < band) & np.isin(keys[box], ring_keys)]
        q = xyz[sel, :2]
        if len(sel) == 0:
            return q
        return q[self.free_above(q, p.elevation, d, headroom=headroom, across=across, along=along, min_over=min_over)]

    def free_above(self, q: np.ndarray, z_ref: float, d: np.ndarray | None = None, *, headroom: tuple = (0.03, 0.3),
                   across: float = 0.005, along: float = 0.03, min_over: int = 4, rim: float = 0.15) -> np.ndarray:
        """Mask of the plan points ``q`` (local frame) over which nothing of the
        scan stands in ``z_ref + headroom``: a box ``across`` metres to either
        side across the run ``d``, ``along`` metres along it. Only the outer
        ``rim`` metres of the points across the run are judged (the rest can
        set no side edge); a structure is ``min_over`` points or more rising
        through the band, not a few stray returns (mixed
        pixels hover over a rim seen against the floor below) but in at least
        three of the band's four quarters."""
        keep = np.ones(len(q), bool)
        if len(q) == 0:
            return keep
        d = np.array([1.0, 0.0]) if d is None else np.asarray(d, float)
        n = np.array([-d[1], d[0]])
        lo, hi = headroom
        half = 0.5 * (hi - lo)
        t = q @ n
        t_lo, t_hi = np.quantile(t, [0.02, 0.98])
        outer = np.flatnonzero((t < t_lo + rim) | (t > t_hi - rim))
        xyz, _ = self._scene_band(z_ref + lo, z_ref + hi)
        q_lo, q_hi = q.min(axis=0) - along - across, q.max(axis=0) + along + across
        over = np.flatnonzero((xyz[:, 0] >= q_lo[0]) & (xyz[:, 0] <= q_hi[0]))
        over = over[(xyz[over, 1] >= q_lo[1]) & (xyz[over, 1] <= q_hi[1])
                    & (np.abs(xyz[over, 2] - z_ref - lo - half) <= half)]
        # only what stands over the judged strips along the two sides
        ot = xyz[over, :2] @ n
        over = over[(ot < t_lo + rim + across) | (ot > t_hi - rim - across)]
        if len(over) < min_over:
            return keep
        # a box query (Chebyshev distance) in coordinates scaled to the box's half sizes
        o = xyz[over]
        tree = cKDTree(np.c_[(o[:, :2] @ d) / along, (o[:, :2] @ n) / across, (o[:, 2] - z_ref - lo - half) / half])
        hits = tree.query_ball_point(np.c_[(q[outer] @ d) / along, t[outer] / across, np.zeros(len(outer))], r=1.0, p=np.inf)
        counts = np.fromiter((len(h) for h in hits), np.int64, len(hits))
        busy = np.flatnonzero(counts >= min_over)
        if len(busy) == 0:
            return keep
        # a wall, a stringer or a post rises through the whole band: points
        # in at least three of its four quarters (one bit per quarter, OR-ed
        # over each point's hits)
        idx = np.concatenate([hits[b] for b in busy])
        bits = np.left_shift(1, np.clip(((o[idx, 2] - z_ref - lo) / (0.5 * half)).astype(np.int64), 0, 3))
        starts = np.concatenate([[0], np.cumsum(counts[busy])[:-1]])
        seen = np.bitwise_or.reduceat(bits, starts)
        quarters = (seen & 1) + ((seen >> 1) & 1) + ((seen >> 2) & 1) + ((seen >> 3) & 1)
        keep[outer[busy[quarters >= 3]]] = False
        return _run_into_structure(t, keep)

    def _scene_band(self, z_lo: float, z_hi: float):
        """The scan's points (every label) about this stair with ``z_lo <= z <= z_hi``
        (local frame; and a few beyond, up to a centimetre), and their plan cells."""
        if getattr(self, "_scene_cache", None) is None:
            # the queries reach a plan cell beyond the stair's points and 0.3 m
            # above its top (:meth:`walking_xy`, :meth:`free_above`)
            pad = 2.0 * self.s["cell"] + 0.05
            lo = self.pts.min(axis=0) + self.origin - [pad, pad, 0.05]
            hi = self.pts.max(axis=0) + self.origin + [pad, pad, 0.35]
            xyz = self.cloud.xyz
            m = (xyz[:, 0] >= lo[0]) & (xyz[:, 0] <= hi[0])
            m &= (xyz[:, 1] >= lo[1]) & (xyz[:, 1] <= hi[1])
            m &= (xyz[:, 2] >= lo[2]) & (xyz[:, 2] <= hi[2])
            local = xyz[m] - self.origin
            # sorted once into 1 cm layers (a radix sort of small ints): every
            # query is a thin horizontal band
            z0 = float(local[:, 2].min()) if len(local) else 0.0
            layer = np.floor((local[:, 2] - z0) / 0.01)
            # int16 where it fits: numpy sorts 16-bit keys by radix
            layer = layer.astype(np.int16 if len(layer) == 0 or layer.max() < 2**15 - 1 else np.int32)
            order = np.argsort(layer, kind="stable")
            local, layer = local[order], layer[order]
            self._scene_cache = (local, cell_keys(local[:, :2], self.s["cell"]), layer, z0)
        local, keys, layer, z0 = self._scene_cache
        # whole layers: a few points outside [z_lo, z_hi], which every caller tests again
        top = np.iinfo(layer.dtype).max
        # (keys of the layers' own type: a float key would convert every layer)
        k_lo, k_hi = (layer.dtype.type(min(max(np.floor((z - z0) / 0.01), -1), top)) for z in (z_lo, z_hi))
        a = np.searchsorted(layer, k_lo, side="left")
        b = np.searchsorted(layer, k_hi, side="right")
        return local[a:b], keys[a:b]

    def raw_xy(self, thin_index: np.ndarray) -> np.ndarray:
        """Plan coordinates of the raw points behind thinned points ``thin_index``."""
        lo = self._raw_starts[thin_index]
        counts = self._raw_starts[thin_index + 1] - lo
        total = int(counts.sum())
        shift = np.repeat(lo - np.r_[0, np.cumsum(counts)[:-1]], counts)
        return self.raw[self._raw_order[shift + np.arange(total)], :2]

    # ---------------------------------------------------------------- chain
    def _big(self, p: Patch) -> bool:
        """Whether a patch is deeper than any tread (a landing or a floor): the
        plane's own extent, whatever its points were labelled."""
        # (a landing seen in part: much bigger and deeper than the treads)
        return p.minor >= self.s["landing_min_depth"] or p.minor >= 1.5 * self._tread_minor

    def _kind(self, p: Patch) -> str:
        if p.floor and id(p) not in self._demoted:
            return "floor"
        return "landing" if self._big(p) else "tread"

    def _small_floor(self, p: Patch) -> bool:
        """A floor-labelled patch no deeper than a tread: a classifier calls the
        rim of a tread or a ceiling's edge floor as often as it sees a real
        floor this small, so its label alone makes it no storey level."""
        return p.floor and id(p) not in self._demoted and not self._big(p)

    def _chain(self, active: list[int], riser: float | None = None) -> list[int]:
        """Longest path (by node weight) through the patches, upward in elevation.

        With ``riser`` (the typical riser of a first chain), a step that is no
        whole number of risers costs in proportion to its misfit beyond 15 %:
        a stray plane next to a step (a ceiling under the arrival slab, a
        stringer top) otherwise weighs as much as the tread it competes with.
        The 15 % leave first and last risers that differ by a floor finish free.
        """
        s = self.s
        P = self.patches
        # a node weighs its area against a well-seen tread's (clutter and stray
        # strips weigh little, so the chain prefers real treads to more nodes)
        tread_areas = [P[i].area for i in active if self._kind(P[i]) == "tread" and P[i].support >= 30]
        ref_area = 0.5 * float(np.quantile(tread_areas, 0.75)) if tread_areas else 1.0
        # (a floor-labelled scrap weighs by its area too: at full weight it would
        # pull the chain off the tread it lies on)
        weight = {i: (1.0 if self._kind(P[i]) != "tread" and not self._small_floor(P[i]) else min(1.0, P[i].area / ref_area))
                  for i in active}
        max_dz = s["max_riser"] * (s["max_missing"] + 1)
        order = sorted(active, key=lambda i: P[i].elevation)
        best = {i: weight[i] for i in order}
        prev: dict[int, int | None] = {i: None for i in order}
        bbox = {i: _bbox(P[i], s["cell"]) for i in order}
        for bi, b in enumerate(order):
            zb = P[b].elevation
            for a in order[:bi]:
                dz = zb - P[a].elevation
                if dz < s["min_riser"] or dz > max_dz:
                    continue
                if P[a].floor and P[b].floor:
                    continue
                gap_max = s["adjacency"] + s["skip_slope"] * max(0.0, dz - s["min_riser"])
                if _bbox_gap(bbox[a], bbox[b]) > gap_max:
                    continue
                if plan_gap(P[a], P[b], s["cell"]) > gap_max:
                    continue
                # (a floor may run on under an open stair)
                if not P[a].floor and (plan_overlap(P[b], P[a]) > s["max_overlap"] or plan_overlap(P[a], P[b]) > s["max_overlap"]):
                    continue
                # prefer real steps to skips over missing treads
                score = best[a] + weight[b] - 0.05 * max(0, round(dz / s["max_riser"]))
                if riser:
                    k = max(1.0, round(dz / riser))
                    score -= 2.0 * max(0.0, abs(dz / riser - k) - 0.15)
                if score > best[b]:
                    best[b], prev[b] = score, a
        if not order:
            return []
        end = max(order, key=lambda i: best[i])
        path = [end]
        while prev[path[-1]] is not None:
            path.append(prev[path[-1]])
        return path[::-1]

    def extract(self, max_stairs: int = 1) -> list[StairParameters]:
        active = list(range(len(self.patches)))
        out = []
        for _ in range(max_stairs):
            path = self._chain(active)
            riser = self._typical_riser(np.diff([self.patches[i].elevation for i in path]))
            if riser is not None:
                path = self._chain(active, riser)
            kinds = [self._kind(self.patches[i]) for i in path]
            if kinds.count("tread") < (2 if self.strict else 1):
                break
            stair = self._accepted(path)
            kept = path
            if stair is None:
                kept, stair = self._accepted_part(path, kinds)
            if stair is not None:
                out.append(stair)
                self.chain_indices.append(self._chain_points(kept))
                self.paths.append(kept)
            # treads are used once (those of a part cut off too: they chained into no
            # stair); floors and landings may serve another chain
            used = {i for i, k in zip(path, kinds) if k == "tread"}
            active = [i for i in active if i not in used]
        return out

    def _accepted(self, path: list[int]) -> StairParameters | None:
        """The stair a chain measures, or None when it is not one (see the checks)."""
        try:
            stair = self._measure(path)
        except ExtractionError as exc:
            log.info("chain of %d patches not measurable: %s", len(path), exc)
            stair = None
        # without labels, a chain must look like a stair: treads seen on at
        # least half its steps, regular plausible risers
        if stair is not None and self.strict and min(self.last_observed) < 0.5:
            stair = None
        # steps are seen as steps: riser faces, or a tread seen whole (see _evidenced)
        if stair is not None and not self.last_evidenced:
            log.info("chain of %d patches shows neither riser faces nor a whole tread: %s", len(path), _describe(stair))
            stair = None
        # a staircase is a regular sequence of building-sized steps, whatever the
        # labels said: what misclassified clutter chains into is not one
        if stair is not None and not _plausible(stair, self.s):
            log.info("chain of %d patches is no plausible stair: %s", len(path), _describe(stair))
            stair = None
        return stair

    def _accepted_part(self, path: list[int], kinds: list[str]) -> tuple[list[int], StairParameters | None]:
        """The longest part of a rejected chain, cut at a storey level or landing, that is a stair.

        A chain may run on past the top (or below the bottom) storey through
        clutter or another storey's surfaces and make the whole implausible;
        the flights up to that level are still the staircase.
        """
        cuts = [j for j in range(1, len(path) - 1) if kinds[j] in ("floor", "landing")]
        parts = sorted({(0, j + 1) for j in cuts} | {(j, len(path)) for j in cuts}, key=lambda ab: ab[0] - ab[1])
        for a, b in parts:
            sub = path[a:b]
            if [self._kind(self.patches[i]) for i in sub].count("tread") < (2 if self.strict else 1):
                continue
            stair = self._accepted(sub)
            if stair is not None:
                log.info("kept %d of the chain's %d patches, cut at a storey level", len(sub), len(path))
                return sub, stair
        return path, None

    def stair_up(self, path) -> np.ndarray:
        """The stair's own up direction: the mean normal of the planes fitted to
        its treads and landings (weighted by their points). Point normals of a
        noisy RGB-D frame scatter too much to give it; whole-patch planes do not."""
        P = self.patches
        acc = np.zeros(3)
        for i in path:
            p = P[i]
            if p.floor or p.support < 30:
                continue
            pts = self.pts[p.index]
            c = pts.mean(axis=0)
            A = np.column_stack([np.ones(len(pts)), pts[:, 0] - c[0], pts[:, 1] - c[1]])
            coef, *_ = np.linalg.lstsq(A, pts[:, 2], rcond=None)
            nrm = np.array([-coef[1], -coef[2], 1.0])
            acc += len(pts) * nrm / np.linalg.norm(nrm)
        if not acc.any():
            return np.array([0.0, 0.0, 1.0])
        return acc / np.linalg.norm(acc)

    def _chain_points(self, path) -> np.ndarray:
        """Indices into the cloud of the points near the chain (for the thesis baseline without labels)."""
        pts = np.vstack([self.pts[self.patches[i].index] for i in path if not self.patches[i].floor])
        lo, hi = pts.min(axis=0) - [0.05, 0.05, 0.3], pts.max(axis=0) + [0.05, 0.05, 0.05]
        local = self.cloud.xyz - self.origin
        return np.flatnonzero(np.all((local >= lo) & (local <= hi), axis=1))

    # ---------------------------------------------------------------- measure
    def _regular(self, path: list[int]) -> list[int]:
        """Drop the patches that sit between steps: a stair rises by
        whole risers, so a patch closer than 0.6 riser to its neighbour (a
        stringer top, a soffit, a shelf, a scrap of ceiling taken for floor) is
        the one of the two that fits the grid of whole risers worse."""
        P = self.patches
        path = list(path)
        for _ in range(len(path)):
            z = np.array([P[i].elevation for i in path])
            gaps = np.diff(z)
            h = self._typical_riser(gaps)
            if h is None:
                return path
            close = np.flatnonzero(gaps < 0.6 * h)
            if len(close) == 0:
                return path
            j = int(close[0])
            # (a landing or a floor too: a plane off the grid of whole risers is
            # no landing, whatever its size or label; a ceiling seen from below
            # is as big as one)
            cands = [k for k in (j, j + 1) if 0 < k < len(path) - 1]
            if not cands:
                return path
            # judged against the patches near the pair, not the chain's foot
            # (over a dozen risers a millimetre's error in h adds up to a good
            # part of the gap between the two), by the median over them: one
            # of those may sit between steps too
            refs = [z[r] for r in range(max(0, j - 3), min(len(z), j + 5)) if r not in (j, j + 1)] or [z[0]]

            def misfit(k):
                r = np.array([(z[k] - zr) / h for zr in refs])
                return (float(np.median(np.abs(r - np.round(r)))), -P[path[k]].support)

            drop = max(cands, key=misfit)
            log.debug("patch at %.3f m sits between steps: dropped", z[drop])
            del path[drop]
        return path

    def _end_face(self, p: Patch, below: bool, h_ref: float):
        """The storey level beyond an end of the chain that no surface showed,
        from the riser face there: a cloud cropped to the stair (or a classifier
        that took the lowest and highest treads for floor) leaves the first
        riser's face standing on a floor that is not in the cloud, and the last
        one rising to it. The face runs from the patch's edge down (or up) one
        riser and stops; a wall or post would go on. Returns (elevation,
        uncertainty, plan centre) or None."""
        s = self.s
        z = self.pts[:, 2]
        vert = self.vertical & ~self.is_floor
        lo, hi = (p.elevation - 1.3 * h_ref, p.elevation - 0.01) if below else (p.elevation + 0.01, p.elevation + 1.3 * h_ref)
        cand = np.flatnonzero(vert & (z > lo) & (z < hi))
        if len(cand) < s["riser_min_points"] or p.support == 0:
            log.debug("end face %s %.3f: %d candidates", below, p.elevation, len(cand))
            return None
        tree = cKDTree(self.pts[p.index, :2])
        reach = 0.08  # the face stands at the patch's edge
        dist, _ = tree.query(self.pts[cand, :2], distance_upper_bound=reach)
        face = cand[np.isfinite(dist)]
        if len(face) < s["riser_min_points"]:
            return None
        # the face's own points whatever their normals: normals lean off the
        # vertical in the last centimetres before an edge, positions do not
        on = np.flatnonzero(~self.is_floor & (z > lo - 0.03) & (z < hi + 0.03))
        d_on, _ = cKDTree(self.pts[face, :2]).query(self.pts[on, :2], distance_upper_bound=0.012)
        ez = z[on[np.isfinite(d_on)]]
        ez = ez[(ez < p.elevation - 0.01) if below else (ez > p.elevation + 0.01)]
        end = float(np.quantile(ez, 0.01 if below else 0.99))
        rise = abs(end - p.elevation)
        # one riser of this stair (a first or last riser differs from the rest by a
        # floor finish at most: a few centimetres)
        if not (s["min_riser"] <= rise <= s["max_riser"]) or abs(rise - h_ref) > 0.25 * h_ref:
            log.debug("end face %s %.3f: rise %.3f", below, p.elevation, rise)
            return None
        # a face covers its height, not a few centimetres of it (a stringer's edge, a nosing)
        occupied = np.histogram(ez, bins=5, range=(min(end, p.elevation), max(end, p.elevation)))[0] > 0
        if occupied.sum() < 4:
            log.debug("end face %s %.3f: covers %d/5", below, p.elevation, occupied.sum())
            return None
        # and it stops: a wall or a post beside the end goes on beyond it
        blo, bhi = (end - 0.25, end - 0.02) if below else (end + 0.02, end + 0.25)
        cand2 = np.flatnonzero(vert & (z > blo) & (z < bhi))
        if len(cand2):
            d2, _ = tree.query(self.pts[cand2, :2], distance_upper_bound=reach)
            if np.isfinite(d2).sum() > 0.3 * len(face):
                log.debug("end face %s %.3f: goes on", below, p.elevation)
                return None
        edge = ez[(ez < end + 0.02) if below else (ez > end - 0.02)]
        unc = max(float(np.std(edge)) / math.sqrt(max(len(edge), 1)), 0.003)
        return end, unc, self.pts[face, :2].mean(axis=0)

    def _typical_riser(self, gaps) -> float | None:
        """Median of the elevation steps that are riser-sized (None if none is)."""
        gaps = np.asarray(gaps, float)
        plausible = gaps[(gaps >= self.s["min_riser"]) & (gaps <= self.s["max_riser"])]
        return float(np.median(plausible)) if len(plausible) else None

    def _close_ends(self, path: list[int]) -> list[int]:
        """Add the storey levels beyond the chain's ends that only riser faces show (see :meth:`_end_face`)."""
        P = self.patches
        # only among labelled stair points: in a whole unlabelled frame the vertical
        # points beyond a chain's end are walls and clutter as often as a riser
        if len(path) < 3 or self.strict:
            return path
        z = np.array([P[i].elevation for i in path])
        h = self._typical_riser(np.diff(z))
        if h is None:
            return path
        path = list(path)

        def small(p):
            # a tread, or a floor-labelled patch no deeper than one (a big floor is a floor)
            return self._kind(p) == "tread" or (p.floor and p.minor < self.s["landing_min_depth"])

        for below in (True, False):
            p = P[path[0] if below else path[-1]]
            if not small(p):
                continue
            found = self._end_face(p, below, h)
            if found is None:
                continue
            elevation, unc, centre = found
            virtual = Patch(
                index=np.zeros(0, np.int64), elevation=float(elevation), sigma=float(unc), cells=np.zeros(0, np.int64),
                centroid=np.asarray(centre, float), axes=np.eye(2), major=0.0, minor=0.0, area=0.0, floor=True,
            )
            if p.floor:
                self._demoted.add(id(p))
            self.patches.append(virtual)
            log.info("storey level not seen %s the stair: %.3f m from the riser face", "below" if below else "above", elevation)
            if below:
                path.insert(0, len(self.patches) - 1)
            else:
                path.append(len(self.patches) - 1)
        return path

    def _measure(self, path: list[int]) -> StairParameters:
        P = self.patches
        path = self._close_ends(self._regular(path))
        kinds = [self._kind(P[i]) for i in path]
        # split the chain into flights: (start patch | None, [tread patches], arrival patch | None)
        flights_nodes = []
        # the chain's first patch is the surface the stair starts from unless it
        # is just another tread (no floor seen below the stair); without labels
        # the chain starts on the floor (a floor cut into strips by the stair's
        # shadow may look no bigger than a tread)
        first_is_start = kinds[0] != "tread" or self.strict
        start = path[0] if first_is_start else None
        treads: list[int] = []
        for i, k in zip(path[1:] if start is not None else path, kinds[1:] if start is not None else kinds):
            if k == "tread":
                treads.append(i)
            else:
                flights_nodes.append((start, treads, i))
                start, treads = i, []
        if treads:
            # the chain ends on a tread-sized patch: nothing above it was seen, so it is the arrival
            arrival = treads.pop()
            flights_nodes.append((start, treads, arrival))
        flights_nodes = self._split_turns(flights_nodes, path, self._reference_riser(flights_nodes))
        # a flight must have a tread to give it a direction; one made only of a
        # riser between two landings is folded into its neighbour's storey levels
        flights_nodes = [f for f in flights_nodes if f[1] or f[0] is None]
        if not flights_nodes or not any(f[1] for f in flights_nodes):
            raise ExtractionError(f"{self.source}: no tread between the storey levels")
        h_ref = self._reference_riser(flights_nodes)
        flights, frames = [], []
        prev_dir = None
        for fn in flights_nodes:
            flight, frame = self._measure_flight(*fn, h_ref=h_ref, prev_dir=prev_dir)
            flights.append(flight)
            frames.append(frame)
            prev_dir = np.array(flight.direction)
        self.last_observed = [fr["observed"] for fr in frames]
        self.last_evidenced = _evidenced(flights, frames)
        # one design: when a flight shows open risers and none shows riser faces, all are open
        if any(f.open_risers for f in flights) and not any(fr["closed_evidence"] for fr in frames):
            import dataclasses

            flights = [dataclasses.replace(f, open_risers=True) for f in flights]
        landings = []
        for fi in range(len(flights_nodes) - 1):
            node = flights_nodes[fi][2]
            landings.append(self._landing(P[node], frames[fi], frames[fi + 1], fi, fi + 1))
        bottom = frames[0]["start_level"]
        top = frames[-1]["end_level"]
        stair_type, turn = classify_stair(flights, landings)
        return StairParameters(
            flights=tuple(flights),
            landings=tuple(landings),
            bottom_elevation=bottom,
            top_elevation=top,
            stair_type=stair_type,
            turn=turn,
            handrail_height=self._handrail(flights, frames),
            point_count=int(self.point_count),
            method="planes",
        )

    def _local_level(self, node, d, n, t_mid, width, s_lo, s_hi):
        """Elevation of a start/arrival surface right at the flight (inside its
        width, within ``[s_lo, s_hi]`` along the run): a floor's elevation at
        its centroid metres away is not the floor the first riser stands on."""
        if node is None:
            return None
        p = self.patches[node]
        xy = self.pts[:, :2]
        sv, tv = xy @ d, xy @ n
        horiz = np.abs(self.normals[:, 2]) >= math.cos(self.s["horizontal_angle"])
        m = horiz & (np.abs(self.pts[:, 2] - p.elevation) < 0.04) & (np.abs(tv - t_mid) < 0.45 * width) & (sv > s_lo) & (sv < s_hi)
        if m.sum() < 20:
            return Measured(p.elevation, p.sigma / math.sqrt(max(p.support, 1)), p.support, p.sigma)
        c, sig, sup = robust_centre(self.pts[m, 2])
        return Measured(c, max(sig, 1e-4) / math.sqrt(sup), sup, sig)

    def _reference_riser(self, flights_nodes) -> float:
        """The riser height of the stair: median of the single-step elevation gaps."""
        P = self.patches
        gaps = []
        for start, treads, arrival in flights_nodes:
            z = [P[i].elevation for i in ([start] if start is not None else []) + treads + [arrival]]
            gaps.extend(np.diff(z))
        gaps = np.asarray([g for g in gaps if g > 0])
        if len(gaps) == 0:
            raise ExtractionError(f"{self.source}: no rise between the patches")
        # the typical single step: the median of the plausible gaps (a stray
        # half-height patch must not set the unit)
        plausible = gaps[(gaps >= self.s["min_riser"]) & (gaps <= self.s["max_riser"])]
        h = float(np.median(plausible)) if len(plausible) else float(np.median(gaps))
        # refine with every gap divided by its whole number of risers
        m = np.maximum(1, np.round(gaps / h))
        return float(gaps.sum() / m.sum())

    def _measure_flight(self, start, treads, arrival, *, h_ref, prev_dir):
        s = self.s
        P = self.patches
        pts = self.pts
        levels_obs = ([P[start].elevation] if start is not None else []) + [P[i].elevation for i in treads] + [P[arrival].elevation]
        gaps = np.diff(levels_obs)
        m = np.maximum(1, np.round(gaps / h_ref)).astype(int)
        if np.any(m > s["max_missing"] + 1):
            raise ExtractionError(f"{self.source}: an elevation gap of {gaps.max():.3f} m is more than {s['max_missing']} missing treads")
        # every level bottom to top, with the missing (occluded) treads inferred
        levels: list[float] = []
        tread_patch: list[int | None] = []  # for tread levels 1..r-1 (index 0 is the start)
        nodes = ([start] if start is not None else []) + list(treads) + [arrival]
        if start is None:
            levels.append(levels_obs[0] - h_ref)
            tread_patch.append(None)
        for j, node in enumerate(nodes[:-1]):
            levels.append(levels_obs[j])
            tread_patch.append(node if (j > 0 or start is None) else None)
            for k in range(1, m[j]):
                levels.append(levels_obs[j] + gaps[j] * k / m[j])
                tread_patch.append(None)
        levels.append(levels_obs[-1])
        if start is None:
            # the first observed level is tread 1
            tread_patch[1] = nodes[0]
        heights = np.diff(levels)
        risers = len(heights)
        tread_ids = [tp for tp in tread_patch[1:] if tp is not None]
        tread_pts = [pts[P[i].index, :2] for i in tread_ids]

        # ---- run direction: the shortest axis of the treads pooled about their own centres
        d = _pooled_minor_axis(tread_pts)
        cents = np.array([P[i].centroid for i in tread_ids])
        if d is None:
            if len(cents) >= 2:
                d = _unit(cents[-1] - cents[0])
            elif prev_dir is not None:
                d = prev_dir
            else:
                d = _unit(P[arrival].centroid - cents[0])
        if len(cents) >= 2:
            sign = np.dot(cents[-1] - cents[0], d)
        else:
            sign = np.dot(P[arrival].centroid - cents[0], d) if self._kind(P[arrival]) != "floor" else np.dot(cents[0] - P[start].centroid, d) if start is not None else 1.0
        d = d if sign >= 0 else -d

        def frame(d):
            n = np.array([-d[1], d[0]])
            return d, n

        raw_tread = {i: self.edge_xy(P[i]) for i in tread_ids}
        # the side edges from the treads' walking surfaces (free above: no wall,
        # stringer or baluster at the tread's level), whatever the points' labels
        walk_tread = {i: self.walking_xy(P[i], d=d) for i in tread_ids}
        walk_tread = {i: w if len(w) >= 10 else raw_tread[i] for i, w in walk_tread.items()}
        riser_pos = None
        for _ in range(3):
            d, n = frame(d)
            # tread edges along the run and across it
            fronts, backs, lefts, rights = [], [], [], []
            for tp in tread_patch[1:]:
                if tp is None:
                    fronts.append(np.nan), backs.append(np.nan), lefts.append(np.nan), rights.append(np.nan)
                    continue
                a, b = robust_extent(raw_tread[tp] @ d)
                l, r = robust_extent(walk_tread[tp] @ n)
                fronts.append(a), backs.append(b), lefts.append(l), rights.append(r)
            fronts, backs = np.array(fronts), np.array(backs)
            widths = np.array(rights) - np.array(lefts)
            ok = np.isfinite(widths)
            # the treads of a flight share their side edges: pool them, the
            # quantiles of thousands of points are far steadier than of hundreds
            pooled_t = np.concatenate([walk_tread[i] @ n for i in tread_ids])
            # a handful of points from the extremes: railings and balusters shade
            # the outer centimetres of the treads, so the density there is low
            # and quantile edges that assume even cover would cut it off
            q = float(np.clip(2.0 / len(pooled_t), 0.0002, 0.02))
            t_lo, t_hi = robust_extent(pooled_t, q)
            width_v, t_mid = t_hi - t_lo, 0.5 * (t_lo + t_hi)
            width_sigma = width_v * math.sqrt(2 * q / len(pooled_t))
            log.debug("width %.3f from %d tread points (edges %.3f %.3f; per tread %s)", width_v, len(pooled_t),
                      t_lo, t_hi, np.round(np.c_[lefts, rights][ok], 3).tolist())
            # predicted riser positions from the tread edges: riser i stands under
            # the front edge (nosing) of tread i + 1; a tread's back edge, often
            # hidden under the next nosing, only where there is no front edge
            pred = np.full(risers, np.nan)
            for i in range(risers):
                if i + 1 <= risers - 1 and np.isfinite(fronts[i]):
                    pred[i] = fronts[i]
                elif i >= 1 and np.isfinite(backs[i - 1]):
                    pred[i] = backs[i - 1]
            pred = _fill_linear(pred)
            g_pred = float(np.nanmedian(np.diff(pred))) if risers >= 2 else 0.28
            g_pred = g_pred if np.isfinite(g_pred) and g_pred > 0.05 else 0.28
            # riser faces: vertical points facing along the run, in the riser's
            # elevation band, inside the flight's width, near the predicted position
            xy = pts[:, :2]
            sv, tv, zv = xy @ d, xy @ n, pts[:, 2]
            facing = self.vertical & (np.abs(self.normals[:, :2] @ d) > 0.8) & ~self.is_floor
            lateral = np.abs(tv - t_mid) < 0.42 * width_v
            riser_pos = pred.copy()
            riser_sigma = np.full(risers, 0.004)
            riser_support = np.zeros(risers, int)
            groups: dict[int, np.ndarray] = {}

            upper = np.zeros(risers, bool)
            lower_found = upper_found = 0

            def search(i, centre):
                lo, hi = levels[i], levels[i + 1]
                # the lower part of the riser face first: a nosing bar's front
                # face stands proud of the riser in the top few centimetres. Seen
                # from below, only the top part shows; it is then a nosing line
                # (like a tread's front edge) until the nosing is known
                near = facing & lateral & (np.abs(sv - centre) < 0.45 * g_pred)
                sel = np.flatnonzero(near & (zv > lo + 0.15 * (hi - lo)) & (zv < hi - 0.4 * (hi - lo)))
                upper[i] = len(sel) < s["riser_min_points"]
                if upper[i]:
                    sel = np.flatnonzero(near & (zv >= hi - 0.4 * (hi - lo)) & (zv < hi - 0.05 * (hi - lo)))
                if len(sel) < s["riser_min_points"]:
                    return False
                c, sig, sup = robust_centre(sv[sel])
                riser_pos[i], riser_sigma[i], riser_support[i] = c, max(sig, 1e-3) / math.sqrt(sup), sup
                groups[i] = xy[sel[np.abs(sv[sel] - c) <= 3 * max(sig, 1e-3)]]
                return True

            for i in range(risers):
                search(i, pred[i])
            found = riser_support > 0
            idx = np.arange(risers)
            if found.sum() >= 2 and not found.all():
                # risers the tread edges placed badly (sparse treads): look again
                # where the measured risers say they should be
                line = np.polyfit(idx[found], riser_pos[found], 1)
                for i in idx[~found]:
                    search(i, np.polyval(line, i))
                found = riser_support > 0
            lower_found = int(np.count_nonzero((riser_support > 0) & ~upper))
            upper_found = int(np.count_nonzero((riser_support > 0) & upper))
            riser_pos, riser_sigma = self._settle_risers(riser_pos, riser_sigma, riser_support, upper, pred, fronts,
                                                         tread_patch, arrival, d, n, t_mid, width_v, g_pred)
            groups = list(groups.values())
            d_new = _pooled_minor_axis(groups, min_ratio=20.0) if sum(len(g) for g in groups) >= 40 and len(groups) >= 2 else None
            if d_new is None:
                break
            d_new = d_new if d_new @ d >= 0 else -d_new
            if np.degrees(np.arccos(np.clip(d_new @ d, -1, 1))) > 15:
                break
            converged = np.arccos(np.clip(d_new @ d, -1, 1)) < 1e-5
            d = d_new
            if converged:
                break
        d, n = frame(d)
        # the width, once more in the final frame, from the treads and the riser
        # faces together: balusters and walls shade the ends of the treads from
        # a scanner, while it sees the risers across their whole width
        xy = pts[:, :2]
        sv, tv, zv = xy @ d, xy @ n, pts[:, 2]
        facing = self.vertical & (np.abs(self.normals[:, :2] @ d) > 0.8) & ~self.is_floor
        side = [walk_tread[i] @ n for i in tread_ids]
        # (not the first and top risers: there the face may run on into a
        # landing's edge, wider than the flight)
        for i in np.flatnonzero(riser_support[1:-1] > 0) + 1:
            lo, hi = levels[i], levels[i + 1]
            sel = np.flatnonzero(
                facing & (zv > lo + 0.15 * (hi - lo)) & (zv < hi - 0.4 * (hi - lo))
                & (np.abs(sv - riser_pos[i]) < 0.015 + 3 * riser_sigma[i] * math.sqrt(max(riser_support[i], 1)))
                & (np.abs(tv - t_mid) < 0.5 * width_v + 0.04)
            )
            if len(sel):
                # (a wall a classifier called stair, seen beside the riser, runs on up
                # past the tread above; the riser stops under it)
                rxy = self.raw_xy(sel)
                side.append(rxy[self.free_above(rxy, hi, d)] @ n)
        pooled_t = np.concatenate(side)
        # the second point from either end: the rims are so thinly covered that
        # any quantile which assumes even cover would cut them off
        q = float(np.clip(2.0 / len(pooled_t), 0.0002, 0.02))
        t_lo, t_hi = robust_extent(pooled_t, q)
        width_v, t_mid = t_hi - t_lo, 0.5 * (t_lo + t_hi)
        width_sigma = width_v * math.sqrt(2 * q / len(pooled_t))
        log.debug("riser positions %s (predicted %s, support %s)", np.round(riser_pos, 3).tolist(), np.round(pred, 3).tolist(), riser_support.tolist())
        # the start and arrival surfaces measured where the flight meets them
        start_level = self._local_level(start, d, n, t_mid, width_v, riser_pos[0] - 0.5, riser_pos[0] - 0.03)
        end_level = self._local_level(arrival, d, n, t_mid, width_v, riser_pos[-1] + 0.03, riser_pos[-1] + 0.5)
        if start_level is not None:
            levels[0] = start_level.value
        else:
            h_spread = float(np.std(np.diff(levels[1:]))) if len(levels) > 2 else 0.005
            start_level = Measured(levels[0], max(h_spread, 0.003), 0, 0.0)
        levels[-1] = end_level.value
        heights = np.diff(levels)
        goings = np.diff(riser_pos)
        if risers >= 2 and (np.any(goings <= 0.02) or np.any(goings > 2 * s["max_going"])):
            raise ExtractionError(f"{self.source}: goings {np.round(goings, 3).tolist()} m are not a flight")
        # width: robust tread edges across the run, median over the treads
        w_ok = widths[ok]
        width = Measured(
            width_v,
            max(spread_uncertainty(w_ok, floor=width_sigma), width_sigma) if len(w_ok) >= 2 else max(width_sigma, 0.005),
            int(len(w_ok)),
            float(np.std(w_ok)) if len(w_ok) >= 2 else 0.0,
        )
        level_sigma = [P[i].sigma / math.sqrt(max(P[i].support, 1)) for i in nodes]
        h_unc = spread_uncertainty(heights, floor=float(np.sqrt(2) * np.mean(level_sigma)))
        riser_height = Measured(float(np.mean(heights)), h_unc, int(risers), float(np.std(heights)))
        if len(goings):
            going = Measured(
                float(np.mean(goings)),
                spread_uncertainty(goings, floor=float(np.sqrt(2) * np.mean(riser_sigma))),
                int(len(goings)),
                float(np.std(goings)),
            )
        else:
            going = Measured(float("nan"), float("nan"), 0, 0.0)
        start_xy = riser_pos[0] * d + t_mid * n
        end_xy = riser_pos[-1] * d + t_mid * n
        o = self.origin
        winder = self._is_winder(tread_ids, d, n, t_mid, width_v)
        flight = Flight(
            risers=int(risers),
            treads=int(risers - 1),
            riser_heights=tuple(float(h) for h in heights),
            goings=tuple(float(g) for g in goings),
            riser_height=riser_height,
            going=going,
            width=width,
            direction=(float(d[0]), float(d[1])),
            start=(float(start_xy[0] + o[0]), float(start_xy[1] + o[1]), float(levels[0] + o[2])),
            end=(float(end_xy[0] + o[0]), float(end_xy[1] + o[1]), float(levels[-1] + o[2])),
            winder=winder,
            open_risers=self._open_risers(tread_ids, lower_found, upper_found, risers, start),
        )
        o2 = self.origin[2]
        # the share of a whole tread (width by going) that the best-seen tread covers
        tread_area = width_v * float(np.mean(goings)) if len(goings) else float("nan")
        best_cover = max((P[i].area for i in tread_ids), default=0.0) / tread_area if tread_area > 0 else 0.0
        frame_info = dict(
            faces=lower_found + upper_found,
            best_cover=float(best_cover),
            observed=len(tread_ids) / max(risers - 1, 1),
            closed_evidence=lower_found > 0.3 * risers,
            d=d, n=n, t_mid=t_mid, width=width_v, s0=riser_pos[0], s1=riser_pos[-1], levels=levels,
            start_level=Measured(start_level.value + o2, start_level.uncertainty, start_level.support, start_level.residual),
            end_level=Measured(end_level.value + o2, end_level.uncertainty, end_level.support, end_level.residual),
        )
        return flight, frame_info

    def _settle_risers(self, face, face_sigma, face_support, upper, pred, fronts, tread_patch, arrival, d, n, t_mid, width, g):
        """Every riser's plan position from what was seen of it.

        Two kinds of evidence: the riser's face (vertical points facing the run),
        and the front edge (nosing) of the tread above it, shifted by the nosing
        measured where both are seen (for the top riser, the front edge of the
        arrival surface). A robust line through them gives the flight's regular
        spacing; a face or an edge far off that line is something else (a
        tread seen in part, a stray vertical surface) and the line stands in.

        Returns the positions along the run and their standard uncertainties.
        """
        P = self.patches
        risers = len(face)
        idx = np.arange(risers)
        face = np.array(face, float)
        seen = face_support > 0
        found = seen & ~upper  # faces seen low down: the riser itself
        nose = seen & upper  # only their tops: possibly a nosing bar's front

        def good(i):
            return i < risers - 1 and tread_patch[i + 1] is not None and P[tread_patch[i + 1]].support >= 20 and np.isfinite(fronts[i])

        strong = found & (face_support >= 30)
        edge = np.array([fronts[i] if good(i) else np.nan for i in idx])
        arrival_edge = np.nan
        if P[arrival].support:
            axy = self.edge_xy(P[arrival])
            a_s, a_t = axy @ d, axy @ n
            near = (np.abs(a_t - t_mid) < 0.42 * width) & (a_s > pred[-1] - 0.5 * g)
            if near.sum() >= 20:
                arrival_edge = robust_extent(a_s[near], float(np.clip(2.0 / near.sum(), 0.0002, 0.02)))[0]
        # the nosing: how far a tread's front edge stands proud of the riser under
        # it, from the faces seen with their treads; without faces, from the top
        # riser (the arrival's edge has no nosing) against the treads' spacing
        nosing = [face[i] - fronts[i] for i in idx[found] if good(i)]
        if not nosing and found.any() and nose.any():
            # faces low down on some risers and only at the top on others
            line = np.polyfit(idx[found], face[found], 1) if len(np.unique(idx[found])) >= 2 else None
            if line is not None:
                nosing = list(np.polyval(line, idx[nose]) - face[nose])
        shift = float(np.median(nosing)) if nosing else 0.0
        ok_edge = np.isfinite(edge)
        if not nosing and np.isfinite(arrival_edge) and len(np.unique(idx[ok_edge])) >= 2:
            top = np.polyval(np.polyfit(idx[ok_edge], edge[ok_edge], 1), risers - 1)
            if -0.01 <= arrival_edge - top <= 0.06:
                shift = float(arrival_edge - top)
        edge = edge + shift
        # the tops of riser faces are nosing lines too
        face[nose] += shift
        found = seen
        edge[-1] = arrival_edge
        # the line: through the strong faces when there are enough, else through everything seen
        if strong.sum() >= 3:
            xi, xv = idx[strong], face[strong]
        else:
            xi = np.r_[idx[found], idx[np.isfinite(edge)]]
            xv = np.r_[face[found], edge[np.isfinite(edge)]]
        tol = max(0.05 * g, 0.012)
        if len(np.unique(xi)) >= 2:
            # Theil-Sen: one riser found in the wrong place must not tilt the line
            line = _theil_sen(xi, xv)
            keep = np.abs(xv - np.polyval(line, xi)) <= tol
            if len(np.unique(xi[keep])) >= 2:
                line = np.polyfit(xi[keep], xv[keep], 1)
            ref = np.polyval(line, idx)
        else:
            ref = np.where(found, face, np.where(np.isfinite(edge), edge, pred))
        out = ref.copy()
        sigma = np.full(risers, 0.02)
        for i in idx:
            if found[i] and abs(face[i] - ref[i]) <= tol:
                out[i], sigma[i] = face[i], face_sigma[i]
            elif np.isfinite(edge[i]) and abs(edge[i] - ref[i]) <= tol:
                out[i], sigma[i] = edge[i], 0.006
        return out, sigma

    def _is_winder(self, tread_ids, d, n, t_mid, width) -> bool:
        """Winders: treads whose long edges are not square to the run (wedges
        turning the flight); at least two clearly oriented treads must say so."""
        P = self.patches
        skew = 0
        for i in tread_ids:
            p = P[i]
            if p.support < 30 or p.major < 2.0 * p.minor:
                continue
            if abs(float(p.axes[0] @ d)) > math.sin(math.radians(15)):
                skew += 1
        return skew >= 2

    def _landing(self, p: Patch, frame, frame_above, below: int, above: int) -> Landing:
        """A landing's outline: the rectangle, square to the flight below, that
        holds what was seen of it and the two riser lines it joins (a landing
        seen only in part still spans from one flight to the next)."""
        xy = self.edge_xy(p) if p.support else np.zeros((0, 2))
        d, n = frame["d"], frame["n"]
        s0, s1 = robust_extent(xy @ d) if len(xy) >= 10 else (np.inf, -np.inf)
        t0, t1 = robust_extent(xy @ n) if len(xy) >= 10 else (np.inf, -np.inf)
        ends = []
        for fr, s_at in ((frame, frame["s1"]), (frame_above, frame_above["s0"])):
            for side in (-0.5, 0.5):
                ends.append(s_at * fr["d"] + (fr["t_mid"] + side * fr["width"]) * fr["n"])
        ends = np.array(ends)
        s0, s1 = min(s0, float((ends @ d).min())), max(s1, float((ends @ d).max()))
        t0, t1 = min(t0, float((ends @ n).min())), max(t1, float((ends @ n).max()))
        corners = [s0 * d + t0 * n, s1 * d + t0 * n, s1 * d + t1 * n, s0 * d + t1 * n]  # CCW: (d, n) is right-handed
        o = self.origin
        outline = tuple((float(c[0] + o[0]), float(c[1] + o[1])) for c in corners)
        return Landing(
            elevation=Measured(p.elevation + o[2], p.sigma / math.sqrt(max(p.support, 1)), p.support, p.sigma),
            outline=outline,
            flight_below=below,
            flight_above=above,
        )

    def _handrail(self, flights, frames) -> Measured | None:
        """Height of the handrail's top above the pitch line (the line of the nosings)."""
        if len(self.railing) < 20:
            return None
        values = []
        for f, fr in zip(flights, frames):
            if f.risers < 2 or fr["s1"] - fr["s0"] < 0.1:
                continue
            xy = self.railing[:, :2]
            s, t, z = xy @ fr["d"], xy @ fr["n"], self.railing[:, 2]
            sel = (s > fr["s0"]) & (s < fr["s1"]) & (np.abs(t - fr["t_mid"]) < fr["width"] / 2 + 0.3)
            if sel.sum() < 20:
                continue
            lv = fr["levels"]
            # nosing of tread 1 at (s0, level 1); top nosing at (s1, top level)
            slope = (lv[-1] - lv[1]) / (fr["s1"] - fr["s0"])
            h = z[sel] - (lv[1] + (s[sel] - fr["s0"]) * slope)
            # a handrail stands 0.5-1.5 m above the pitch line; rails of the
            # storey above over the same plan are not this flight's
            plausible = (h > 0.3) & (h < 1.5)
            h = h[plausible]
            if len(h) < 20:
                continue
            # the rail is the densest height (balusters spread evenly below it,
            # the next flight's rail passes at other heights); a scanner sees its
            # top face, and from below its bottom face too: the centre line is
            # between the two, else half a typical rail under the top
            from scipy.ndimage import gaussian_filter1d

            edges = np.arange(0.3, 1.5 + 0.005, 0.005)
            dens = gaussian_filter1d(np.histogram(h, bins=edges)[0].astype(float), 1.5)
            from scipy.signal import find_peaks

            k = int(np.argmax(dens))
            peaks, _ = find_peaks(dens, height=0.3 * dens[k])
            step = edges[1] - edges[0]
            partner = [p_ for p_ in peaks if 0.025 <= abs(p_ - k) * step <= 0.08]
            if partner:
                other = max(partner, key=lambda p_: dens[p_])
                centre = 0.5 * (edges[k] + edges[other]) + 0.5 * step
            else:
                centre = edges[k] + 0.5 * step - 0.02
            values.append((float(centre), int(sel.sum())))
        if not values:
            return None
        v = np.array([a for a, _ in values])
        return Measured(float(np.mean(v)), spread_uncertainty(v, floor=0.005), int(sum(b for _, b in values)), float(np.std(v)))


# --------------------------------------------------------------------------- helpers
def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    nv = np.linalg.norm(v)
    if nv == 0:
        raise ExtractionError("cannot tell the run direction")
    return v / nv


def _pooled_minor_axis(groups, min_ratio: float = 2.5) -> np.ndarray | None:
    """The plan direction of least spread of point groups, each about its own centre.

    For treads that is the run direction (treads are wider than deep); for riser
    faces it is their normal. ``None`` when the spread is too round to tell.
    """
    groups = [g for g in groups if len(g) >= 3]
    if not groups:
        return None
    cov = np.zeros((2, 2))
    for g in groups:
        c = g - g.mean(axis=0)
        cov += c.T @ c
    w, v = np.linalg.eigh(cov)
    if w[0] <= 0 or w[1] / max(w[0], 1e-18) < min_ratio:
        return None
    return v[:, 0]


def _theil_sen(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Robust line ``(slope, intercept)``: the median of the pairwise slopes."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    i, j = np.triu_indices(len(x), 1)
    ok = x[j] != x[i]
    slope = float(np.median((y[j] - y[i])[ok] / (x[j] - x[i])[ok]))
    return np.array([slope, float(np.median(y - slope * x))])


def _fill_linear(values: np.ndarray) -> np.ndarray:
    """Fill NaNs by linear inter/extrapolation over the index."""
    v = np.array(values, float)
    ok = np.isfinite(v)
    if ok.all() or not ok.any():
        return v
    idx = np.arange(len(v))
    if ok.sum() == 1:
        return np.where(ok, v, v[ok][0])
    coef = np.polyfit(idx[ok], v[ok], 1)
    filled = np.interp(idx, idx[ok], v[ok])
    out = idx < idx[ok].min()
    out |= idx > idx[ok].max()
    filled[out] = np.polyval(coef, idx[out])
    return np.where(ok, v, filled)


def _bbox(p: Patch, cell: float) -> np.ndarray:
    from .geometry import _keys_ij

    ij = _keys_ij(p.cells)
    return np.r_[ij.min(axis=0) * cell, (ij.max(axis=0) + 1) * cell]


def _bbox_gap(a: np.ndarray, b: np.ndarray) -> float:
    dx = max(0.0, max(a[0], b[0]) - min(a[2], b[2]))
    dy = max(0.0, max(a[1], b[1]) - min(a[3], b[3]))
    return math.hypot(dx, dy)


def _describe(stair: StairParameters) -> str:
    return ", ".join(f"{f.risers} risers of {f.riser_height.value:.3f} m" for f in stair.flights)


def _plausible(stair: StairParameters, s) -> bool:
    """Whether measured flights make a staircase: enough risers, each flight's
    risers regular and of building size, goings and width of building size."""
    if sum(f.risers for f in stair.flights) < s["min_risers"]:
        return False
    for f in stair.flights:
        if not (max(s["min_riser"], s["min_mean_riser"]) <= f.riser_height.value <= s["max_riser"]):
            return False
        if f.riser_height.residual > 0.03:
            return False
        if f.treads and not (s["min_going"] <= f.going.value <= s["max_going"]):
            return False
        if f.width.value < 0.3:
            return False
    return True


def _evidenced(flights, frames, min_faces: float = 0.3, min_cover: float = 0.5) -> bool:
    """Whether the steps were seen as steps: riser faces (or tread plates' front
    faces) at ``min_faces`` of the risers, or at least one tread seen over
    ``min_cover`` of its width by going. A scanner in front of or below a flight
    sees its risers, one above it sees whole treads; a run of small horizontal
    scraps with nothing vertical between them (a chair's seat, a table top and
    a shelf, labelled stair) shows neither, whatever its elevations."""
    risers = sum(f.risers for f in flights)
    faces = sum(fr["faces"] for fr in frames)
    return faces >= min_faces * risers or max(fr["best_cover"] for fr in frames) >= min_cover


def classify_stair(flights, landings=()) -> tuple[str, str]:
    """IFC stair type and turn ("left", "right", "none") from the flight directions.

    Turns between consecutive flights are rounded to quarter turns:
    one flight: straight; two flights: 0 -> two straight, 90 -> quarter turn,
    180 -> half turn; three flights turning 90 twice -> two quarter turn;
    four flights turning 90 three times -> three quarter turn. A winder flight
    (no landing, treads not rectangles) makes it a winding stair.
    """
    if not flights:
        return "NOTDEFINED", "none"
    turns = []
    for a, b in zip(flights[:-1], flights[1:]):
        da, db = np.array(a.direction), np.array(b.direction)
        turns.append(math.degrees(math.atan2(da[0] * db[1] - da[1] * db[0], float(da @ db))))
    quarters = [int(round(t / 90.0)) for t in turns]
    for i, q in enumerate(quarters):
        if abs(q) == 2:
            # a half turn has no angular sense: the next flight lies to the left or right
            a, b = flights[i], flights[i + 1]
            da = np.array(a.direction)
            off = np.array(b.start[:2]) - np.array(a.end[:2])
            quarters[i] = 2 if da[0] * off[1] - da[1] * off[0] >= 0 else -2
    total = sum(quarters)
    turn = "none" if total == 0 else ("left" if total > 0 else "right")
    if any(f.winder for f in flights):
        return ("QUARTER_WINDING_STAIR" if abs(total) <= 1 else "HALF_WINDING_STAIR"), turn
    n = len(flights)
    mags = [abs(q) for q in quarters]
    if n == 1:
        return "STRAIGHT_RUN_STAIR", "none"
    if n == 2:
        return {0: "TWO_STRAIGHT_RUN_STAIR", 1: "QUARTER_TURN_STAIR", 2: "HALF_TURN_STAIR"}.get(mags[0], "NOTDEFINED"), turn
    same_sign = len({q > 0 for q in quarters if q}) <= 1
    if n == 3 and mags == [1, 1] and same_sign:
        return "TWO_QUARTER_TURN_STAIR", turn
    if n == 4 and mags == [1, 1, 1] and same_sign:
        return "THREE_QUARTER_TURN_STAIR", turn
    if all(m == 0 for m in mags):
        return "TWO_STRAIGHT_RUN_STAIR", "none"
    return "NOTDEFINED", turn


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
    import json

    from ..atomic import write_text
    from ..errors import NoStairFound, ReadError
    from ..io import read
    from ..types import SCHEMA_VERSION, to_dict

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


def _default_settings() -> dict:
    """The planes method's settings at their defaults (the keyword arguments of :func:`extract_stair`)."""
    import inspect

    skip = {"method", "thesis_cell", "thesis_group_gap", "name"}
    return {
        k: p.default
        for k, p in inspect.signature(extract_stair).parameters.items()
        if p.kind is p.KEYWORD_ONLY and k not in skip
    }
