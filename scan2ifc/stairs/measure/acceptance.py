"""Whether a measured chain is a staircase: steps seen as steps, building-sized
and regular; and, when a whole chain is not, the longest part of it that is."""

from __future__ import annotations

import logging
from collections.abc import Callable

from ...errors import ExtractionError
from ...types import StairParameters
from .patches import PatchSet
from .settings import ExtractionSettings
from .stair import MeasuredStair

log = logging.getLogger(__name__)

#: a flight's riser heights vary by at most this (standard deviation, metres)
MAX_RISER_SPREAD = 0.03
#: a flight is at least this wide (metres)
MIN_WIDTH = 0.3
#: without labels, treads must be seen on at least this share of every flight's steps
MIN_OBSERVED = 0.5
#: riser faces seen at this share of the risers show steps...
MIN_FACES = 0.3
#: ...or one tread seen over this share of its width by going
MIN_COVER = 0.5


def describe(stair: StairParameters) -> str:
    """The flights in a few words, for the log."""
    return ", ".join(f"{f.risers} risers of {f.riser_height.value:.3f} m" for f in stair.flights)


def plausible(stair: StairParameters, s: ExtractionSettings) -> bool:
    """Whether measured flights make a staircase: enough risers, each flight's
    risers regular and of building size, goings and width of building size."""
    if sum(f.risers for f in stair.flights) < s.min_risers:
        return False
    for f in stair.flights:
        if not (max(s.min_riser, s.min_mean_riser) <= f.riser_height.value <= s.max_riser):
            return False
        if f.riser_height.residual > MAX_RISER_SPREAD:
            return False
        if f.treads and not (s.min_going <= f.going.value <= s.max_going):
            return False
        if f.width.value < MIN_WIDTH:
            return False
    return True


def evidenced(m: MeasuredStair, min_faces: float = MIN_FACES, min_cover: float = MIN_COVER) -> bool:
    """Whether the steps were seen as steps: riser faces (or tread plates' front
    faces) at ``min_faces`` of the risers, or at least one tread seen over
    ``min_cover`` of its width by going. A scanner in front of or below a flight
    sees its risers, one above it sees whole treads; a run of small horizontal
    scraps with nothing vertical between them (a chair's seat, a table top and
    a shelf, labelled stair) shows neither, whatever its elevations."""
    risers = sum(f.risers for f in m.stair.flights)
    faces = sum(fr.faces for fr in m.frames)
    return faces >= min_faces * risers or max(fr.best_cover for fr in m.frames) >= min_cover


def accepted(measure: Callable[[list[int]], MeasuredStair], path: list[int], settings: ExtractionSettings,
             strict: bool) -> StairParameters | None:
    """The stair a chain measures (``measure(path)``), or None when it is not one (see the checks)."""
    try:
        m = measure(path)
    except ExtractionError as exc:
        log.info("chain of %d patches not measurable: %s", len(path), exc)
        return None
    # without labels, a chain must look like a stair: treads seen on at
    # least half its steps, regular plausible risers
    if strict and min(fr.observed for fr in m.frames) < MIN_OBSERVED:
        return None
    # steps are seen as steps: riser faces, or a tread seen whole (see evidenced)
    if not evidenced(m):
        log.info("chain of %d patches shows neither riser faces nor a whole tread: %s", len(path), describe(m.stair))
        return None
    # a staircase is a regular sequence of building-sized steps, whatever the
    # labels said: what misclassified clutter chains into is not one
    if not plausible(m.stair, settings):
        log.info("chain of %d patches is no plausible stair: %s", len(path), describe(m.stair))
        return None
    return m.stair


def accepted_part(measure: Callable[[list[int]], MeasuredStair], ps: PatchSet, path: list[int], kinds: list[str],
                  settings: ExtractionSettings, strict: bool) -> tuple[list[int], StairParameters | None]:
    """The longest part of a rejected chain, cut at a storey level or landing, that is a stair.

    A chain may run on past the top (or below the bottom) storey through
    clutter or another storey's surfaces and make the whole implausible;
    the flights up to that level are still the staircase.
    """
    cuts = [j for j in range(1, len(path) - 1) if kinds[j] in ("floor", "landing")]
    parts = sorted({(0, j + 1) for j in cuts} | {(j, len(path)) for j in cuts}, key=lambda ab: ab[0] - ab[1])
    for a, b in parts:
        sub = path[a:b]
        if [ps.kind(ps[i]) for i in sub].count("tread") < (2 if strict else 1):
            continue
        stair = accepted(measure, sub, settings, strict)
        if stair is not None:
            log.info("kept %d of the chain's %d patches, cut at a storey level", len(sub), len(path))
            return sub, stair
    return path, None
