"""Designing a stair from a measurement: parametric templates and the fit.

:mod:`scan2ifc.stairs` measures a stair (levelling, instances, extraction);
this package turns the measurement into a design: a template (a parametric stair
design stored as data in ``templates/stairs``) fitted to the measured flights and
landings and checked against them, or the stair as measured where no template agrees.
"""

from __future__ import annotations

from .fit import compare_with_measurement, fit_template, model_from_measurement
from .templates import StairTemplate, load_template, load_templates

__all__ = ["StairTemplate", "compare_with_measurement", "fit_template", "load_template", "load_templates",
           "model_from_measurement"]
