"""The Excel workbook that carries the fitted parameters to Revit (thesis section 4.3).

The thesis's users took a staircase to Revit through an Excel file read by a Dynamo
script. :func:`export_excel` writes that file: a "Parameters" sheet laid out like the
thesis's Tables 9-11 (one row per flight "a", "b", "c" ... and a Total/Average row),
and sheets with the landings, the storeys, every step's measured riser and going, the
code checks' verdicts and the measurement uncertainty.

Every value is stored as a number (no formulas): readers such as Dynamo's
``Data.OpenXMLImportExcel`` read the stored cell values, and a formula written by
openpyxl has no cached value until a spreadsheet program recalculates it. Lengths are
metres, the unit is named in each header.

Layout of a "Parameters" sheet (zero-based, as Dynamo indexes the imported rows)::

    row 0        Flight | Steps | Width (m) | Length (m) | Height (m) | Tread Height (m) | Tread Width (m) | Base Offset (m) | Top Offset (m)
    rows 1..n    a, b, c ... one per flight, bottom to top (the offsets are blank)
    row n+1      Total/Average | sum of steps | | | sum of heights | height/steps | mean going | base offset | top offset

The first staircase's sheet is "Parameters"; further staircases get "Parameters 2",
"Parameters 3" ... The long tables (Landings, Storeys, Steps, Checks, Uncertainty)
hold every staircase, with its number in the first column.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..atomic import atomic_path
from ..errors import ReadError, WriteError, check_param
from ..reproducible import deterministic_zip, fixed_time
from ..types import StairModel
from . import tables

log = logging.getLogger(__name__)

#: header of the parameter sheet, thesis Tables 9-11 plus the two level offsets
PARAMETER_HEADER = (
    "Flight",
    "Steps",
    "Width (m)",
    "Length (m)",
    "Height (m)",
    "Tread Height (m)",
    "Tread Width (m)",
    "Base Offset (m)",
    "Top Offset (m)",
)
#: zero-based column of each quantity in the parameter sheet
COL = {name: i for i, name in enumerate(("flight", "steps", "width", "length", "height", "tread_height", "tread_width", "base_offset", "top_offset"))}
TOTAL_LABEL = "Total/Average"

SHEETS = ("Parameters", "Landings", "Storeys", "Steps", "Checks", "Uncertainty")

_METRE_FORMAT = "0.000"
_FINE_FORMAT = "0.0000"


def parameter_sheet_name(index: int) -> str:
    """Sheet name of staircase ``index`` (0-based): "Parameters", "Parameters 2", ..."""
    return "Parameters" if index == 0 else f"Parameters {index + 1}"


def _num(value):
    """A finite float, or None (an empty cell) for NaN/inf/None."""
    v = tables.as_number(value)
    return v


def _tidy(value):
    """:func:`_num`, with floating-point noise (below a nanometre) written as 0."""
    v = _num(value)
    return 0.0 if v is not None and abs(v) < 1e-9 else v


def _write_table(ws, header: Sequence[str], rows: Sequence[Sequence[Any]], formats: dict[int, str] | None = None):
    from openpyxl.styles import Font

    ws.append(list(header))
    for cell in ws[1]:
        cell.font = Font(bold=True)
    for row in rows:
        ws.append(list(row))
    if formats:
        for col, fmt in formats.items():
            for r in range(2, len(rows) + 2):
                cell = ws.cell(row=r, column=col + 1)
                if isinstance(cell.value, float):
                    cell.number_format = fmt
    for i, name in enumerate(header):
        width = max([len(str(name))] + [len(str(r[i])) if i < len(r) and isinstance(r[i], str) else 8 for r in rows])
        ws.column_dimensions[_col_letter(i)].width = min(max(width + 2, 10), 60)
    ws.freeze_panes = "A2"


def _col_letter(i: int) -> str:
    from openpyxl.utils import get_column_letter

    return get_column_letter(i + 1)


def _parameter_rows(model: StairModel) -> list[list]:
    rows: list[list] = []
    for r in tables.flight_rows(model):
        rows.append([r.label, r.steps, r.width, r.length, r.height, r.tread_height, r.tread_width, None, None])
    t = tables.total_row(model)
    rows.append([TOTAL_LABEL, t.steps, None, None, t.height, _num(t.tread_height), _num(t.tread_width), _tidy(t.base_offset), _tidy(t.top_offset)])
    return rows


def export_excel(
    models: Sequence[StairModel],
    path: str | os.PathLike,
    *,
    checks: Sequence[Sequence[Any]] | None = None,
) -> None:
    """Write the fitted staircases to an Excel workbook (``.xlsx``), atomically.

    Parameters
    ----------
    models : sequence of StairModel
        The fitted staircases; ``model.measured`` (when present) supplies the
        per-step risers and goings and the uncertainties.
    path : path-like
        The ``.xlsx`` file to write; replaced only once it is complete.
    checks : sequence of sequences of RuleResult or mapping, optional
        ``checks[i]`` are the code-check results of ``models[i]``: objects or dicts
        with ``rule_id``, ``status`` ("pass", "fail", "indeterminate"), ``actual``,
        ``uncertainty``, ``limit``, ``unit`` and ``message``.

    Examples
    --------
    >>> export_excel([model], "stair.xlsx")           # doctest: +SKIP
    >>> export_dynamo("stair.dyn", "stair.xlsx")      # doctest: +SKIP
    """
    models = list(models)
    check_param(len(models) > 0, "models", "export_excel", "a non-empty sequence of StairModel", models)
    check_param(
        all(isinstance(m, StairModel) for m in models),
        "models", "export_excel", "a sequence of StairModel", [type(m).__name__ for m in models],
    )
    check_param(
        checks is None or len(checks) <= len(models),
        "checks", "export_excel", "None or one sequence of results per model",
        None if checks is None else f"{len(checks)} sequences for {len(models)} models",
    )
    from openpyxl import Workbook

    wb = Workbook()
    first = wb.active
    fmt = {c: _METRE_FORMAT for c in range(2, 9)}
    for k, model in enumerate(models):
        ws = first if k == 0 else wb.create_sheet()
        ws.title = parameter_sheet_name(k)
        _write_table(ws, PARAMETER_HEADER, _parameter_rows(model), {**fmt, COL["tread_height"]: _FINE_FORMAT, COL["tread_width"]: _FINE_FORMAT})
    for table in (_landings(models), _storeys(models), _steps(models), _checks(models, checks), _uncertainties(models)):
        _write_table(wb.create_sheet(table.sheet), table.header, table.rows, table.formats)
    # openpyxl stamps the workbook and its ZIP members with the current time: the same
    # staircase must give the same bytes, so every time is the fixed one (SOURCE_DATE_EPOCH)
    wb.properties.created = wb.properties.modified = fixed_time()
    try:
        with atomic_path(path, suffix=".xlsx") as tmp:
            wb.save(tmp)
            tmp.write_bytes(deterministic_zip(tmp.read_bytes()))
    except OSError as exc:
        raise WriteError(f"{path}: cannot write: {exc.strerror or exc}") from None
    log.info("wrote %s (%d staircase(s))", path, len(models))


@dataclass(frozen=True)
class _Table:
    """One long sheet of the workbook: its name, header, rows and the number format of some columns."""

    sheet: str
    header: tuple[str, ...]
    rows: list[list]
    formats: dict[int, str]


def _landings(models: Sequence[StairModel]) -> _Table:
    rows = []
    for k, model in enumerate(models):
        for r in tables.landing_rows(model):
            rows.append([k + 1, r.index, r.elevation, r.thickness, r.length, r.width, r.area, r.flight_below, r.flight_above, r.outline])
    return _Table(
        "Landings",
        ("Stair", "Landing", "Elevation (m)", "Thickness (m)", "Length (m)", "Width (m)", "Area (m2)", "Flight Below", "Flight Above", "Outline x y (m)"),
        rows,
        {c: _METRE_FORMAT for c in range(2, 7)},
    )


def _storeys(models: Sequence[StairModel]) -> _Table:
    rows = []
    for k, model in enumerate(models):
        bottom, top = tables.stair_bottom_top(model)
        base, topoff = tables.level_offsets(model)
        m = model.measured
        for j, z in enumerate(sorted(model.storey_elevations)):
            rows.append([k + 1, j + 1, float(z), None, None])
        rows.append([k + 1, "stair bottom", _num(bottom), _num(m.bottom_elevation.uncertainty) if m else None, _tidy(base)])
        rows.append([k + 1, "stair top", _num(top), _num(m.top_elevation.uncertainty) if m else None, _tidy(topoff)])
    return _Table(
        "Storeys",
        ("Stair", "Storey", "Elevation (m)", "Uncertainty (m)", "Offset from Level (m)"),
        rows,
        {2: _METRE_FORMAT, 3: _FINE_FORMAT, 4: _METRE_FORMAT},
    )


def _steps(models: Sequence[StairModel]) -> _Table:
    rows = []
    for k, model in enumerate(models):
        for r in tables.step_rows(model):
            rows.append([
                k + 1, r.flight, r.step, r.riser_height, _num(r.going), r.tread_elevation,
                r.model_riser_height, _num(r.model_going),
                _tidy(r.riser_height - r.model_riser_height),
                _tidy(r.going - r.model_going), r.source,
            ])
    return _Table(
        "Steps",
        ("Stair", "Flight", "Step", "Riser Height (m)", "Going (m)", "Tread Elevation (m)",
         "Model Riser Height (m)", "Model Going (m)", "Riser Deviation (m)", "Going Deviation (m)", "Source"),
        rows,
        {c: _FINE_FORMAT for c in range(3, 10)},
    )


def _checks(models: Sequence[StairModel], checks) -> _Table:
    rows = []
    for k in range(len(models)):
        for c in tables.checks_for(checks, k):
            rows.append([
                k + 1, c["flight"], c["rule_id"], c["status"], _num(c["actual"]), _num(c["uncertainty"]),
                c["limit_min"], c["limit_max"], c["limit_text"], c["unit"], c["message"], c["clause"],
            ])
    return _Table(
        "Checks",
        ("Stair", "Flight", "Rule", "Status", "Actual", "Uncertainty (1 sigma)", "Limit Min", "Limit Max", "Limit", "Unit", "Message", "Clause"),
        rows,
        {4: _FINE_FORMAT, 5: _FINE_FORMAT, 6: _FINE_FORMAT, 7: _FINE_FORMAT},
    )


def _uncertainties(models: Sequence[StairModel]) -> _Table:
    rows = []
    for k, model in enumerate(models):
        for r in tables.uncertainty_rows(model.measured, model):
            rows.append([k + 1, r.item, r.quantity, _num(r.value), _num(r.uncertainty), r.support, _num(r.residual), r.unit])
    return _Table(
        "Uncertainty",
        ("Stair", "Item", "Quantity", "Value", "Uncertainty (1 sigma)", "Support (points or steps)", "Residual (RMS)", "Unit"),
        rows,
        {3: _FINE_FORMAT, 4: _FINE_FORMAT, 6: _FINE_FORMAT},
    )


def read_parameter_sheet(path: str | os.PathLike, *, sheet: str = "Parameters") -> list[list]:
    """The rows of a parameter sheet as Dynamo's importer returns them (values only).

    Used by :func:`scan2ifc.export.export_dynamo` to learn the number of flights.
    """
    from openpyxl import load_workbook


    try:
        wb = load_workbook(path, read_only=True, data_only=True)
    except FileNotFoundError as exc:
        raise ReadError(f"{path}: no such file; write it first with export_excel") from exc
    except Exception as exc:  # openpyxl raises many kinds for a broken zip
        raise ReadError(f"{path}: not a readable .xlsx workbook ({exc})") from exc
    try:
        if sheet not in wb.sheetnames:
            raise ReadError(f"{path}: has no sheet {sheet!r} (sheets: {', '.join(wb.sheetnames)})")
        return [list(r) for r in wb[sheet].iter_rows(values_only=True)]
    finally:
        wb.close()


def flight_count(rows: Sequence[Sequence[Any]], path="workbook") -> int:
    """Number of flight rows in the parameter-sheet ``rows`` (header first, total last)."""

    if not rows or tuple(rows[0][: len(PARAMETER_HEADER)]) != PARAMETER_HEADER:
        raise ReadError(f"{path}: the sheet is not a scan2ifc parameter sheet (its header differs)")
    labels = [r[0] for r in rows[1:]]
    if TOTAL_LABEL not in labels:
        raise ReadError(f"{path}: the parameter sheet has no {TOTAL_LABEL!r} row")
    n = labels.index(TOTAL_LABEL)
    if n == 0 or any(not isinstance(v, (int, float)) or math.isnan(v) for r in rows[1 : n + 1] for v in (r[COL["width"]],)):
        raise ReadError(f"{path}: the parameter sheet has no flight rows with a width")
    return n
