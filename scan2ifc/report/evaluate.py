"""How far the extracted staircase is from the real one (the thesis's Table 12).

Per flight, the width, the tread height (riser height) and the tread width (going)
of the extraction are compared with the actual values: either a simulator's truth
(the :class:`~scan2ifc.types.StairParameters` it built the scene from) or tape
measurements in a CSV file. Staircases and flights are matched by position when
both sides have positions (truth files), by number when they do not (CSV).

Tape-measurement CSV format (one row per flight, metres, ``#`` starts a comment)::

    stair,flight,width,riser_height,going
    1,a,1.91,0.150,0.300
    1,b,1.86,0.150,0.300
    1,c,1.90,0.150,0.300

* ``stair``: the staircase's 1-based number in the result (in the order the result
  lists them) or its name;
* ``flight``: ``a``, ``b``, ``c`` ... or a 1-based number, bottom to top;
* ``width``, ``riser_height``, ``going``: the measured values in metres; a blank
  cell means "not measured" and that quantity is left out of the table.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ReadError, check_param
from ..types import Flight, Measured, StairModel, StairParameters, stair_model_from_dict, stair_parameters_from_dict
from ..types import to_dict as _plain

#: (field of Flight, the thesis's name)
QUANTITIES = (("width", "Width"), ("riser_height", "Tread Height"), ("going", "Tread Width"))


def _flight_label(index: int) -> str:
    from ..export.tables import flight_label

    return flight_label(index)


# --------------------------------------------------------------------------- tape measurements
@dataclass(frozen=True)
class TapeMeasurement:
    """One flight measured by hand (metres; NaN where not measured)."""

    stair: str
    flight: int  # 0-based, bottom to top
    width: float = math.nan
    riser_height: float = math.nan
    going: float = math.nan


def _parse_flight(text: str, where: str) -> int:
    t = text.strip().lower()
    if t.isdigit() and int(t) >= 1:
        return int(t) - 1
    if t.isalpha():
        n = 0
        for ch in t:
            n = n * 26 + (ord(ch) - ord("a") + 1)
        return n - 1
    raise ReadError(f"{where}: flight must be a letter (a, b, ...) or a number from 1, got {text!r}")


def _parse_length(text: str, where: str) -> float:
    t = (text or "").strip()
    if not t:
        return math.nan
    try:
        v = float(t.replace(",", ".")) if t.count(",") == 1 and "." not in t else float(t)
    except ValueError:
        raise ReadError(f"{where}: {text!r} is not a length in metres") from None
    if not math.isfinite(v) or v <= 0 or v > 20:
        raise ReadError(f"{where}: {text!r} is not a plausible length in metres (0..20)")
    return v


def read_tape_measurements(path: str | os.PathLike) -> tuple[TapeMeasurement, ...]:
    """Read a tape-measurement CSV (see the module docstring for its columns)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise ReadError(f"{path}: cannot read ({exc.strerror or exc})") from exc
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise ReadError(f"{path}: empty; expected a header 'stair,flight,width,riser_height,going'")
    dialect = csv.Sniffer().sniff(lines[0], delimiters=",;\t") if any(d in lines[0] for d in ";\t") else csv.excel
    reader = csv.DictReader(lines, dialect=dialect)
    header = [h.strip().lower() for h in (reader.fieldnames or [])]
    missing = [c for c in ("stair", "flight") if c not in header]
    if missing or not any(q in header for q, _ in QUANTITIES):
        raise ReadError(
            f"{path}: the header must name stair, flight and at least one of width, riser_height, going; got {','.join(header)}"
        )
    out = []
    for i, raw in enumerate(reader, start=2):
        row = {(k or "").strip().lower(): (v or "") for k, v in raw.items()}
        where = f"{path}:{i}"
        out.append(
            TapeMeasurement(
                stair=row["stair"].strip() or "1",
                flight=_parse_flight(row["flight"], where),
                **{q: _parse_length(row.get(q, ""), f"{where} ({q})") for q, _ in QUANTITIES},
            )
        )
    if not out:
        raise ReadError(f"{path}: no measurement rows under the header")
    return tuple(out)


