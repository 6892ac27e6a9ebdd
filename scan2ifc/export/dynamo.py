"""A Dynamo graph (.dyn, the JSON format of Dynamo 2.x) that sets the fitted
parameters on a Revit stair (the thesis's Figure 26).

The graph reads the "Parameters" sheet written by :func:`~scan2ifc.export.export_excel`
with ``DSOffice.Data.OpenXMLImportExcel`` (works without Excel installed), picks the
values the thesis picks (sum of steps, sum of heights, average tread width, each run's
width) plus the two level offsets, and writes them with
``Revit.Elements.Element.SetParameterByName``:

==========================  ==========================  ===========================
Revit element               parameter                   from the sheet
==========================  ==========================  ===========================
the selected stair          Desired Number of Risers    Total/Average, Steps
the selected stair          Actual Tread Depth          Total/Average, Tread Width
the selected stair          Base Offset / Top Offset    Total/Average, offsets
each run, bottom to top     Actual Run Width            flight a, b, c ..., Width
==========================  ==========================  ===========================

Wiring::

    File Path ─┐
    "Parameters" ─ Data.OpenXMLImportExcel ─┬─ List.GetItemAtIndex (Total row) ─┐
                                            └───────────────────────────────────┴─ Code Block (picks × unit)
    Select Model Element ─ SetParameterByName (risers) ─ (tread depth) ─ (base offset) ─ (top offset)
        ─ Python Script (runs, bottom to top) ─ List.GetItemAtIndex (run i) ─ SetParameterByName (run width i)

Revit's ``SetParameterByName`` takes lengths in the project's *display* unit, so
the graph multiplies the sheet's metres by a "metres to project length unit" number
(1000 for millimetres, the Revit metric template's unit; change it in the graph for
other projects).

The file path node holds the path of the workbook relative to the ``.dyn`` (Dynamo
resolves it against the graph's folder), also as its hint: the graph holds no absolute
path, so it is the same bytes wherever it is written.
"""

from __future__ import annotations

import json
import logging
import os
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..atomic import staged_file, write_text
from ..errors import check_param
from .excel import COL, flight_count, read_parameter_sheet

log = logging.getLogger(__name__)

DYNAMO_VERSION = "2.12.0.4556"
_NS = uuid.UUID("5a2f6c1e-94d0-4f7e-8a43-2b7f1c0d9e61")

#: Revit parameter names the graph writes
STAIR_PARAMETERS = {
    "risers": "Desired Number of Risers",
    "tread_depth": "Actual Tread Depth",
    "base_offset": "Base Offset",
    "top_offset": "Top Offset",
}
RUN_WIDTH_PARAMETER = "Actual Run Width"

#: metres -> project display unit
LENGTH_UNITS = {"m": 1.0, "cm": 100.0, "mm": 1000.0, "ft": 1.0 / 0.3048, "in": 1.0 / 0.0254}

_RUNS_SCRIPT = """# scan2ifc: the runs of the selected stair, bottom to top
import clr
clr.AddReference("RevitNodes")
import Revit
clr.ImportExtensions(Revit.Elements)
clr.AddReference("RevitServices")
from RevitServices.Persistence import DocumentManager

doc = DocumentManager.Instance.CurrentDBDocument
stair = UnwrapElement(IN[0])
if isinstance(stair, list):
    stair = stair[0]
runs = [doc.GetElement(i) for i in stair.GetStairsRuns()]
runs.sort(key=lambda run: run.BaseElevation)
OUT = [run.ToDSType(True) for run in runs]
"""


