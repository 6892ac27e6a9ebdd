"""The ground-truth file of a simulated scan: versioned JSON.

Layout (the JSON Schema ships as ``scan2ifc/schemas/truth.schema.json``)::

    {"schema_version": "1.0",
     "seed": 7,
     "scene": {"stair_type": ..., "offset": [x, y, z], "rotation": rad,
               "storey_elevations": [...], "mode": "tls", "stations": [[x, y, z], ...], ...},
     "stairs": [to_dict(StairParameters), ...]}

Every stair follows the flight convention of :mod:`scan2ifc.types`, in world
coordinates; ``Measured`` values carry uncertainty 0 (they are exact).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..atomic import write_text
from ..errors import ReadError
from ..types import SCHEMA_VERSION, StairParameters, stair_parameters_from_dict, to_dict

TRUTH_SCHEMA_VERSION = SCHEMA_VERSION


def schema_path() -> Path:
    """Where the truth file's JSON Schema is."""
    return Path(__file__).resolve().parents[1] / "schemas" / "truth.schema.json"


def make_truth(stairs, *, seed: int | None, scene: Mapping[str, Any]) -> dict:
    """The truth dictionary (plain JSON data) of some staircases and a scene description."""
    return {
        "schema_version": TRUTH_SCHEMA_VERSION,
        "seed": None if seed is None else int(seed),
        "scene": to_dict(dict(scene)),
        "stairs": [to_dict(s) if isinstance(s, StairParameters) else to_dict(dict(s)) for s in stairs],
    }


def write_truth(truth: Mapping[str, Any], path: str | os.PathLike) -> Path:
    """Write a truth dictionary (``stairs`` as dicts or :class:`StairParameters`) as JSON, atomically."""
    data = dict(truth)
    data["stairs"] = [to_dict(s) for s in data.get("stairs", [])]
    data.setdefault("schema_version", TRUTH_SCHEMA_VERSION)
    write_text(path, json.dumps(to_dict(data), indent=1) + "\n")
    return Path(path)


def read_truth(path: str | os.PathLike) -> dict:
    """Read a truth file; returns the same plain dictionary :func:`write_truth` got.

    Use :func:`stairs_from_truth` for the :class:`StairParameters`.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ReadError(f"{path}: no such truth file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ReadError(f"{path}: not a JSON truth file ({exc})") from None
    if not isinstance(data, dict) or "stairs" not in data or "schema_version" not in data:
        raise ReadError(f"{path}: not a scan2ifc truth file (needs 'schema_version' and 'stairs')")
    major = str(data["schema_version"]).split(".")[0]
    if major != TRUTH_SCHEMA_VERSION.split(".")[0]:
        raise ReadError(f"{path}: truth schema version {data['schema_version']} is not supported "
                        f"(this scan2ifc reads {TRUTH_SCHEMA_VERSION})")
    return data


def stairs_from_truth(truth: Mapping[str, Any]) -> tuple[StairParameters, ...]:
    """The staircases of a truth dictionary as :class:`StairParameters`."""
    return tuple(s if isinstance(s, StairParameters) else stair_parameters_from_dict(s) for s in truth["stairs"])


def floor_or_ceiling_by_view(labels, xyz, stations, scan_index, triangle, vertices, triangles,
                             cos_min: float = 0.7):
    """Point labels with every horizontal Floor or Ceiling face relabelled by how the scanner saw it:
    Ceiling where the ray went up to it, Floor where it went down.

    A model's slab is one element, labelled Floor on its top and on its underside alike, though a
    scan sees the underside as the ceiling of the room below (and a roof's or covering's top as a
    floor); the ray's direction settles it without trusting the triangles' winding.

    labels (n,) class codes; xyz (n, 3) world points; stations (k, 3) world scanner positions;
    scan_index (n,) station of each point; triangle (n,) the triangle each point hit (-1: none);
    vertices, triangles: the scanned mesh. Returns a new (n,) uint8 array.
    """
    import numpy as np

    from ..constants import Label

    out = np.asarray(labels).astype(np.uint8).copy()
    tri = np.asarray(triangle)
    sel = (tri >= 0) & np.isin(out, [int(Label.FLOOR), int(Label.CEILING)])
    idx = np.flatnonzero(sel)
    if not len(idx):
        return out
    t = np.asarray(vertices, float)[np.asarray(triangles)[tri[idx]]]
    nrm = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    nz = np.abs(nrm[:, 2]) / np.maximum(np.linalg.norm(nrm, axis=1), 1e-12)
    idx = idx[nz > cos_min]
    up = np.asarray(xyz, float)[idx, 2] > np.asarray(stations, float)[np.asarray(scan_index)[idx], 2]
    out[idx] = np.where(up, int(Label.CEILING), int(Label.FLOOR))
    return out