# --------------------------------------------------------------------------- reading stairs
def parameters_from_model(model: StairModel) -> StairParameters:
    """The fitted design of ``model`` as :class:`StairParameters` (equal risers and goings)."""
    flights = []
    for f in model.flights:
        flights.append(
            Flight(
                risers=f.risers, treads=f.treads,
                riser_heights=(float(f.riser_height),) * f.risers, goings=(float(f.going),) * f.treads,
                riser_height=Measured(float(f.riser_height)), going=Measured(float(f.going)), width=Measured(float(f.width)),
                direction=tuple(f.direction), start=tuple(f.start), end=tuple(f.end), winder=f.winder,
            )
        )
    elev = sorted(model.storey_elevations) or [0.0]
    return StairParameters(
        flights=tuple(flights), bottom_elevation=Measured(elev[0]), top_elevation=Measured(elev[-1]),
        stair_type=model.stair_type, turn=model.turn, name=model.name, method=f"model:{model.template}",
    )


def _stairs_from_json(data: Any, path) -> tuple[StairParameters, ...]:
    if isinstance(data, dict):
        if "stairs" in data:
            items = data["stairs"]
        elif "models" in data:
            items = data["models"]
        elif "flights" in data:
            items = [data]
        else:
            raise ReadError(f"{path}: expected a list of staircases or an object with 'stairs' or 'models'")
    elif isinstance(data, list):
        items = data
    else:
        raise ReadError(f"{path}: expected a list of staircases or an object with 'stairs'")
    out = []
    for k, item in enumerate(items):
        if not isinstance(item, dict) or "flights" not in item:
            raise ReadError(f"{path}: staircase {k + 1} has no 'flights'")
        try:
            if "template" in item:  # a StairModel
                out.append(parameters_from_model(stair_model_from_dict(item)))
            else:
                out.append(stair_parameters_from_dict(item))
        except (TypeError, KeyError, ValueError) as exc:
            raise ReadError(f"{path}: staircase {k + 1} is not valid ({exc})") from exc
    return tuple(out)


