"""The Revit bridge: an Excel workbook of the fitted parameters and a Dynamo graph
that sets them on a Revit stair (thesis section 4.3, Tables 9-11, Figure 26).

::

    from scan2ifc.export import export_excel, export_dynamo
    export_excel([model], "stair.xlsx", checks=[results])
    export_dynamo("stair.dyn", "stair.xlsx")
"""

from .dynamo import build_dynamo_graph, export_dynamo
from .excel import export_excel, parameter_sheet_name, read_parameter_sheet

__all__ = ["export_excel", "export_dynamo", "build_dynamo_graph", "parameter_sheet_name", "read_parameter_sheet"]
