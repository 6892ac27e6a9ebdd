"""BCF issues of the stair-code checks that did not pass.

BCF (BIM Collaboration Format) is how BIM teams pass issues about a model: a
zip of *topics*, each with a title, a description, labels and *viewpoints*
(a camera and the selected elements, by IFC GlobalId). This module writes one
topic per failing or indeterminate :class:`~scan2ifc.rules.RuleResult`:

* the element it concerns: the ``IfcStairFlight`` for a rule on one flight,
  the ``IfcStair`` for a whole-stair rule (selected in the viewpoint, and named
  in the description with its GlobalId);
* the rule's message, the code clause, the measured value with its standard
  uncertainty and coverage interval, and the limit;
* a perspective camera looking at the element's bounding box from above the
  south-west (its centre in the middle of a 60 degree view, far enough for the
  whole box to fit).

It is written with IfcOpenShell's BCF library (``bcf-client``) in BCF 2.1: the
library reads and writes 2.1 and 3.0 with the same handlers, IfcOpenShell's own
IDS checker (ifctester's BCF reporter) writes 2.1 with it, and 2.1 is the version
BIM viewers and issue trackers import most widely.

The file is deterministic: topic GUIDs are ``uuid5`` of the rule id and the
element's GlobalId, viewpoint and project ids are derived from them, dates are
``SOURCE_DATE_EPOCH`` (when set) or 2000-01-01, and the zip entries carry that
date too; the same checks of the same model give the same bytes.

>>> from scan2ifc.export.bcf import export_bcf                   # doctest: +SKIP
>>> export_bcf("issues.bcfzip", "stair.ifc", [(target, results)])
"""

from __future__ import annotations

import datetime
import math
import os
import uuid
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from bcf.v2 import model as mdl
from bcf.v2.bcfxml import BcfXml
from bcf.v2.topic import TopicHandler
from bcf.v2.visinfo import (
    VisualizationInfoHandler,
    build_camera_from_vectors,
    build_components,
)
from bcf.xml_parser import XmlParserSerializer
from xsdata.models.datatype import XmlDateTime

from ..atomic import atomic_path, staged_file
from ..errors import ParameterError, WriteError

#: namespace of every id this module derives (topics, viewpoints, the project)
NAMESPACE = uuid.UUID("0b8c5f5e-7d2a-5c1e-8f3b-5ca2f1cbcf21")
#: the date of every topic when SOURCE_DATE_EPOCH is not set (the IFC writer's fixed time stamp)
FIXED_DATE = datetime.datetime(2000, 1, 1, tzinfo=datetime.timezone.utc)
#: camera: field of view (degrees) and the direction it looks in (towards north-east, down)
FIELD_OF_VIEW = 60.0
VIEW_DIRECTION = (1.0, 1.0, -0.8)
#: camera distance at least this (metres), so a small element is not seen from inside
MIN_DISTANCE = 1.5

Box = tuple[tuple[float, float, float], tuple[float, float, float]]


@dataclass(frozen=True)
class Issue:
    """One rule result that did not pass, tied to the element it concerns.

    element : GlobalId of the ``IfcStairFlight`` (rule on one flight) or ``IfcStair``;
    element_label : how the description names it ("flight 2 of Stair 1");
    result : the :class:`~scan2ifc.rules.RuleResult`.
    """

    guid: str
    element: str
    element_label: str
    result: object


def _when() -> datetime.datetime:
    epoch = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    if epoch.isdigit():
        return datetime.datetime.fromtimestamp(int(epoch), tz=datetime.timezone.utc)
    return FIXED_DATE


