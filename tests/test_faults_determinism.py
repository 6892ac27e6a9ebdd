"""The same input and seed give byte-identical outputs, in every format, wherever they are written.

openpyxl stamps a workbook with the time of saving (docProps/core.xml and every
ZIP member's date), a Dynamo graph used to carry the workbook's absolute path,
and the HTML report its run-time table: each is checked by writing twice.
"""

from __future__ import annotations

import io as _io
import zipfile
from pathlib import Path

import pytest

from scan2ifc.cli import main
from scan2ifc.design.templates import load_template
from scan2ifc.export import export_dynamo, export_excel

REPO = Path(__file__).resolve().parents[1]


def _model():
    return load_template("HALF_TURN_STAIR_LEFT").build()


def test_the_workbook_is_the_same_bytes_at_another_time(tmp_path, monkeypatch):
    import datetime

    import openpyxl.writer.excel as writer

    class Later(datetime.datetime):  # openpyxl asks for "now" while saving: make it differ between saves
        calls = 0

        @classmethod
        def now(cls, tz=None):
            cls.calls += 1
            return datetime.datetime(2030, 1, 1, 0, 0, cls.calls, tzinfo=tz)

    monkeypatch.setattr(writer.datetime, "datetime", Later)
    a, b = tmp_path / "a.xlsx", tmp_path / "b.xlsx"
    export_excel([_model()], a)
    export_excel([_model()], b)
    assert Later.calls >= 2
    assert a.read_bytes() == b.read_bytes()
    with zipfile.ZipFile(a) as z:
        assert {i.date_time for i in z.infolist()} == {(2000, 1, 1, 0, 0, 0)}
        core = z.read("docProps/core.xml").decode()
    assert "2000-01-01T00:00:00Z" in core and "2030" not in core


def test_the_workbook_takes_its_time_from_source_date_epoch(tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")  # 2023-11-14T22:13:20Z
    path = tmp_path / "a.xlsx"
    export_excel([_model()], path)
    with zipfile.ZipFile(_io.BytesIO(path.read_bytes())) as z:
        assert {i.date_time for i in z.infolist()} == {(2023, 11, 14, 22, 13, 20)}
        assert "2023-11-14T22:13:20Z" in z.read("docProps/core.xml").decode()


def test_the_dynamo_graph_holds_no_absolute_path(tmp_path):
    outs = []
    for folder in (tmp_path / "one", tmp_path / "two" / "deeper"):
        folder.mkdir(parents=True)
        export_excel([_model()], folder / "stair.xlsx")
        export_dynamo(folder / "stair.dyn", folder / "stair.xlsx")
        outs.append((folder / "stair.dyn").read_bytes())
    assert outs[0] == outs[1]
    assert str(tmp_path).encode() not in outs[0]


def test_the_report_is_the_same_bytes_and_its_timings_are_an_option(tmp_path):
    from scan2ifc.report import render_report

    a, b = tmp_path / "a.html", tmp_path / "b.html"
    render_report(a, models=[_model()], title="t")
    render_report(b, models=[_model()], title="t")
    assert a.read_bytes() == b.read_bytes()
    assert "Run time" not in a.read_text()
    render_report(b, models=[_model()], title="t", timings={"read": 0.5})
    assert "Run time" in b.read_text()


@pytest.mark.slow
def test_two_runs_give_the_same_bytes_in_every_format(tmp_path, capsys):
    scan = REPO / "samples" / "straight.laz"
    runs = []
    for name in ("first", "second/deeper"):
        d = tmp_path / name
        d.mkdir(parents=True)
        rc = main([str(scan), "-o", str(d / "s.ifc"), "--json", str(d / "s.json"), "--dyn", str(d / "s.dyn"),
                   "--report", str(d / "s.html"), "--seed", "3", "-q"])
        assert rc == 0, capsys.readouterr().err
        runs.append({p.name: p.read_bytes() for p in sorted(d.iterdir())})
    assert sorted(runs[0]) == ["s.dyn", "s.html", "s.ifc", "s.json", "s.xlsx"]
    for name in runs[0]:
        assert runs[0][name] == runs[1][name], name
    assert b"Run time" not in runs[0]["s.html"]
