"""Parametric stair designs as data, and the geometry they generate.

A *template* (``templates/stairs/*.json``, shipped as package data) replaces the
thesis's Revit system family (section 3.3.2): it names an ``IfcStairTypeEnum``
design, lists its parts walking up (``layout``), declares every parameter with
its default, bounds, unit and whether :func:`scan2ifc.design.fit.fit_template`
fits it, and states the constraints the design keeps.

Layout parts, walking up:

``{"part": "flight"}``
    a straight flight (``risers_<k>`` risers, ``risers - 1`` treads).
``{"part": "landing", "turn": t}``
    a landing after which the next flight turns by ``t`` degrees in plan
    (``+`` = left = counter-clockwise walking up):

    * ``t = 0``: a straight landing, ``width`` wide and ``landing_length_<j>`` long;
    * ``t = ±90``: a quarter-space landing ``width`` wide (the constraint
      *landing width = flight width*) and ``max(landing_length_<j>, width)``
      deep; the next flight leaves from its far ``width``;
    * ``t = ±180``: a half-space landing ``landing_length_<j>`` deep and
      ``2 * width + well_<j>`` wide; the next flight runs back parallel to the
      previous one, ``well_<j>`` beside it.
``{"part": "winder", "turn": t}`` (``t = ±90`` or ``±180``)
    winder steps turning the walking line by ``t`` degrees inside the corner
    square (90) or the ``width`` x ``2 width`` rectangle (180), fanning from the
    inner corner (the *pivot*). ``winder_steps_<k>`` wedges.

Flight convention: see :mod:`scan2ifc.types`. A winder flight
(``FlightModel.winder``) extends it so that every riser of the stair belongs to
exactly one flight: the straight flight below ends with its top riser landing
on the first wedge, so the winder flight starts at the centre of the corner's
entry edge at that wedge's elevation; it has ``treads = k`` wedges and
``risers = k - 1`` risers between them (on the rays from the pivot at
``j * turn / k``, ``j = 1 .. k-1``); the next flight's first riser stands on the
exit edge. Its ``going`` is the walking-line (radius ``width / 2`` around the
pivot) length per wedge, and :attr:`FlightModel.end` (straight) does not apply:
use :func:`flight_end`.

All lengths metres, angles in the files degrees (radians in code).
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError, ReadError
from ..types import StairModel
from .layout import Part, flight_end, left_of, riser_counts, rot, walk_up, winder_geometry

log = logging.getLogger(__name__)

#: folder of the shipped designs
TEMPLATE_DIR = Path(__file__).resolve().parents[1] / "templates" / "stairs"

FORMAT = "scan2ifc-stair-template/1"

#: IfcStairTypeEnum (IFC4 and IFC4X3)
IFC_STAIR_TYPES = (
    "STRAIGHT_RUN_STAIR", "TWO_STRAIGHT_RUN_STAIR", "QUARTER_WINDING_STAIR", "QUARTER_TURN_STAIR",
    "HALF_WINDING_STAIR", "HALF_TURN_STAIR", "TWO_QUARTER_WINDING_STAIR", "TWO_QUARTER_TURN_STAIR",
    "THREE_QUARTER_WINDING_STAIR", "THREE_QUARTER_TURN_STAIR", "SPIRAL_STAIR", "DOUBLE_RETURN_STAIR",
    "CURVED_RUN_STAIR", "TWO_CURVED_RUN_STAIR", "USERDEFINED", "NOTDEFINED",
)

_PART_KINDS = ("flight", "landing", "winder")

#: How far a fitted design value may lie from the measured one, beyond the measurement's own
#: coverage interval, before :func:`scan2ifc.design.fit.fit_template` rejects the design (metres
#: unless named). A template file's ``"tolerances"`` overrides any of them. Riser: DIN 18065's
#: +-5 mm construction tolerance; going: one design going for flights whose measured goings differ
#: by a few millimetres; width: widths measured between side edges (stringers, balusters) scatter
#: by centimetres; landing depth: a landing is seen in part; levels: as the model check
#: ``flights_meet_landings`` (2 cm); direction: a short flight's measured direction scatters by a
#: few degrees (no uncertainty is carried for it), while a wrong layout is off by tens of degrees;
#: flight start: beside the start's own uncertainty (half the width's across, the going's along).
DEFAULT_TOLERANCES: dict[str, float] = {
    "risers": 0.0,
    "riser_height": 0.005,
    "going": 0.010,
    "width": 0.05,
    "landing_depth": 0.10,
    "landing_elevation": 0.02,
    "storey_elevation": 0.02,
    "direction_deg": 5.0,
    "flight_start": 0.05,
}


# --------------------------------------------------------------------------- data
@dataclass(frozen=True)
class TemplateParameter:
    """One declared parameter of a design.

    ``fitted`` parameters are estimated by least squares; the others are held
    at ``default`` unless a measurement (``source = "measured"``) or a rule
    (``rule``, e.g. ``"storey_height / risers"``) gives them.
    """

    name: str
    default: float
    min: float | None = None
    max: float | None = None
    unit: str = "m"
    fitted: bool = False
    source: str = "default"  # "default", "measured", "constraint", "fit"
    rule: str = ""
    description: str = ""

    def check(self, value: float, where: str = "template") -> None:
        lo = -math.inf if self.min is None else self.min
        hi = math.inf if self.max is None else self.max
        if not (lo <= value <= hi) or not math.isfinite(value):
            raise ParameterError(
                f"The {self.name!r} parameter of {where} must be a {self.unit} value in "
                f"[{self.min}, {self.max}]. Got {value!r} instead."
            )


@dataclass(frozen=True)
class StairTemplate:
    """A parsed design file (see the module docstring)."""

    name: str
    stair_type: str
    turn: str
    layout: tuple[Part, ...]
    parameters: Mapping[str, TemplateParameter]
    constraints: tuple[Mapping[str, Any], ...] = ()
    object_type: str = ""
    description: str = ""
    source: str = ""
    tolerances: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_TOLERANCES))

    # -- structure
    @property
    def flight_parts(self) -> tuple[int, ...]:
        """Indices in :attr:`layout` of the parts that become flights (straight and winder)."""
        return tuple(i for i, p in enumerate(self.layout) if p.kind in ("flight", "winder"))

    @property
    def n_flights(self) -> int:
        return len(self.flight_parts)

    @property
    def n_landings(self) -> int:
        return sum(p.kind == "landing" for p in self.layout)

    @property
    def winders(self) -> tuple[bool, ...]:
        return tuple(self.layout[i].kind == "winder" for i in self.flight_parts)

    @property
    def flight_turns(self) -> tuple[int, ...]:
        """Plan turn in degrees between consecutive flights' directions (len ``n_flights - 1``).

        A winder flight keeps the incoming direction; its turn shows between it
        and the flight after it.
        """
        turns: list[int] = []
        pending = 0.0
        seen_flight = False
        for p in self.layout:
            if p.kind == "landing":
                pending += p.turn
            else:
                if seen_flight:
                    turns.append(int(round(pending)))
                    pending = 0.0
                seen_flight = True
                if p.kind == "winder":
                    pending += p.turn
        return tuple(turns)

    def defaults(self) -> dict[str, float]:
        return {k: p.default for k, p in self.parameters.items()}

    def build(self, values: Mapping[str, float] | None = None, **kw) -> StairModel:
        """The design with ``values`` (missing ones at their defaults); see :func:`build_model`."""
        return build_model(self, values, **kw)


# --------------------------------------------------------------------------- loading
def _parse(data: Mapping[str, Any], source: str) -> StairTemplate:
    def bad(msg: str):
        return ReadError(f"{source}: {msg}")

    if data.get("format", FORMAT) != FORMAT:
        raise bad(f"unknown template format {data.get('format')!r}, expected {FORMAT!r}")
    try:
        name = str(data["name"])
        stair_type = str(data["stair_type"])
        layout_raw = data["layout"]
        params_raw = data["parameters"]
    except KeyError as exc:
        raise bad(f"missing key {exc.args[0]!r} (need name, stair_type, layout, parameters)") from None
    if stair_type not in IFC_STAIR_TYPES:
        raise bad(f"stair_type {stair_type!r} is not an IfcStairTypeEnum value")
    layout = []
    for i, p in enumerate(layout_raw):
        kind = p.get("part")
        if kind not in _PART_KINDS:
            raise bad(f"layout[{i}] part {kind!r} is not one of {_PART_KINDS}")
        turn = float(p.get("turn", 0.0))
        if kind == "landing" and turn not in (0.0, 90.0, -90.0, 180.0, -180.0):
            raise bad(f"layout[{i}] landing turn must be 0, ±90 or ±180 degrees, got {turn}")
        if kind == "winder" and turn not in (90.0, -90.0, 180.0, -180.0):
            raise bad(f"layout[{i}] winder turn must be ±90 or ±180 degrees, got {turn}")
        layout.append(Part(kind, turn))
    if not layout or layout[0].kind != "flight" or layout[-1].kind != "flight":
        raise bad("layout must start and end with a straight flight")
    for a, b in zip(layout, layout[1:]):
        if a.kind == "landing" and b.kind != "flight" or a.kind == "winder" and b.kind != "flight":
            raise bad("a landing or winder must be followed by a straight flight")
        if a.kind == "flight" and b.kind == "flight":
            raise bad("two straight flights need a landing or a winder between them")
    tolerances = dict(DEFAULT_TOLERANCES)
    for tname, value in dict(data.get("tolerances", {})).items():
        if tname not in DEFAULT_TOLERANCES:
            raise bad(f"tolerance {tname!r} is not one of {sorted(DEFAULT_TOLERANCES)}")
        try:
            value = float(value)
        except (TypeError, ValueError):
            value = math.nan
        if not (math.isfinite(value) and value >= 0):
            raise bad(f"tolerance {tname!r} must be a number >= 0, got {data['tolerances'][tname]!r}")
        tolerances[tname] = value
    params: dict[str, TemplateParameter] = {}
    for pname, spec in params_raw.items():
        try:
            params[pname] = TemplateParameter(
                name=pname,
                default=float(spec["default"]),
                min=None if spec.get("min") is None else float(spec["min"]),
                max=None if spec.get("max") is None else float(spec["max"]),
                unit=str(spec.get("unit", "m")),
                fitted=bool(spec.get("fitted", False)),
                source=str(spec.get("source", "fit" if spec.get("fitted") else "default")),
                rule=str(spec.get("rule", "")),
                description=str(spec.get("description", "")),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise bad(f"parameter {pname!r} is malformed ({exc})") from None
        params[pname].check(params[pname].default, f"{source}")
    tpl = StairTemplate(
        name=name,
        stair_type=stair_type,
        turn=str(data.get("turn", "none")),
        layout=tuple(layout),
        parameters=params,
        constraints=tuple(dict(c) for c in data.get("constraints", ())),
        object_type=str(data.get("object_type", "")),
        description=str(data.get("description", "")),
        source=source,
        tolerances=tolerances,
    )
    missing = sorted(set(required_parameters(tpl)) - set(params))
    if missing:
        raise bad(f"parameters {missing} are not declared")
    _check_constraints(tpl, bad)
    return tpl


def required_parameters(tpl: StairTemplate) -> list[str]:
    """Names every design of this layout needs."""
    names = ["riser_height", "going", "width", "nosing", "waist", "landing_thickness"]
    k = j = 0
    for p in tpl.layout:
        if p.kind == "flight":
            k += 1
            names.append(f"risers_{k}")
        elif p.kind == "winder":
            k += 1
            names.append(f"winder_steps_{k}")
        else:
            j += 1
            names.append(f"landing_length_{j}")
            if abs(p.turn) == 180.0:
                names.append(f"well_{j}")
    return names


def _check_constraints(tpl: StairTemplate, bad) -> None:
    """The declared constraints must agree with the layout (a design file cannot lie)."""
    turns = tpl.flight_turns
    for c in tpl.constraints:
        kind = c.get("kind")
        if kind in ("perpendicular", "parallel", "antiparallel"):
            try:
                a, b = (int(i) - 1 for i in c["flights"])
            except (KeyError, TypeError, ValueError):
                raise bad(f"constraint {c} needs \"flights\": [i, j] (1-based)") from None
            if not (0 <= a < len(turns) + 1 and 0 <= b < len(turns) + 1):
                raise bad(f"constraint {c} names a flight the layout does not have")
            total = sum(turns[a:b]) if b > a else 0
            ok = {
                "perpendicular": abs(total) % 180 == 90,
                "parallel": total % 360 == 0,
                "antiparallel": abs(total) % 360 == 180,
            }[kind]
            if not ok:
                raise bad(f"constraint {c} disagrees with the layout (turn {total} degrees)")
        elif kind not in (
            "equal_risers",
            "equal_goings",
            "landing_width_equals_flight_width",
            "equal_widths",
            "storey_height",
        ):
            raise bad(f"unknown constraint kind {kind!r}")


def load_template(name_or_path: str | Path | StairTemplate) -> StairTemplate:
    """A shipped design by name (``"QUARTER_TURN_STAIR_LEFT"``) or a design file by path."""
    if isinstance(name_or_path, StairTemplate):
        return name_or_path
    text = str(name_or_path)
    path = Path(text)
    if path.suffix.lower() == ".json" or path.is_file():
        if not path.is_file():
            raise ReadError(f"{path}: template file not found")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ReadError(f"{path}: not a readable JSON template ({exc})") from None
        return _parse(data, str(path))
    shipped = load_templates()
    key = text.upper()
    if key in shipped:
        return shipped[key]
    raise ParameterError(
        f"The 'template' parameter of load_template must be a file path or one of "
        f"{sorted(shipped)}. Got {text!r} instead."
    )


@lru_cache(maxsize=4)
def _load_dir(folder: str) -> tuple[StairTemplate, ...]:
    out = []
    for path in sorted(Path(folder).glob("*.json")):
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise ReadError(f"{path}: not a readable JSON template ({exc})") from None
        out.append(_parse(data, str(path)))
    return tuple(out)


def load_templates(folder: str | Path | None = None) -> dict[str, StairTemplate]:
    """Every design in ``folder`` (the shipped ones by default), by name."""
    folder = TEMPLATE_DIR if folder is None else Path(folder)
    if not folder.is_dir():
        raise ReadError(f"{folder}: template folder not found")
    return {t.name: t for t in _load_dir(str(folder))}




def build_model(
    tpl: StairTemplate,
    values: Mapping[str, float] | None = None,
    *,
    origin: Sequence[float] = (0.0, 0.0, 0.0),
    direction: Sequence[float] = (1.0, 0.0),
    top_elevation: float | None = None,
    handrail_height: float | None = None,
    residuals: Mapping[str, float] | None = None,
    measured=None,
    name: str = "",
    check: bool = True,
) -> StairModel:
    """Generate the design's :class:`StairModel` from parameter values.

    Parameters
    ----------
    tpl : the design.
    values : parameter values by name (missing ones take the template's defaults).
        ``riser_height`` is replaced by ``(top_elevation - origin z) / risers``
        when ``top_elevation`` is given (the equational constraint).
    origin : (3,) start of the first flight (centre line, face of the first riser,
        floor elevation), metres.
    direction : (2,) plan direction of the first flight (normalised here).
    check : validate each value against the declared [min, max].
    """
    v = tpl.defaults()
    v.update({k: float(x) for k, x in (values or {}).items()})
    if check:
        for k, p in tpl.parameters.items():
            p.check(v[k], f"template {tpl.name}")
    d = np.asarray(direction, float)[:2]
    nd = float(np.linalg.norm(d))
    if not nd > 0:
        raise ParameterError(f"The 'direction' parameter of build_model must be a non-zero plan vector. Got {direction!r} instead.")
    d = d / nd
    counts = riser_counts(tpl.layout, v)
    total = sum(counts)
    z0 = float(origin[2])
    h = v["riser_height"] if top_elevation is None else (float(top_elevation) - z0) / total
    if not h > 0:
        raise ParameterError(f"The 'riser_height' parameter of build_model must be positive. Got {h!r} instead.")
    flights, landings = walk_up(tpl.layout, v, counts, origin=(origin[0], origin[1], z0), direction=d, riser_height=h)
    return StairModel(
        template=tpl.name,
        stair_type=tpl.stair_type,
        turn=tpl.turn,
        flights=tuple(flights),
        landings=tuple(landings),
        storey_elevations=(z0, z0 + total * h),
        handrail_height=handrail_height,
        residuals=dict(residuals or {}),
        measured=measured,
        name=name,
    )


__all__ = ["DEFAULT_TOLERANCES", "IFC_STAIR_TYPES", "TEMPLATE_DIR", "Part", "StairTemplate", "TemplateParameter",
           "build_model", "flight_end", "left_of", "load_template", "load_templates", "required_parameters", "rot",
           "winder_geometry"]