def read_stairs(path: str | os.PathLike) -> tuple[StairParameters, ...]:
    """The staircases of a result: an IFC file, or JSON (a list of
    ``to_dict(StairParameters)``, ``{"stairs": [...]}`` or ``{"models": [...]}``)."""
    path = Path(path)
    if not path.is_file():
        raise ReadError(f"{path}: no such file")
    if path.suffix.lower() == ".ifc":
        return read_ifc_stairs(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ReadError(f"{path}: not a JSON file of staircases ({exc})") from exc
    return _stairs_from_json(data, path)


def read_truth_or_measurements(path: str | os.PathLike) -> tuple[StairParameters, ...] | tuple[TapeMeasurement, ...]:
    """A simulator truth (``.json``: ``{"schema_version": ..., "stairs": [...]}``) as
    StairParameters, or tape measurements (``.csv``) as :class:`TapeMeasurement`."""
    path = Path(path)
    if path.suffix.lower() in (".csv", ".txt", ".tsv"):
        return read_tape_measurements(path)
    return read_stairs(path)


# --------------------------------------------------------------------------- IFC
def read_ifc_stairs(path: str | os.PathLike) -> tuple[StairParameters, ...]:
    """Staircases of an IFC file as StairParameters, read by
    :func:`scan2ifc.ifc.read.read_ifc_stairs` (the file's stated values checked
    against its geometry, flight by flight)."""
    from ..ifc.read import read_ifc_stairs as _reader

    return tuple(getattr(r, "parameters", r) for r in _reader(path))


# --------------------------------------------------------------------------- the table
@dataclass(frozen=True)
class DeviationRow:
    """One line of the deviation table (metres); ``deviation = extracted - actual``."""

    stair: str
    flight: str
    quantity: str  # "Width", "Tread Height", "Tread Width"
    actual: float
    extracted: float

    @property
    def deviation(self) -> float:
        return self.extracted - self.actual

    @property
    def abs_deviation(self) -> float:
        return abs(self.deviation)


@dataclass(frozen=True)
class EvaluationTable:
    """Deviation between actual and extracted parameter values (thesis Table 12).

    rows : one per stair, flight and quantity with both values known.
    unmatched_truth / unmatched_extracted : flights (``"stair/flight"``) one side
    has and the other lacks; they are left out of the errors and listed.
    """

    rows: tuple[DeviationRow, ...]
    unmatched_truth: tuple[str, ...] = ()
    unmatched_extracted: tuple[str, ...] = ()
    truth_kind: str = "truth"  # "truth" or "tape"
    notes: tuple[str, ...] = field(default=())
    #: (stair, flight, actual risers, extracted risers) of matched flights (truth files only)
    risers: tuple[tuple[str, str, int, int], ...] = ()

    @property
    def riser_count_errors(self) -> tuple[tuple[str, str, int, int], ...]:
        """The matched flights whose riser count differs from the truth."""
        return tuple(r for r in self.risers if r[2] != r[3])

    @property
    def mean_error(self) -> float:
        """Mean absolute deviation over every row (m); NaN for an empty table."""
        vals = [r.abs_deviation for r in self.rows]
        return float(np.mean(vals)) if vals else math.nan

    @property
    def mean_signed_error(self) -> float:
        vals = [r.deviation for r in self.rows]
        return float(np.mean(vals)) if vals else math.nan

    def by_quantity(self) -> dict[str, dict[str, float]]:
        """Per quantity: mean signed error, mean absolute error, max absolute error (m), count."""
        out = {}
        for _, q in QUANTITIES:
            d = np.array([r.deviation for r in self.rows if r.quantity == q])
            if len(d):
                out[q] = {"mean": float(d.mean()), "mean_abs": float(np.abs(d).mean()), "max_abs": float(np.abs(d).max()), "count": int(len(d))}
        return out

    def to_dict(self) -> dict:
        """JSON-ready plain data (NaN becomes None)."""

        return _plain({
            "rows": [
                {"stair": r.stair, "flight": r.flight, "quantity": r.quantity, "actual": r.actual,
                 "extracted": r.extracted, "deviation": r.deviation, "abs_deviation": r.abs_deviation}
                for r in self.rows
            ],
            "mean_error": self.mean_error,
            "mean_signed_error": self.mean_signed_error,
            "by_quantity": self.by_quantity(),
            "unmatched_truth": list(self.unmatched_truth),
            "unmatched_extracted": list(self.unmatched_extracted),
            "truth_kind": self.truth_kind,
            "risers": [{"stair": s, "flight": f, "actual": a, "extracted": e} for s, f, a, e in self.risers],
        })

    def to_text(self, *, digits: int = 3) -> str:
        """The table as aligned text, grouped like the thesis's Table 12 (by quantity, then part)."""
        actual = "Tape" if self.truth_kind == "tape" else "Actual"
        header = ("Quantity", "Stair", "Part", f"{actual} (m)", "Extracted (m)", "Deviation (m)", "|Deviation| (m)")
        lines = []
        for _, q in QUANTITIES:
            for r in (r for r in self.rows if r.quantity == q):
                lines.append((q, r.stair, r.flight, f"{r.actual:.{digits}f}", f"{r.extracted:.{digits}f}",
                              _signed(r.deviation, digits), f"{r.abs_deviation:.{digits}f}"))
        widths = [max(len(h), *(len(l[i]) for l in lines)) if lines else len(h) for i, h in enumerate(header)]
        fmt = lambda cells: "  ".join(c.ljust(w) if i < 3 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths)))  # noqa: E731
        out = [fmt(header), "  ".join("-" * w for w in widths)]
        prev = None
        for l in lines:
            if prev is not None and l[0] != prev:
                out.append("")
            out.append(fmt((l[0] if l[0] != prev else "",) + l[1:]))
            prev = l[0]
        out.append("")
        for q, s in self.by_quantity().items():
            out.append(f"{q}: mean deviation {_signed(s['mean'], digits)} m, mean |deviation| {s['mean_abs']:.{digits}f} m, "
                       f"max {s['max_abs']:.{digits}f} m ({s['count']} flights)")
        out.append(f"Mean error: {self.mean_error:.{digits}f} m" if self.rows else "Mean error: n/a (nothing to compare)")
        if self.risers:
            bad = self.riser_count_errors
            out.append(
                f"Riser counts: {len(self.risers) - len(bad)} of {len(self.risers)} flights right"
                + ("; " + ", ".join(f"{s}/{f} {e} extracted, {a} actual" for s, f, a, e in bad) if bad else "")
            )
        if self.unmatched_truth:
            out.append("Not found in the result: " + ", ".join(self.unmatched_truth))
        if self.unmatched_extracted:
            out.append("Not in the truth: " + ", ".join(self.unmatched_extracted))
        out.extend(self.notes)
        return "\n".join(out)

    def __str__(self) -> str:
        return self.to_text()


