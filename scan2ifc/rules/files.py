"""Check a file: an IFC (ours or anyone's) or a params JSON, into one report.

The report is plain JSON-ready data whose shape is documented by
``scan2ifc/schemas/check_report.schema.json``::

    {"schema_version": "1.0", "file": ..., "codes": [...], "coverage": 2.0,
     "status": "fail", "summary": {"pass": n, "fail": n, "indeterminate": n},
     "stairs": [{"name": ..., "global_id": ..., "status": ...,
                 "flights": [{"risers": 16, "riser_height": 0.19375, "going": 0.25,
                              "width": 1.0, "source": "pset", ...}],
                 "results": [{"rule": "din18065-general.riser_height", "status": "fail", ...}]}]}
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from ..errors import ReadError
from ..types import SCHEMA_VERSION, StairModel, StairParameters, stair_model_from_dict, stair_parameters_from_dict
from .checks import DEFAULT_CODES, check_rules
from .codes import load_code
from .report import overall_status, results_to_json, summary
from .result import RuleResult


@dataclass(frozen=True)
class StairCheck:
    """One stair's results and how it was read (``stair`` is a StairRecord, StairParameters or StairModel)."""

    name: str
    global_id: str
    stair: object
    results: tuple[RuleResult, ...]
    flights: tuple[dict, ...]
    notes: tuple[str, ...] = ()


def _flights_of(stair) -> tuple[dict, ...]:
    if hasattr(stair, "flights") and stair.flights and hasattr(stair.flights[0], "to_dict") and hasattr(stair, "agreements"):
        return tuple(f.to_dict() for f in stair.flights)
    if isinstance(stair, StairModel):
        return tuple({"risers": f.risers, "treads": f.treads, "riser_height": f.riser_height, "going": f.going,
                      "width": f.width, "source": "model"} for f in stair.flights)
    return tuple({"risers": f.risers, "treads": f.treads, "riser_height": f.riser_height.value,
                  "going": f.going.value, "width": f.width.value, "source": "measured",
                  "uncertainty": {"riser_height": f.riser_height.uncertainty, "going": f.going.uncertainty,
                                  "width": f.width.uncertainty}} for f in stair.flights)


