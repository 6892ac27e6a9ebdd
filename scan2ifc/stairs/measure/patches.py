"""The horizontal patches of a staircase and what kind of surface each is.

:func:`find_patches`: the horizontal planar patches of a :class:`~.scene.Scene`
(:func:`~scan2ifc.stairs.geometry.horizontal_patches`), less the downward
faces seen from below (:func:`drop_undersides`), with coplanar pieces joined
(:func:`merge_coplanar`), in a :class:`PatchSet` that also tells a patch's
kind (floor, landing or tread).
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import Patch, _keys_ij, fit_patch, horizontal_patches, plan_gap
from .scene import Scene
from .settings import ExtractionSettings

#: a patch with at least this many points is well seen (its extent and orientation can be trusted)
WELL_SEEN = 30
#: a patch whose plan extent is this many times its depth is clearly longer than deep
LONG_RATIO = 2.0
#: a well-seen tread is at least this long (metres)
MIN_TREAD_LENGTH = 0.4
#: what stands this far (metres) over a patch, in elevation, covers it from above...
UNDER_GAP_MIN, UNDER_GAP_MAX = 0.015, 0.35
#: ...and over more than this share of its plan cells makes it an underside
UNDER_COVER = 0.5
#: coplanar patches lie within this many level half-bands of each other...
MERGE_BANDS = 1.5
#: ...and closer than this in plan (metres) are one surface
MERGE_GAP = 0.3
#: quantile of the treads' depths that is the depth of a well-seen tread
TREAD_DEPTH_QUANTILE = 0.9
#: the tread depth assumed when no tread is seen well (metres)
DEFAULT_TREAD_DEPTH = 0.3
#: a patch this many times deeper than a well-seen tread is a landing (or floor)
LANDING_DEPTH_RATIO = 1.5


class PatchSet:
    """The patches of one extraction, by index, and their kinds.

    The one mutable thing of an extraction, on purpose and in two ways only:
    :meth:`add` appends a patch nobody saw (an occluded landing, a storey level
    beyond the chain's ends), and :meth:`demote` marks a floor-labelled patch
    as a tread. Both hold for the rest of the extraction (the chains after it
    see them too), and paths are lists of indices into it.

    undersides : the downward faces dropped (they tell open risers: tread plates).
    tread_minor : the depth of a well-seen tread (metres).
    """

    def __init__(self, patches: list[Patch], undersides: list[Patch], settings: ExtractionSettings):
        self.patches = patches
        self.undersides = tuple(undersides)
        self.landing_min_depth = settings.landing_min_depth
        # what a tread looks like here: landings are patches well beyond it
        tread_like = [p for p in patches if not p.floor and p.minor < settings.landing_min_depth and p.support >= WELL_SEEN]
        # (the best-seen treads: upper treads seen at grazing angles are mere strips)
        self.tread_minor = float(np.quantile([p.minor for p in tread_like], TREAD_DEPTH_QUANTILE)) if tread_like else DEFAULT_TREAD_DEPTH
        self._demoted: set[int] = set()  # floor-labelled patches found to be treads (ids)

    def __getitem__(self, i: int) -> Patch:
        return self.patches[i]

    def __len__(self) -> int:
        return len(self.patches)

    def add(self, patch: Patch) -> int:
        """Append an inferred patch; its index."""
        self.patches.append(patch)
        return len(self.patches) - 1

    def demote(self, p: Patch) -> None:
        """Take a floor-labelled patch for a tread from now on."""
        self._demoted.add(id(p))

    def big(self, p: Patch) -> bool:
        """Whether a patch is deeper than any tread (a landing or a floor): the
        plane's own extent, whatever its points were labelled."""
        # (a landing seen in part: much bigger and deeper than the treads)
        return p.minor >= self.landing_min_depth or p.minor >= LANDING_DEPTH_RATIO * self.tread_minor

    def kind(self, p: Patch) -> str:
        """"floor", "landing" or "tread"."""
        if p.floor and id(p) not in self._demoted:
            return "floor"
        return "landing" if self.big(p) else "tread"

    def small_floor(self, p: Patch) -> bool:
        """A floor-labelled patch no deeper than a tread: a classifier calls the
        rim of a tread or a ceiling's edge floor as often as it sees a real
        floor this small, so its label alone makes it no storey level."""
        return p.floor and id(p) not in self._demoted and not self.big(p)


def well_seen(p: Patch) -> bool:
    """Enough points for a patch's extent and orientation to count."""
    return p.support >= WELL_SEEN


def reliable(p: Patch) -> bool:
    """A tread patch whose orientation can be trusted: enough points, clearly longer than deep."""
    return p.support >= WELL_SEEN and p.major >= LONG_RATIO * max(p.minor, 1e-3) and p.major >= MIN_TREAD_LENGTH


def find_patches(scene: Scene, settings: ExtractionSettings) -> PatchSet:
    """The horizontal patches of the scene, undersides dropped and coplanar pieces joined."""
    patches = horizontal_patches(
        scene.pts,
        scene.normals,
        floor_mask=scene.is_floor if scene.labelled else None,
        horizontal_angle=settings.horizontal_angle,
        level_bin=settings.level_bin,
        level_band=settings.level_band,
        cell=settings.cell,
        min_patch_points=settings.min_patch_points,
    )
    kept, undersides = drop_undersides(patches, settings.landing_min_depth)
    return PatchSet(merge_coplanar(scene.pts, kept, settings), undersides, settings)


def drop_undersides(patches: list[Patch], landing_min_depth: float) -> tuple[list[Patch], list[Patch]]:
    """The patches less the downward faces the scanner saw from below (landing
    soffits, nosing bars, tread plates), and those faces.

    A horizontal patch with another patch a few centimetres above it over most
    of its plan is the bottom of a slab. The patch above may be a floor: the
    ceiling under the storey slab the flight arrives at, which a classifier may
    take for stair, is no step (nobody walks with a floor 35 cm over their
    head). A patch labelled floor is judged the same way, but only under a slab
    (a floor or a landing-deep plane): that ceiling is called floor as often as
    stair, while the floor seen on under an open flight's treads is a floor."""
    out, undersides = [], []
    for p in patches:
        # covered by the surfaces above taken together, not by one of them: a
        # soffit that runs on under the last tread (a plate's underside at the
        # landing soffit's level) has the tread over one part of it and the
        # storey slab over the rest, and neither covers most of it alone
        above = []
        for q in patches:
            if q is p:
                continue
            if p.floor and not (q.floor or q.minor >= landing_min_depth):
                continue
            if UNDER_GAP_MIN < q.elevation - p.elevation < UNDER_GAP_MAX and len(q.cells):
                above.append(q.cells)
        under = bool(above) and len(p.cells) > 0 and float(np.isin(p.cells, np.concatenate(above)).mean()) > UNDER_COVER
        if under:
            undersides.append(p)
        else:
            out.append(p)
    return out, undersides


def merge_coplanar(pts: np.ndarray, patches: list[Patch], settings: ExtractionSettings,
                   merge_gap: float = MERGE_GAP) -> list[Patch]:
    """Join patches at one elevation that nearly touch in plan: a landing cut
    in two by a railing post's shadow is one landing. Sorted by elevation."""
    n = len(patches)
    parent = list(range(n))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    band = MERGE_BANDS * settings.level_band
    for i in range(n):
        for j in range(i + 1, n):
            a, b = patches[i], patches[j]
            if a.floor != b.floor or abs(a.elevation - b.elevation) > band:
                continue
            if bbox_gap(bbox(a, settings.cell), bbox(b, settings.cell)) > merge_gap:
                continue
            if plan_gap(a, b, settings.cell) <= merge_gap:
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
        merged = fit_patch(pts, idx, settings.cell, patches[members[0]].floor)
        out.extend([merged] if merged is not None else [patches[i] for i in members])
    out.sort(key=lambda p: p.elevation)
    return out


def bbox(p: Patch, cell: float) -> np.ndarray:
    """Plan bounding box ``(x0, y0, x1, y1)`` of a patch's cells."""
    ij = _keys_ij(p.cells)
    return np.r_[ij.min(axis=0) * cell, (ij.max(axis=0) + 1) * cell]


def bbox_gap(a: np.ndarray, b: np.ndarray) -> float:
    """Plan distance between two bounding boxes (0 when they overlap)."""
    dx = max(0.0, max(a[0], b[0]) - min(a[2], b[2]))
    dy = max(0.0, max(a[1], b[1]) - min(a[3], b[3]))
    return math.hypot(dx, dy)