class _Graph:
    """A tiny builder of Dynamo 2.x workspace JSON with deterministic ids."""

    def __init__(self, seed: str):
        self.seed = seed
        self.nodes: list[dict] = []
        self.views: list[dict] = []
        self.connectors: list[dict] = []
        self.groups: list[dict] = []
        self._n = 0

    def uid(self, *parts: Any) -> str:
        self._n += 1
        return uuid.uuid5(_NS, "/".join(map(str, (self.seed, self._n) + parts))).hex

    @staticmethod
    def _port(pid: str, name: str, description: str, default: bool = False) -> dict:
        return {
            "Id": pid,
            "Name": name,
            "Description": description,
            "UsingDefaultValue": default,
            "Level": 2,
            "UseLevels": False,
            "KeepListStructure": False,
        }

    def node(
        self,
        concrete: str,
        node_type: str,
        name: str,
        x: float,
        y: float,
        inputs=(),
        outputs=(),
        description: str = "",
        replication: str = "Disabled",
        is_input: bool = False,
        **extra,
    ) -> dict:
        nid = self.uid("node", name)
        node = {"ConcreteType": concrete, "NodeType": node_type, **extra, "Id": nid}
        node["Inputs"] = [
            self._port(self.uid(nid, "in", i), n, d, dflt) for i, (n, d, dflt) in enumerate(inputs)
        ]
        node["Outputs"] = [self._port(self.uid(nid, "out", i), n, d) for i, (n, d) in enumerate(outputs)]
        node["Replication"] = replication
        node["Description"] = description
        self.nodes.append(node)
        self.views.append(
            {
                "ShowGeometry": True,
                "Name": name,
                "Id": nid,
                "IsSetAsInput": is_input,
                "IsSetAsOutput": False,
                "Excluded": False,
                "X": float(x),
                "Y": float(y),
            }
        )
        return node

    def function(self, signature: str, name: str, x, y, inputs, outputs, description: str) -> dict:
        return self.node(
            "Dynamo.Graph.Nodes.ZeroTouch.DSFunction, DynamoCore", "FunctionNode", name, x, y,
            inputs, outputs, description, replication="Auto", FunctionSignature=signature,
        )

    def code_block(self, code: str, inputs: list[str], name: str, x, y) -> dict:
        statements = [line for line in code.splitlines() if line.strip()]
        return self.node(
            "Dynamo.Graph.Nodes.CodeBlockNodeModel, DynamoCore", "CodeBlockNode", name, x, y,
            [(v, v, False) for v in inputs],
            [("", f"Value of expression at line {i + 1}") for i in range(len(statements))],
            "Allows for DesignScript code to be authored directly", Code=code,
        )

    def connect(self, src: dict, out_index: int, dst: dict, in_index: int) -> None:
        start = src["Outputs"][out_index]["Id"]
        end = dst["Inputs"][in_index]["Id"]
        self.connectors.append(
            {"Start": start, "End": end, "Id": uuid.uuid5(_NS, f"{self.seed}/{start}->{end}").hex}
        )

    def group(self, title: str, nodes: list[dict], colour: str) -> None:
        ids = [n["Id"] for n in nodes]
        views = [v for v in self.views if v["Id"] in ids]
        left = min(v["X"] for v in views) - 20
        top = min(v["Y"] for v in views) - 80
        width = max(v["X"] for v in views) - left + 260
        height = max(v["Y"] for v in views) - top + 140
        self.groups.append(
            {
                "Id": uuid.uuid5(_NS, f"{self.seed}/group/{title}").hex,
                "Title": title,
                "DescriptionText": "",
                "IsExpanded": True,
                "WidthAdjustment": 0.0,
                "HeightAdjustment": 0.0,
                "Nodes": ids,
                "HasNestedGroups": False,
                "Left": left,
                "Top": top,
                "Width": width,
                "Height": height,
                "FontSize": 24.0,
                "GroupStyleId": "00000000-0000-0000-0000-000000000000",
                "InitialTop": top,
                "InitialHeight": height,
                "TextblockHeight": 30.0,
                "Background": colour,
            }
        )


def _relative_path(target: Path, start: Path) -> str:
    """``target`` relative to the folder ``start``, written the way Dynamo writes it
    (Windows separators, ``.\\`` for a file beside the graph)."""
    try:
        rel = os.path.relpath(target, start)
    except ValueError:  # another drive on Windows
        return str(target)
    rel = rel.replace("/", "\\")
    return rel if rel.startswith("..") else ".\\" + rel