def bcf_issues(checks: Sequence[tuple[object, Sequence[object]]]) -> list[Issue]:
    """The issues of ``checks``: per stair a target and its rule results.

    A target has ``global_id``, ``name`` and ``element(flight)`` (see
    :class:`scan2ifc.ifc.locate.StairTarget`). Passing results make no issue.
    Topic GUIDs are ``uuid5(rule id, element GlobalId)``; a second result of the
    same rule on the same element (a flight the file has no element for falls
    back on its stair) gets the flight number into its key.
    """
    issues, used = [], set()
    for k, (target, results) in enumerate(checks):
        stair = target.name or f"stair {k + 1}"
        for r in results:
            if r.status == "pass":
                continue
            element = target.element(r.flight)
            label = stair if element == target.global_id else f"flight {r.flight + 1} of {stair}"
            key = f"{r.rule_id}\x1f{element}"
            if key in used:
                key += f"\x1fflight {r.flight}"
            n = 1
            while key in used:  # the same rule twice on one flight: keep every result, in order
                key, n = f"{key}\x1f{n}", n + 1
            used.add(key)
            issues.append(Issue(str(uuid.uuid5(NAMESPACE, key)), element, label, r))
    return issues


def _value(v: float | None, unit: str) -> str:
    if v is None or not math.isfinite(v):
        return "unknown"
    if unit == "m":
        return f"{v * 1000:.1f} mm"
    if unit == "deg":
        return f"{v:.1f} deg"
    return f"{v:g}"


def _limit(r) -> str:
    if r.unit == "m":
        return r.limit.format("mm", 1000.0)
    return r.limit.format("" if r.unit == "1" else r.unit)


def _title(issue: Issue) -> str:
    r = issue.result
    return f"{r.status.upper()}: {r.rule_id} ({issue.element_label})"


def _description(issue: Issue) -> str:
    r = issue.result
    lines = [r.message]
    if r.clause:
        lines.append(f"Clause: {r.clause}")
    measured = f"Measured: {_value(r.actual, r.unit)}"
    if r.actual is not None and math.isfinite(r.actual) and r.uncertainty:
        half = r.coverage * (r.uncertainty or 0.0)
        measured += (f" +- {_value(r.uncertainty or 0.0, r.unit)} (1 sigma); "
                     f"k = {r.coverage:g} interval {_value(r.actual - half, r.unit)} .. {_value(r.actual + half, r.unit)}")
    lines += [measured, f"Limit: {_limit(r)}",
              f"Verdict: {r.status} (pass / fail only when the whole interval is on one side of the limit)",
              f"Element: {issue.element} ({issue.element_label})"]
    return "\n".join(lines)


