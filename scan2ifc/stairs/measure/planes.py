"""The planes method end to end: scene, patches, chains, and the stairs they measure."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import partial

import numpy as np

from ...types import PointCloud, StairParameters
from .acceptance import accepted, accepted_part
from .chain import chain_points, longest_chain, typical_riser
from .patches import PatchSet, find_patches
from .scene import Scene, build_scene
from .settings import ExtractionSettings
from .stair import measure_chain

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class PlanesResult:
    """The stairs found, and per stair the chain it was measured on (indices into
    ``patches``) and the cloud's points near it (for the thesis baseline without labels)."""

    stairs: tuple[StairParameters, ...]
    paths: tuple[list[int], ...]
    chain_indices: tuple[np.ndarray, ...]
    scene: Scene
    patches: PatchSet


def measure_planes(cloud: PointCloud, labels: np.ndarray | None, index: np.ndarray, settings: ExtractionSettings,
                   *, strict: bool = False, max_stairs: int = 1) -> PlanesResult:
    """Up to ``max_stairs`` stairs among the points ``index`` of ``cloud``.

    ``strict`` (without labels): a chain starts on the floor, has treads on at
    least two steps and half its steps, and is closed by no riser faces beyond its ends.
    """
    scene = build_scene(cloud, labels, index, settings, strict=strict)
    ps = find_patches(scene, settings)
    log.debug("%d horizontal patches", len(ps))
    measure = partial(measure_chain, scene, ps, settings=settings)
    min_treads = 2 if strict else 1
    active = list(range(len(ps)))
    stairs, paths, chains = [], [], []
    for _ in range(max_stairs):
        path = longest_chain(ps, settings, active)
        riser = typical_riser(np.diff([ps[i].elevation for i in path]), settings)
        if riser is not None:
            path = longest_chain(ps, settings, active, riser)
        kinds = [ps.kind(ps[i]) for i in path]
        if kinds.count("tread") < min_treads:
            break
        stair = accepted(measure, path, settings, strict)
        kept = path
        if stair is None:
            kept, stair = accepted_part(measure, ps, path, kinds, settings, strict)
        if stair is not None:
            stairs.append(stair)
            chains.append(chain_points(scene, ps, kept))
            paths.append(kept)
        # treads are used once (those of a part cut off too: they chained into no
        # stair); floors and landings may serve another chain
        used = {i for i, k in zip(path, kinds, strict=True) if k == "tread"}
        active = [i for i in active if i not in used]
    return PlanesResult(tuple(stairs), tuple(paths), tuple(chains), scene, ps)