def build_dynamo_graph(
    path: str | os.PathLike,
    excel_path: str | os.PathLike,
    *,
    flights: int,
    sheet: str = "Parameters",
    length_unit: str = "mm",
    python_engine: str = "CPython3",
    name: str | None = None,
) -> dict:
    """The Dynamo workspace (a JSON-ready dict) that :func:`export_dynamo` writes.

    Parameters
    ----------
    path : the ``.dyn`` path (only its folder and name are used).
    excel_path : the workbook the graph reads.
    flights : number of flight rows in the sheet (one run per flight in Revit).
    sheet : the parameter sheet to read.
    length_unit : the Revit project's length display unit, a key of :data:`LENGTH_UNITS`.
    python_engine : "CPython3" (Dynamo 2.7 and later) or "IronPython2".
    """
    check_param(isinstance(flights, int) and flights >= 1, "flights", "build_dynamo_graph", "an int >= 1", flights)
    check_param(length_unit in LENGTH_UNITS, "length_unit", "build_dynamo_graph", f"one of {sorted(LENGTH_UNITS)}", length_unit)
    check_param(python_engine in ("CPython3", "IronPython2"), "python_engine", "build_dynamo_graph", "'CPython3' or 'IronPython2'", python_engine)
    path = Path(path)
    excel_path = Path(excel_path)
    g = _Graph(f"{path.name}|{excel_path.name}|{sheet}|{flights}")
    imported = _import_nodes(g, path, excel_path, sheet)
    picks = _pick_nodes(g, imported[2], flights, length_unit)
    stair_nodes = _stair_parameter_nodes(g, picks.picks)
    run_nodes = _run_nodes(g, stair_nodes[-1], 1380 + 560 * len(_STAIR_KEYS), picks.picks, flights, python_engine)
    g.group("Import the Excel file", list(imported), "#FFB9F9E1")
    g.group("Selecting specific indexes from sublist", [picks.total_index, picks.total_row, picks.unit, picks.picks, picks.watch],
            "#FFFFC999")
    g.group("Stair parameters", stair_nodes, "#FFC1D676")
    g.group("Runs: actual run width", run_nodes, "#FFA4E1FF")
    return _workspace(g, path, excel_path, imported[0], picks.unit, flights=flights, sheet=sheet, length_unit=length_unit,
                      name=name)


#: output port of each value of the "Stair values from the sheet" code block
_PICK_OUTPUT = {"risers": 0, "run_widths": 1, "height": 2, "tread_depth": 3, "base_offset": 4, "top_offset": 5}
#: the stair's own parameters, set one after the other
_STAIR_KEYS = ("risers", "tread_depth", "base_offset", "top_offset")
_SET_INPUTS = [
    ("element", "Revit.Elements.Element", False),
    ("parameterName", "The name of the parameter to set.\n\nstring", False),
    ("value", "The value.\n\nvar", False),
]
_SET_DESCRIPTION = "Set one of the element's parameters.\n\nElement.SetParameterByName (parameterName: string, value: var): Element"
_GET_INPUTS = [("list", "List to fetch an item from.\n\nvar[]..[]", False), ("index", "Index of the item to be fetched.\n\nint", False)]
_GET_DESCRIPTION = ("Returns an item from the given list that's located at the specified index.\n\n"
                    "List.GetItemAtIndex (list: var[]..[], index: int): var[]..[]")


