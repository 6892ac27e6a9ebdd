"""What a point-cloud file holds, without reading all of it into memory.

:func:`info` streams the coordinates in chunks (about 1 million points at a
time) to get the exact point count and bounds, and keeps a uniform random
sample (a bottom-k sample on random keys, so the total need not be known in
advance) to estimate the surface density. Memory stays at a chunk plus the
sample whatever the file size.

Density estimate: a scan samples surfaces, so around a point the density is
``(k - 1/3) / (pi d_k^2)`` points per square metre, with ``d_k`` the distance to
its k-th neighbour (``k - 1/3`` makes the median unbiased for randomly spread
points; on a square grid it is within 1 %). The sample, a fraction ``f`` of the
points, has ``f`` times the file's density, so the estimate is divided by
``f``; the median over many sample points is reported. ``spacing`` is the grid
step with that density, ``1 / sqrt(density)``.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import ReadError
from ..progress import report
from ..types import to_dict
from . import _common


@dataclass(frozen=True)
class CloudInfo:
    """A point-cloud file's summary.

    point_count : points stored in the file; valid_count : points a read keeps
    (finite, and not an organised cloud's 0, 0, 0 placeholder);
    bounds_min / bounds_max : (3,) metres over the valid points;
    fields : attribute names a read gives; density : points per m² of surface
    (None if too few points); spacing : metres between neighbours
    (``1 / sqrt(density)``); sample_size : points the density rests on.
    """

    path: str
    format: str
    file_size: int
    point_count: int
    valid_count: int
    bounds_min: tuple[float, float, float]
    bounds_max: tuple[float, float, float]
    fields: tuple[str, ...]
    density: float | None
    spacing: float | None
    sample_size: int
    offset: tuple[float, float, float]
    details: dict = field(default_factory=dict)

    @property
    def extent(self) -> tuple[float, float, float]:
        return tuple(float(b - a) for a, b in zip(self.bounds_min, self.bounds_max))  # type: ignore[return-value]

    def to_dict(self) -> dict:

        d = to_dict(asdict(self))
        d["extent"] = list(self.extent)
        return d

    def summary(self) -> str:
        """Human-readable lines, as ``scan2ifc info`` prints them."""
        lines = [f"{self.path}"]
        lines.append(f"  format    {self.format}, {_common.human_bytes(self.file_size)}")
        pts = f"{self.point_count:,}"
        if self.valid_count != self.point_count:
            pts += f" ({self.valid_count:,} valid)"
        lines.append(f"  points    {pts}")
        for i, axis in enumerate("xyz"):
            lines.append(
                f"  {axis}         {self.bounds_min[i]:.3f} .. {self.bounds_max[i]:.3f}  ({self.extent[i]:.3f} m)"
            )
        lines.append(f"  fields    {', '.join(self.fields) if self.fields else '(coordinates only)'}")
        if self.density is not None:
            lines.append(
                f"  density   ~{self.density:,.0f} points/m², spacing ~{1000 * self.spacing:.1f} mm "
                f"(from {self.sample_size:,} sampled points)"
            )
        else:
            lines.append("  density   unknown (too few points)")
        if any(self.offset):
            lines.append("  offset    {:.0f} {:.0f} {:.0f} (local origin for float32 work)".format(*self.offset))
        return "\n".join(lines)


def surface_density(sample: np.ndarray, fraction: float = 1.0, k: int = 16, queries: int = 2000, seed: int = 0):
    """Points per m² of surface around sample points, scaled to the full cloud.

    Parameters
    ----------
    sample : (m, 3) float
        A uniform random sample of the cloud (or the whole cloud).
    fraction : float
        ``m / n``, the share of the cloud the sample is.
    k : int
        Neighbour rank the density rests on.
    queries : int
        Sample points the median is taken over.
    seed : int
        Picks the query points.

    Returns
    -------
    (density, spacing) : (float, float) or (None, None)
        Points per m² and metres, None when the sample is too small.
    """
    from scipy.spatial import cKDTree

    sample = np.asarray(sample, dtype=np.float64)
    if len(sample) < k + 2:
        return None, None
    local = sample - sample.min(axis=0)
    tree = cKDTree(local)
    rng = np.random.default_rng(seed)
    q = local[rng.choice(len(local), size=min(queries, len(local)), replace=False)]
    dist, _ = tree.query(q, k=k + 1)  # the first neighbour is the point itself
    dk = dist[:, k]
    dk = dk[dk > 0]
    if len(dk) == 0:
        return None, None
    density = float(np.median((k - 1.0 / 3.0) / (math.pi * dk**2))) / fraction
    return density, 1.0 / math.sqrt(density)


def info(path, sample_size: int = 200_000, seed: int = 0, **opts) -> CloudInfo:
    """Summarise a point-cloud file: count, bounds, fields, density.

    Streams the coordinates (any format), so a 20-million-point binary PLY
    takes seconds and stays well under 1 GB of memory.

    Parameters
    ----------
    path : str or Path
    sample_size : int
        Points kept for the density estimate.
    seed : int
        Seeds the random sample.
    **opts
        Read options (``columns``, ``delimiter``, ``skip_rows``) for text files.

    Raises
    ------
    ReadError
        As :func:`scan2ifc.io.read`, including a file with no (valid) points.
    """
    from .core import stream

    s = stream(path, **opts)
    rng = np.random.default_rng(seed)
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    total = valid = 0
    keep_xyz = np.empty((0, 3))
    keep_key = np.empty(0)
    stage = f"scanning {os.path.basename(str(path))}"
    report(stage, 0, s.point_count)
    for chunk in s.chunks:
        total += len(chunk)
        report(stage, total, s.point_count)
        ok = _common.valid_mask(chunk, s.organised)
        pts = chunk if ok is None else chunk[ok]
        valid += len(pts)
        if len(pts) == 0:
            continue
        lo = np.minimum(lo, [pts[:, i].min() for i in range(3)])
        hi = np.maximum(hi, [pts[:, i].max() for i in range(3)])
        # bottom-k sample on random keys: uniform without knowing the total
        keys = rng.random(len(pts))
        if len(keep_key) + len(pts) > sample_size:
            cand_key = np.concatenate([keep_key, keys])
            cand_xyz = np.concatenate([keep_xyz, pts])
            sel = np.argpartition(cand_key, sample_size - 1)[:sample_size]
            keep_key, keep_xyz = cand_key[sel], cand_xyz[sel]
        else:
            keep_key = np.concatenate([keep_key, keys])
            keep_xyz = np.concatenate([keep_xyz, pts])
    if total == 0:
        raise ReadError(f"{path}: the file holds no points")
    if valid == 0:
        what = "NaN, infinite or 0, 0, 0 (organised cloud)" if s.organised else "NaN or infinite"
        raise ReadError(f"{path}: none of its {total:,} points is valid (all are {what})")
    density, spacing = surface_density(keep_xyz, fraction=len(keep_xyz) / valid, seed=seed)
    point_count = total  # counted, not what a header claims
    offset = _common.local_origin(np.stack([lo, hi]))
    details = dict(s.details)
    if s.point_count is not None and s.point_count != total:
        details["declared_points"] = s.point_count
    return CloudInfo(
        path=str(path),
        format=s.format,
        file_size=os.path.getsize(path),
        point_count=int(point_count),
        valid_count=int(valid),
        bounds_min=tuple(float(v) for v in lo),
        bounds_max=tuple(float(v) for v in hi),
        fields=tuple(s.fields),
        density=density,
        spacing=spacing,
        sample_size=len(keep_xyz),
        offset=tuple(float(v) for v in offset),
        details=details,
    )