def _signed(value: float, digits: int) -> str:
    """``+0.012`` / ``-0.012``; a value that rounds to zero prints ``+0.000`` (never ``-0.000``)."""
    if abs(value) < 0.5 * 10.0 ** -digits:
        value = 0.0
    return f"{value:+.{digits}f}"


def _stair_label(stair: StairParameters, index: int) -> str:
    return stair.name or str(index + 1)


def _flight_points(stair: StairParameters) -> np.ndarray:
    return np.array([[(a + b) / 2 for a, b in zip(f.start, f.end)] for f in stair.flights], dtype=float).reshape(-1, 3)


def _assign(cost: np.ndarray, max_cost: float) -> list[tuple[int, int]]:
    from scipy.optimize import linear_sum_assignment

    if cost.size == 0:
        return []
    r, c = linear_sum_assignment(cost)
    return [(int(i), int(j)) for i, j in zip(r, c) if cost[i, j] <= max_cost]


def _rows_for(label: str, ex: Flight, tr_values: dict[str, float], flight: str) -> list[DeviationRow]:
    rows = []
    for key, q in QUANTITIES:
        a = tr_values.get(key, math.nan)
        e = float(getattr(ex, key).value)
        if math.isfinite(a) and math.isfinite(e):
            rows.append(DeviationRow(label, flight, q, float(a), e))
    return rows


TruthLike = Sequence[StairParameters] | Sequence[TapeMeasurement]