def _import_nodes(g: _Graph, path: Path, excel_path: Path, sheet: str) -> tuple[dict, dict, dict]:
    """The file path, sheet name and Excel importer nodes."""
    excel_abs = excel_path.resolve()
    file_node = g.node(
        "CoreNodeModels.Input.Filename, CoreNodeModels", "ExtensionNode", "File Path", 0, 0,
        outputs=[("", "File Path")], description="Allows you to select a file on the system to get its file path.",
        # no absolute path: the same graph wherever it is written (Dynamo resolves both against the graph's folder)
        is_input=True, HintPath=_relative_path(excel_abs, path.resolve().parent),
        InputValue=_relative_path(excel_abs, path.resolve().parent),
    )
    sheet_node = g.node(
        "CoreNodeModels.Input.StringInput, CoreNodeModels", "StringInputNode", "Sheet Name", 0, 140,
        outputs=[("", "String")], description="Creates a string.", InputValue=sheet,
    )
    importer = g.function(
        "DSOffice.Data.OpenXMLImportExcel@string,string,int,int,bool", "Data.OpenXMLImportExcel", 320, 40,
        [
            ("filePath", "File representing the Excel workbook\n\nstring", False),
            ("sheetName", "Name of the worksheet containing data\n\nstring", False),
            ("startRow", "Start row for reading data. Enter 0 for Row 1, 1 for Row 2, etc.\n\nint\nDefault value : 0", True),
            ("startColumn", "Start column for reading data. Enter 0 for Column A, 1 for Column B, etc.\n\nint\nDefault value : 0", True),
            ("readAsString", "Toggle to read cells as strings\n\nbool\nDefault value : false", True),
        ],
        [("data", "Rows of data from the Excel worksheet")],
        "Read data from a Microsoft Excel spreadsheet. Data is read by row and returned in a series of lists by row.\n\n"
        "Data.OpenXMLImportExcel (filePath: string, sheetName: string, startRow: int = 0, startColumn: int = 0, readAsString: bool = false): var[][]",
    )
    g.connect(file_node, 0, importer, 0)
    g.connect(sheet_node, 0, importer, 1)
    return file_node, sheet_node, importer


@dataclass(frozen=True)
class _Picks:
    """The nodes that pick the stair's values out of the imported rows (thesis: "Selecting specific indexes from sublist")."""

    total_index: dict
    total_row: dict
    unit: dict
    picks: dict
    watch: dict


def _pick_nodes(g: _Graph, importer: dict, flights: int, length_unit: str) -> _Picks:
    total_index = g.code_block(f"{flights + 1};", [], "Total/Average row index", 320, 260)
    total_row = g.function(
        "DSCore.List.GetItemAtIndex@var[]..[],int", "List.GetItemAtIndex", 640, 200,
        [("list", "List to fetch an item from.\n\nvar[]..[]", False), ("index", "Index of the item to be fetched.\n\nint", False)],
        [("item", "Item in the list at the given index.")],
        "Returns an item from the given list that's located at the specified index.\n\nList.GetItemAtIndex (list: var[]..[], index: int): var[]..[]",
    )
    g.connect(importer, 0, total_row, 0)
    g.connect(total_index, 0, total_row, 1)
    unit = g.node(
        "CoreNodeModels.Input.DoubleInput, CoreNodeModels", "NumberInputNode", "Metres to project length unit", 320, 400,
        outputs=[("", "Double")], description="Creates a number.", is_input=True,
        NumberType="Double", InputValue=LENGTH_UNITS[length_unit],
    )
    widths = ", ".join(f"data[{i + 1}][{COL['width']}]" for i in range(flights))
    # statement order fixes the ports: Dynamo numbers a code block's inputs by the first
    # appearance of each free variable (total, data, s) and its outputs by statement
    code = "\n".join(
        [
            f"risers = Math.Floor(total[{COL['steps']}] + 0.5);",
            f"runWidths = [{widths}] * s;",
            f"height = total[{COL['height']}] * s;",
            f"treadDepth = total[{COL['tread_width']}] * s;",
            f"baseOffset = total[{COL['base_offset']}] * s;",
            f"topOffset = total[{COL['top_offset']}] * s;",
        ]
    )
    picks = g.code_block(code, ["total", "data", "s"], "Stair values from the sheet", 960, 160)
    g.connect(total_row, 0, picks, 0)
    g.connect(importer, 0, picks, 1)
    g.connect(unit, 0, picks, 2)
    watch = g.node(
        "CoreNodeModels.Watch, CoreNodeModels", "ExtensionNode", "Total height (project unit)", 1380, 520,
        inputs=[("", "Node to show output from", False)], outputs=[("", "Node output")],
        description="Visualize the node's output",
    )
    g.connect(picks, _PICK_OUTPUT["height"], watch, 0)
    return _Picks(total_index, total_row, unit, picks, watch)