def read_params_json(path: str | os.PathLike) -> list:
    """StairParameters / StairModel from a params JSON (one ``to_dict`` object or a list of them)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ReadError(f"{path}: not a readable JSON file ({exc})") from None
    items = data if isinstance(data, list) else data.get("stairs", [data]) if isinstance(data, dict) else None
    if not items:
        raise ReadError(f"{path}: no stair in the JSON (expected to_dict(StairParameters) or a list of them)")
    out = []
    for k, item in enumerate(items):
        try:
            if not isinstance(item, dict) or "flights" not in item:
                raise KeyError("flights")
            out.append(stair_model_from_dict(item) if "template" in item else stair_parameters_from_dict(item))
        except (KeyError, TypeError, ValueError) as exc:
            raise ReadError(f"{path}: stair {k + 1} is not a StairParameters or StairModel dict ({exc})") from None
    return out


def read_stairs(path: str | os.PathLike, **ifc_options) -> list:
    """Stairs of an ``.ifc`` (StairRecords) or ``.json`` (StairParameters / StairModel) file.

    ``ifc_options`` go to :func:`scan2ifc.ifc.read.read_ifc_stairs` (``geometry``, ``railings``);
    a JSON file ignores them.
    """
    p = Path(path)
    if not p.is_file():
        raise ReadError(f"{path}: no such file")
    suffix = p.suffix.lower()
    if suffix == ".json":
        return read_params_json(p)
    with open(p, "rb") as fh:
        head = fh.read(16)
    if suffix in (".ifc", ".ifczip") or head.startswith(b"ISO-10303-21"):
        from ..ifc.read import read_ifc_stairs

        return read_ifc_stairs(p, **ifc_options)
    raise ReadError(f"{path}: unsupported file; give an .ifc file or a params .json")


def check_file(path: str | os.PathLike, codes: Sequence[str] = DEFAULT_CODES, *, coverage: float = 2.0,
               constraints: bool = True, railings: bool = True,
               headroom: bool = False, stored: bool = True) -> tuple[list[StairCheck], dict]:
    """Check every stair of a file against codes; return the per-stair checks and the JSON report.

    Parameters
    ----------
    path : an ``.ifc`` file (ours or anyone's, IFC4 / IFC2X3) or a params ``.json``.
    codes : code names or code ``.json`` paths (see :func:`scan2ifc.rules.available_codes`).
    coverage : coverage factor k of the verdicts.
    constraints : also check the model's own constraints (code ``"model"``).
    railings, headroom : IFC only: measure the railings' geometry, and the headroom under the
        elements above (see :func:`scan2ifc.ifc.read.read_ifc_stairs`).
    stored : IFC only: also judge every constraint the file stores (IfcObjective / IfcMetric,
        ours or another tool's; see :mod:`scan2ifc.rules.stored`), after the codes' results of
        the stair they govern (results ``stored.<objective>``); constraints on elements of no
        stair come as one more entry, "elements outside the stairs".

    Raises
    ------
    ReadError
        The file is missing, unreadable, holds no stair, or a code is unknown.
    """
    sets = [load_code(c) for c in codes]
    checks = []
    for k, stair in enumerate(read_stairs(path, railings=railings, headroom=headroom)):
        results = check_rules(stair, sets, coverage=coverage, constraints=constraints)
        name = getattr(stair, "name", "") or f"stair {k + 1}"
        checks.append(StairCheck(name, getattr(stair, "global_id", "") or "", stair, tuple(results),
                                 _flights_of(stair), tuple(getattr(stair, "notes", ()))))
    if stored and checks and all(hasattr(c.stair, "global_id") for c in checks):
        checks = _with_stored(path, checks)
    ids = [s.id for s in sets]
    if constraints and "model" not in ids:
        ids.insert(0, "model")
    return checks, build_report(path, checks, ids, coverage)


def _with_stored(path, checks: list[StairCheck]) -> list[StairCheck]:
    """``checks`` with the stored constraints' results appended to the stair each governs."""

    from .stored import check_stored

    if Path(path).suffix.lower() == ".ifc":
        # most files store no constraint: a byte search spares parsing the model a second time
        with open(path, "rb") as fh:
            if b"IFCRELASSOCIATESCONSTRAINT" not in fh.read():
                return checks
    by_stair: dict[str, list[RuleResult]] = {}
    for gid, result in check_stored(path):
        by_stair.setdefault(gid, []).append(result)
    out = []
    for c in checks:
        extra = by_stair.pop(c.global_id, [])
        out.append(replace(c, results=c.results + tuple(extra)) if extra else c)
    rest = [r for results in by_stair.values() for r in results]
    if rest:
        out.append(StairCheck("elements outside the stairs", "", None, tuple(rest), ()))
    return out


def build_report(path, checks: Sequence[StairCheck], codes: Sequence[str], coverage: float) -> dict:
    everything = [r for c in checks for r in c.results]
    stairs = []
    for c in checks:
        entry = {
            "name": c.name,
            "global_id": c.global_id or None,
            "status": overall_status(c.results),
            "summary": summary(c.results),
            "flights": list(c.flights),
            "results": results_to_json(c.results),
            "notes": list(c.notes),
        }
        rec = c.stair
        for key in ("ifc_class", "predefined_type", "schema"):
            if hasattr(rec, key):
                entry[key] = getattr(rec, key)
        params = getattr(rec, "parameters", rec)
        if isinstance(params, StairParameters):
            if params.total_rise > 0:
                entry["bottom_elevation"] = params.bottom_elevation.value
                entry["top_elevation"] = params.top_elevation.value
            if params.handrail_height is not None:
                entry["handrail_height"] = params.handrail_height.value
            entry["landings"] = [{"elevation": l.elevation.value, "outline": [list(p) for p in l.outline],
                                  "flight_below": l.flight_below, "flight_above": l.flight_above}
                                 for l in params.landings]
        elif isinstance(params, StairModel) and params.handrail_height is not None:
            entry["handrail_height"] = float(params.handrail_height)
        if getattr(rec, "headroom", None) is not None:
            entry["headroom"] = rec.headroom.value
        stairs.append(entry)
    return {
        "schema_version": SCHEMA_VERSION,
        "file": str(path),
        "codes": list(codes),
        "coverage": float(coverage),
        "status": overall_status(everything),
        "summary": summary(everything),
        "stairs": stairs,
    }
