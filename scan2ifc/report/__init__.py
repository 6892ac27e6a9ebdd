"""Reports: the HTML report with the thesis's pictures, and the evaluation of a
result against a truth (the thesis's Table 12).

::

    from scan2ifc.report import render_report, evaluate, read_truth_or_measurements
    render_report("report.html", cloud=cloud, labels=labels, stairs=stairs, models=models,
                  checks=checks, timings=timings)
    table = evaluate(read_stairs("params.json"), read_truth_or_measurements("truth.json"))
    print(table.to_text())
"""

from .evaluate import (
    DeviationRow,
    EvaluationTable,
    TapeMeasurement,
    evaluate,
    parameters_from_model,
    read_ifc_stairs,
    read_stairs,
    read_tape_measurements,
    read_truth_or_measurements,
)
from .html import render_report

__all__ = [
    "render_report",
    "evaluate",
    "EvaluationTable",
    "DeviationRow",
    "TapeMeasurement",
    "read_truth_or_measurements",
    "read_tape_measurements",
    "read_stairs",
    "read_ifc_stairs",
    "parameters_from_model",
]