def _stair_parameter_nodes(g: _Graph, picks: dict) -> list[dict]:
    """The stair's selection and its chain of parameter setters; the last node is the last setter."""
    select = g.node(
        "Dynamo.Nodes.DSModelElementSelection, DSRevitNodesUI", "ExtensionNode", "Select Model Element (the stair)", 960, -260,
        outputs=[("Element", "The selected elements.")], description="Select a model element from the document.",
        is_input=True, InstanceId=[],
    )
    previous, x = select, 1380
    stair_nodes = [select]
    for key in _STAIR_KEYS:
        pname = g.node(
            "CoreNodeModels.Input.StringInput, CoreNodeModels", "StringInputNode", f"Parameter: {STAIR_PARAMETERS[key]}",
            x - 40, -120, outputs=[("", "String")], description="Creates a string.", InputValue=STAIR_PARAMETERS[key],
        )
        setter = g.function(
            "Revit.Elements.Element.SetParameterByName@string,var", "Element.SetParameterByName", x + 260, -260,
            _SET_INPUTS, [("Element", "Element")], _SET_DESCRIPTION,
        )
        g.connect(previous, 0, setter, 0)
        g.connect(pname, 0, setter, 1)
        g.connect(picks, _PICK_OUTPUT[key], setter, 2)
        stair_nodes += [pname, setter]
        previous, x = setter, x + 560
    return stair_nodes


def _run_nodes(g: _Graph, previous: dict, x: float, picks: dict, flights: int, python_engine: str) -> list[dict]:
    """The runs of the stair and the setters of their widths (thesis: "Separating ChildElements into subelements")."""
    runs = g.node(
        "PythonNodeModels.PythonNode, PythonNodeModels", "PythonScriptNode", "Runs of the stair, bottom to top", x, -260,
        inputs=[("IN[0]", "Input #0", False)], outputs=[("OUT", "Result of the python script")],
        description="Runs an embedded Python script.", Code=_RUNS_SCRIPT, Engine=python_engine, VariableInputPorts=True,
    )
    g.connect(previous, 0, runs, 0)
    run_name = g.node(
        "CoreNodeModels.Input.StringInput, CoreNodeModels", "StringInputNode", f"Parameter: {RUN_WIDTH_PARAMETER}",
        x, 40, outputs=[("", "String")], description="Creates a string.", InputValue=RUN_WIDTH_PARAMETER,
    )
    run_nodes = [runs, run_name]
    indices = g.code_block("\n".join(f"{i};" for i in range(flights)), [], "Run indices", x, 200)
    run_nodes.append(indices)
    for i in range(flights):
        y = -260 + 300 * i
        run_i = g.function("DSCore.List.GetItemAtIndex@var[]..[],int", f"Run {i + 1}", x + 420, y, _GET_INPUTS,
                           [("item", "Item in the list at the given index.")], _GET_DESCRIPTION)
        width_i = g.function("DSCore.List.GetItemAtIndex@var[]..[],int", f"Width of run {i + 1}", x + 420, y + 140, _GET_INPUTS,
                             [("item", "Item in the list at the given index.")], _GET_DESCRIPTION)
        setter = g.function(
            "Revit.Elements.Element.SetParameterByName@string,var", "Element.SetParameterByName", x + 800, y,
            _SET_INPUTS, [("Element", "Element")], _SET_DESCRIPTION,
        )
        g.connect(runs, 0, run_i, 0)
        g.connect(indices, i, run_i, 1)
        g.connect(picks, _PICK_OUTPUT["run_widths"], width_i, 0)
        g.connect(indices, i, width_i, 1)
        g.connect(run_i, 0, setter, 0)
        g.connect(run_name, 0, setter, 1)
        g.connect(width_i, 0, setter, 2)
        run_nodes += [run_i, width_i, setter]
    return run_nodes