def camera(box: Box, *, field_of_view: float = FIELD_OF_VIEW,
           direction: Sequence[float] = VIEW_DIRECTION) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A perspective camera that sees the whole ``box``: (position, direction, up), metres.

    The camera looks along ``direction`` at the box's centre from the distance at
    which the box's bounding sphere fills the field of view (at least
    ``MIN_DISTANCE``); ``up`` is square to the direction, in its vertical plane.
    """
    lo, hi = np.asarray(box[0], float), np.asarray(box[1], float)
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(hi - lo)) / 2
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    distance = max(radius / math.sin(math.radians(field_of_view) / 2) * 1.1, MIN_DISTANCE)
    up = np.array([0.0, 0.0, 1.0]) - d[2] * d
    up /= np.linalg.norm(up)
    return centre - distance * d, d, up


def write_bcf(path: str | os.PathLike, issues: Sequence[Issue], *, boxes: Mapping[str, Box] | None = None,
              project_name: str = "scan2ifc", model_file: str = "", project_guid: str = "",
              author: str = "scan2ifc") -> int:
    """Write ``issues`` as a BCF 2.1 zip (one topic each) to ``path`` atomically; return the topic count.

    boxes : world bounding boxes (metres) by GlobalId (see
        :func:`scan2ifc.ifc.locate.element_boxes`); an issue whose element has a
        box gets a viewpoint aimed at it, the others a viewpoint that only selects it.
    model_file, project_guid : the IFC file the issues are about and its IfcProject
        GlobalId, recorded in each topic's header so a viewer can tell the model.
    """
    boxes = boxes or {}
    when = XmlDateTime.from_datetime(_when())
    xml = XmlParserSerializer()
    bcf = BcfXml.create_new(project_name, xml_handler=xml)
    # create_new draws a random project id: derive it from the model instead
    bcf.project_info.project.project_id = str(uuid.uuid5(NAMESPACE, f"project\x1f{project_guid or model_file}"))
    header = None
    if model_file or project_guid:
        header = mdl.Header(file=[mdl.HeaderFile(filename=model_file or None, date=when, is_external=True,
                                                 ifc_project=project_guid or None)])
    for index, issue in enumerate(issues, 1):
        r = issue.result
        topic = mdl.Topic(
            guid=issue.guid, title=_title(issue), description=_description(issue),
            creation_author=author, creation_date=when,
            topic_type="Error" if r.status == "fail" else "Warning", topic_status="Open",
            priority="High" if r.status == "fail" else "Normal",
            labels=[r.code, r.status], index=index,
        )
        handler = TopicHandler(topic_dir=Path(issue.guid), xml_handler=xml)
        handler.markup = mdl.Markup(header=header, topic=topic)
        components = build_components(issue.element)
        visinfo = mdl.VisualizationInfo(guid=str(uuid.uuid5(NAMESPACE, f"{issue.guid}\x1fviewpoint")),
                                        components=components)
        if issue.element in boxes:
            pos, d, up = camera(boxes[issue.element])
            visinfo.perspective_camera = build_camera_from_vectors(pos.tolist(), d.tolist(), up.tolist())
            visinfo.perspective_camera.field_of_view = FIELD_OF_VIEW
        handler.add_visinfo_handler(VisualizationInfoHandler(visinfo, xml_handler=xml))
        bcf.topics[issue.guid] = handler
    try:
        with atomic_path(path, suffix=".bcfzip") as tmp:
            bcf.save(tmp)
            _fix_zip_dates(tmp, _when())
    except OSError as exc:
        raise WriteError(f"{path}: cannot write the BCF file ({exc})") from None
    return len(issues)


def _fix_zip_dates(path: Path, when: datetime.datetime) -> None:
    """Give every zip entry the same date (the library stamps them with the clock)."""
    stamp = max(when, datetime.datetime(1980, 1, 1, tzinfo=datetime.timezone.utc)).timetuple()[:6]
    with zipfile.ZipFile(path) as z:
        entries = [(i.filename, z.read(i)) for i in z.infolist()]
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in entries:
            info = zipfile.ZipInfo(name, date_time=stamp)
            info.compress_type = zipfile.ZIP_STORED if name.endswith("/") else zipfile.ZIP_DEFLATED
            info.create_system = 0
            z.writestr(info, data)


def export_bcf(path: str | os.PathLike, ifc_path: str | os.PathLike,
               checks: Sequence[tuple[object, Sequence[object]]], *, project_name: str | None = None) -> int:
    """BCF issues of ``checks`` (per stair a target and its results) about the model ``ifc_path``.

    Reads the elements' boxes and the project's GlobalId from the IFC; returns the topic count.
    """
    from ..ifc.locate import element_boxes, project_global_id

    issues = bcf_issues(checks)
    now = staged_file(ifc_path)  # the IFC of this run may still wait under its temporary name
    boxes = element_boxes(now, [i.element for i in issues]) if issues else {}
    return write_bcf(path, issues, boxes=boxes, project_name=project_name or Path(ifc_path).stem,
                     model_file=Path(ifc_path).name, project_guid=project_global_id(now))


def export_check_bcf(path: str | os.PathLike, ifc_path: str | os.PathLike, stair_checks: Sequence[object]) -> int:
    """BCF issues of ``scan2ifc check``'s results (:class:`~scan2ifc.rules.StairCheck`) on an IFC file.

    The rules number flights as the check's records do, so each record's
    flights name the elements (``FlightRecord.element``).
    """
    from ..ifc.locate import StairTarget

    if Path(ifc_path).suffix.lower() == ".json":
        raise ParameterError(f"{ifc_path}: BCF issues point at IFC elements; give an .ifc file to check with --bcf")
    targets = [StairTarget(c.global_id, c.name, tuple(getattr(f, "element", "") for f in getattr(c.stair, "flights", ())))
               for c in stair_checks]
    return export_bcf(path, ifc_path, [(t, c.results) for t, c in zip(targets, stair_checks)])
