"""The data that flows between pipeline stages.

Small frozen dataclasses with numpy arrays inside; no stage mutates its input.
Lengths are metres, angles radians, coordinates are world coordinates of the
scan (``z`` up once the cloud is levelled).

Geometric conventions of a flight (shared by the simulator's truth, the
extraction, the templates and the IFC writer):

* ``direction`` is the unit plan vector (x, y) pointing up the flight.
* ``start`` is the point on the flight's centre line, in plan at the face of the
  first (lowest) riser, at the elevation of the walking surface the flight
  starts from (floor or landing).
* riser ``i`` (0-based) stands at plan distance ``sum(goings[:i])`` from
  ``start``; tread ``i`` (1-based, ``i < risers``) lies on top of riser
  ``i - 1`` at ``start.z + sum(riser_heights[:i])``.
* the top riser (index ``risers - 1``) lands on the floor or landing above at
  ``start.z + sum(riser_heights)``; ``end`` is the centre of that top riser's
  nosing line at that elevation, so ``|end - start|`` in plan equals
  ``sum(goings)`` and ``end.z - start.z`` equals the flight's rise.
* a flight therefore has ``treads = risers - 1`` goings of its own (the top
  step's tread is the landing or floor).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

SCHEMA_VERSION = "1.0"

Point3 = tuple[float, float, float]
Point2 = tuple[float, float]


# --------------------------------------------------------------------------- clouds
@dataclass(frozen=True, eq=False)
class PointCloud:
    """A point cloud.

    Attributes
    ----------
    xyz : (n, 3) float64
        World coordinates in metres (float64 keeps millimetres at 1e6 m).
    attributes : {name: (n,) or (n, k) array}
        Every per-point field by name. Conventional names: ``rgb`` (n, 3) uint8,
        ``intensity`` (n,) float32, ``normals`` (n, 3) float32, ``label`` (n,)
        integer class code, ``instance`` (n,) int32, ``scan_index`` (n,) int32.
        Any other scalar field keeps the name the file gave it.
    offset : (3,) float64
        A local origin close to the points, for float32 work:
        ``local = xyz - offset`` (see :meth:`local_xyz`).
    source : str
        Where the cloud came from (a path or a generator's name).
    """

    xyz: np.ndarray
    attributes: Mapping[str, np.ndarray] = field(default_factory=dict)
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    source: str = ""

    def __post_init__(self):
        xyz = np.asarray(self.xyz, dtype=np.float64)
        if xyz.ndim != 2 or xyz.shape[1] != 3:
            raise ValueError(f"xyz must have shape (n, 3), got {xyz.shape}")
        object.__setattr__(self, "xyz", xyz)
        object.__setattr__(self, "offset", np.asarray(self.offset, dtype=np.float64).reshape(3))
        attrs = {}
        for name, values in dict(self.attributes).items():
            values = np.asarray(values)
            if values.shape[:1] != (len(xyz),):
                raise ValueError(
                    f"attribute {name!r} has {values.shape[:1]} rows, the cloud has {len(xyz)} points"
                )
            attrs[name] = values
        object.__setattr__(self, "attributes", attrs)

    def __len__(self) -> int:
        return len(self.xyz)

    @property
    def rgb(self) -> np.ndarray | None:
        return self.attributes.get("rgb")

    @property
    def intensity(self) -> np.ndarray | None:
        return self.attributes.get("intensity")

    @property
    def normals(self) -> np.ndarray | None:
        return self.attributes.get("normals")

    @property
    def labels(self) -> np.ndarray | None:
        return self.attributes.get("label")

    def local_xyz(self, dtype=np.float32) -> np.ndarray:
        """Coordinates relative to :attr:`offset`, as ``dtype`` (float32 by default)."""
        return (self.xyz - self.offset).astype(dtype, copy=False)

    def select(self, index) -> PointCloud:
        """A new cloud with the points picked by a boolean mask or an index array."""
        return PointCloud(
            self.xyz[index],
            {k: v[index] for k, v in self.attributes.items()},
            self.offset,
            self.source,
        )

    def with_attributes(self, **attributes) -> PointCloud:
        """A new cloud with attributes added or replaced."""
        attrs = dict(self.attributes)
        attrs.update(attributes)
        return PointCloud(self.xyz, attrs, self.offset, self.source)

    def with_xyz(self, xyz: np.ndarray) -> PointCloud:
        return PointCloud(xyz, self.attributes, self.offset, self.source)


@dataclass(frozen=True, eq=False)
class FeatureTable:
    """Per-point features; the names travel with the values.

    values : (n, k) float32; names : k feature names.
    """

    values: np.ndarray
    names: tuple[str, ...]

    def __post_init__(self):
        if self.values.ndim != 2 or self.values.shape[1] != len(self.names):
            raise ValueError(
                f"{self.values.shape[1] if self.values.ndim == 2 else '?'} feature columns "
                f"but {len(self.names)} names"
            )

    def column(self, name: str) -> np.ndarray:
        return self.values[:, self.names.index(name)]


@dataclass(frozen=True, eq=False)
class Classification:
    """labels : (n,) uint8 class codes; proba : (n, c) float32 or None; classes : c codes."""

    labels: np.ndarray
    proba: np.ndarray | None
    classes: tuple[int, ...]


# --------------------------------------------------------------------------- measurement
@dataclass(frozen=True)
class Measured:
    """A measured value with what backs it.

    value : the estimate; uncertainty : standard uncertainty (1 sigma) in the
    same unit; support : number of points or steps it rests on; residual : RMS
    residual of the fit that gave it.
    """

    value: float
    uncertainty: float = 0.0
    support: int = 0
    residual: float = 0.0

    def __float__(self) -> float:
        return float(self.value)


@dataclass(frozen=True)
class Flight:
    """One measured flight (see the module docstring for the geometric convention).

    riser_heights : every riser's height, bottom to top (len == risers).
    goings : every going, nosing to nosing, bottom to top (len == treads).
    nosing : how far a tread's front edge stands proud of the riser face below it
        (metres, + over the riser), from the risers whose face and tread above were
        both seen; None when none was.
    """

    risers: int
    treads: int
    riser_heights: tuple[float, ...]
    goings: tuple[float, ...]
    riser_height: Measured
    going: Measured
    width: Measured
    direction: Point2
    start: Point3
    end: Point3
    winder: bool = False
    open_risers: bool = False
    nosing: Measured | None = None

    @property
    def rise(self) -> float:
        return float(sum(self.riser_heights)) if self.riser_heights else self.risers * self.riser_height.value

    @property
    def run(self) -> float:
        return float(sum(self.goings)) if self.goings else self.treads * self.going.value


@dataclass(frozen=True)
class Landing:
    """A landing: top-surface elevation, plan outline (x, y polygon, counter-clockwise),
    and the indices of the flights arriving at (below) and leaving from (above) it."""

    elevation: Measured
    outline: tuple[Point2, ...]
    flight_below: int | None = None
    flight_above: int | None = None
    thickness: float | None = None


@dataclass(frozen=True)
class StairParameters:
    """What was measured of one staircase (or what the simulator built).

    stair_type : IfcStairTypeEnum name (STRAIGHT_RUN_STAIR, TWO_STRAIGHT_RUN_STAIR,
    QUARTER_TURN_STAIR, HALF_TURN_STAIR, TWO_QUARTER_TURN_STAIR,
    THREE_QUARTER_TURN_STAIR, ... or NOTDEFINED).
    turn : "left", "right" or "none" (walking up: left = counter-clockwise).
    bottom_elevation / top_elevation : the storey levels the stair joins.
    """

    flights: tuple[Flight, ...]
    landings: tuple[Landing, ...] = ()
    bottom_elevation: Measured = Measured(0.0)
    top_elevation: Measured = Measured(0.0)
    stair_type: str = "NOTDEFINED"
    turn: str = "none"
    handrail_height: Measured | None = None
    point_count: int = 0
    method: str = ""
    name: str = ""

    @property
    def risers(self) -> int:
        return sum(f.risers for f in self.flights)

    @property
    def total_rise(self) -> float:
        return self.top_elevation.value - self.bottom_elevation.value


# --------------------------------------------------------------------------- models
@dataclass(frozen=True)
class FlightModel:
    """A fitted flight of a parametric design: equal risers and goings."""

    risers: int
    treads: int
    riser_height: float
    going: float
    width: float
    start: Point3
    direction: Point2
    winder: bool = False
    nosing: float = 0.0
    waist: float = 0.15

    @property
    def end(self) -> Point3:
        run = self.treads * self.going
        return (
            self.start[0] + self.direction[0] * run,
            self.start[1] + self.direction[1] * run,
            self.start[2] + self.risers * self.riser_height,
        )


@dataclass(frozen=True)
class LandingModel:
    elevation: float
    outline: tuple[Point2, ...]
    thickness: float = 0.2
    flight_below: int | None = None
    flight_above: int | None = None


@dataclass(frozen=True)
class StairModel:
    """A parametric stair design fitted to a measurement; what the IFC writer builds."""

    template: str
    stair_type: str
    turn: str
    flights: tuple[FlightModel, ...]
    landings: tuple[LandingModel, ...]
    storey_elevations: tuple[float, ...]
    handrail_height: float | None = None
    residuals: Mapping[str, float] = field(default_factory=dict)
    measured: StairParameters | None = None
    name: str = ""
    schema_version: str = SCHEMA_VERSION
    #: what the fit could not honour, in words (a design rejected for contradicting the
    #: measurement, a model check that failed); empty when the design agrees with the scan
    warnings: tuple[str, ...] = ()


# --------------------------------------------------------------------------- JSON
_TYPES = {
    t.__name__: t
    for t in (Measured, Flight, Landing, StairParameters, FlightModel, LandingModel, StairModel)
}


def to_dict(obj: Any) -> Any:
    """JSON-ready plain data of any of the dataclasses above (recursively).

    Non-finite floats become ``None`` so the output is strict JSON.
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, Mapping):
        return {str(k): to_dict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_dict(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


def _from(tp, data):
    if data is None:
        return None
    fields = {f.name: f for f in dataclasses.fields(tp)}
    kwargs = {}
    for name, value in data.items():
        if name not in fields:
            continue
        ann = str(fields[name].type)
        if value is None:
            kwargs[name] = None
        elif ann.startswith("Measured"):
            kwargs[name] = Measured(**value)
        elif ann.startswith("StairParameters"):
            kwargs[name] = stair_parameters_from_dict(value)
        elif name == "flights":
            sub = Flight if tp is StairParameters else FlightModel
            kwargs[name] = tuple(_from(sub, v) for v in value)
        elif name == "landings":
            sub = Landing if tp is StairParameters else LandingModel
            kwargs[name] = tuple(_from(sub, v) for v in value)
        elif name == "outline":
            kwargs[name] = tuple(tuple(map(float, p)) for p in value)
        elif isinstance(value, list):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    return tp(**kwargs)


def stair_parameters_from_dict(data: Mapping) -> StairParameters:
    """Inverse of :func:`to_dict` for :class:`StairParameters`."""
    return _from(StairParameters, data)


def stair_model_from_dict(data: Mapping) -> StairModel:
    """Inverse of :func:`to_dict` for :class:`StairModel`."""
    return _from(StairModel, data)