def _workspace(g: _Graph, path: Path, excel_path: Path, file_node: dict, unit: dict, *, flights: int, sheet: str,
               length_unit: str, name: str | None) -> dict:
    """The workspace JSON around the graph's nodes, connectors and groups."""
    title = name or path.stem
    return {
        "Uuid": str(uuid.uuid5(_NS, f"workspace/{g.seed}")),
        "IsCustomNode": False,
        "Description": (
            f"scan2ifc: sets the staircase parameters of {excel_path.name} (sheet {sheet!r}) on the selected Revit stair "
            f"and its {flights} run(s). Lengths are multiplied by the 'Metres to project length unit' number."
        ),
        "Name": title,
        "ElementResolver": {"ResolutionMap": {"Math": {"Key": "DSCore.Math", "Value": "DSCoreNodes.dll"}}},
        "Inputs": [
            {
                "Id": file_node["Id"], "Name": "File Path", "Type": "string",
                "Value": file_node["InputValue"], "Description": "The Excel file written by scan2ifc",
            },
            {
                "Id": unit["Id"], "Name": "Metres to project length unit", "Type": "number",
                "Value": str(LENGTH_UNITS[length_unit]), "Description": "1000 for millimetres, 1 for metres, 3.28084 for feet",
            },
        ],
        "Outputs": [],
        "Nodes": g.nodes,
        "Connectors": g.connectors,
        "Dependencies": [],
        "NodeLibraryDependencies": [],
        "Bindings": [],
        "View": {
            "Dynamo": {
                "ScaleFactor": 1.0,
                "HasRunWithoutCrash": False,
                "IsVisibleInDynamoLibrary": True,
                "Version": DYNAMO_VERSION,
                "RunType": "Manual",
                "RunPeriod": "1000",
            },
            "Camera": {
                "Name": "Background Preview", "EyeX": -17.0, "EyeY": 24.0, "EyeZ": 50.0,
                "LookX": 12.0, "LookY": -13.0, "LookZ": -58.0, "UpX": 0.0, "UpY": 1.0, "UpZ": 0.0,
            },
            "NodeViews": g.views,
            "Annotations": g.groups,
            "X": 0.0,
            "Y": 0.0,
            "Zoom": 0.5,
        },
    }


def export_dynamo(
    path: str | os.PathLike,
    excel_path: str | os.PathLike,
    *,
    sheet: str = "Parameters",
    length_unit: str = "mm",
    python_engine: str = "CPython3",
) -> None:
    """Write a Dynamo 2.x graph (``.dyn``) that applies ``excel_path`` to a Revit stair.

    Parameters
    ----------
    path : path-like
        The ``.dyn`` file to write (atomically).
    excel_path : path-like
        A workbook written by :func:`~scan2ifc.export.export_excel`; it must exist,
        its ``sheet`` tells the graph how many runs to set.
    sheet : str
        The parameter sheet ("Parameters", or "Parameters 2" ... for further stairs).
    length_unit : {"mm", "m", "cm", "ft", "in"}
        The Revit project's length display unit (``SetParameterByName`` takes display
        units); the graph's unit number node can still be changed in Dynamo.
    python_engine : {"CPython3", "IronPython2"}
        Engine of the Python node that lists the stair's runs.
    """
    # the workbook may be staged beside its target, not renamed yet (outputs appear together)
    rows = read_parameter_sheet(staged_file(excel_path), sheet=sheet)
    n = flight_count(rows, path=f"{excel_path} [{sheet}]")
    graph = build_dynamo_graph(path, excel_path, flights=n, sheet=sheet, length_unit=length_unit, python_engine=python_engine)
    write_text(path, json.dumps(graph, indent=2))
    log.info("wrote %s (%d runs, reading %s)", path, n, excel_path)