def evaluate(
    extracted: Sequence[StairParameters],
    truth: TruthLike,
    *,
    max_distance: float = 3.0,
) -> EvaluationTable:
    """Compare extracted staircases with the truth, flight by flight.

    Parameters
    ----------
    extracted : sequence of StairParameters
        What the pipeline measured (or read back from its IFC).
    truth : sequence of StairParameters, or sequence of TapeMeasurement
        The simulator's truth (matched by position: staircases by the centroid of
        their flights, then flights by their mid-points, each an optimal one-to-one
        assignment) or tape measurements (matched by stair number or name and by
        flight letter, bottom to top).
    max_distance : float
        Metres; a staircase or flight farther than this from every counterpart
        stays unmatched.

    Returns
    -------
    EvaluationTable
        Width, tread height (riser height) and tread width (going) of every
        matched flight, actual against extracted, signed and absolute, and the
        mean error.
    """
    extracted = list(extracted)
    truth = list(truth)
    check_param(max_distance > 0, "max_distance", "evaluate", "a float in (0, inf)", max_distance)
    check_param(
        all(isinstance(s, StairParameters) for s in extracted),
        "extracted", "evaluate", "a sequence of StairParameters", [type(s).__name__ for s in extracted],
    )
    if truth and all(isinstance(t, TapeMeasurement) for t in truth):
        return _evaluate_tape(extracted, truth)
    check_param(
        all(isinstance(s, StairParameters) for s in truth),
        "truth", "evaluate", "a sequence of StairParameters or of TapeMeasurement", [type(s).__name__ for s in truth],
    )
    rows: list[DeviationRow] = []
    missing: list[str] = []
    extra: list[str] = []
    risers: list[tuple[str, str, int, int]] = []
    ex_c = [(_flight_points(s).mean(axis=0) if s.flights else np.full(3, np.inf)) for s in extracted]
    tr_c = [(_flight_points(s).mean(axis=0) if s.flights else np.full(3, np.inf)) for s in truth]
    cost = np.array([[np.linalg.norm(t - e) for e in ex_c] for t in tr_c]).reshape(len(truth), len(extracted))
    cost[~np.isfinite(cost)] = 1e12
    pairs = _assign(cost, max_distance)
    matched_t = {i for i, _ in pairs}
    matched_e = {j for _, j in pairs}
    for i, s in enumerate(truth):
        if i not in matched_t:
            missing.extend(f"{_stair_label(s, i)}/{_flight_label(k)}" for k in range(len(s.flights)))
    for j, s in enumerate(extracted):
        if j not in matched_e:
            extra.extend(f"{_stair_label(s, j)}/{_flight_label(k)}" for k in range(len(s.flights)))
    for i, j in sorted(pairs):
        ts, es = truth[i], extracted[j]
        label = _stair_label(ts, i)
        tp, ep = _flight_points(ts), _flight_points(es)
        fcost = np.linalg.norm(tp[:, None, :] - ep[None, :, :], axis=2) if len(tp) and len(ep) else np.zeros((len(tp), len(ep)))
        fpairs = dict(_assign(fcost, max_distance))
        for k, tf in enumerate(ts.flights):
            if k not in fpairs:
                missing.append(f"{label}/{_flight_label(k)}")
                continue
            ef = es.flights[fpairs[k]]
            risers.append((label, _flight_label(k), int(tf.risers), int(ef.risers)))
            rows.extend(_rows_for(label, ef, {key: float(getattr(tf, key).value) for key, _ in QUANTITIES}, _flight_label(k)))
        extra.extend(f"{label}/{_flight_label(m)} (extracted)" for m in range(len(es.flights)) if m not in fpairs.values())
    return EvaluationTable(tuple(rows), tuple(missing), tuple(extra), "truth", risers=tuple(risers))


def _evaluate_tape(extracted: list[StairParameters], tape: list[TapeMeasurement]) -> EvaluationTable:
    rows: list[DeviationRow] = []
    missing: list[str] = []
    by_name = {s.name: k for k, s in enumerate(extracted) if s.name}
    used: set[tuple[int, int]] = set()
    # flights bottom to top (the convention already; sorting guards results written otherwise)
    ordered = [sorted(s.flights, key=lambda f: (f.start[2], f.end[2])) for s in extracted]
    for t in tape:
        k = by_name.get(t.stair)
        if k is None and t.stair.isdigit() and 1 <= int(t.stair) <= len(extracted):
            k = int(t.stair) - 1
        label = f"{t.stair}/{_flight_label(t.flight)}"
        if k is None or t.flight >= len(ordered[k]):
            missing.append(label)
            continue
        used.add((k, t.flight))
        rows.extend(_rows_for(t.stair, ordered[k][t.flight], {q: getattr(t, q) for q, _ in QUANTITIES}, _flight_label(t.flight)))
    extra = [
        f"{_stair_label(s, k)}/{_flight_label(m)}"
        for k, s in enumerate(extracted) for m in range(len(s.flights)) if (k, m) not in used
    ]
    return EvaluationTable(tuple(rows), tuple(missing), tuple(extra), "tape")
