"""Bad input: one clear line naming the file and the problem, exit code 2, no traceback, no partial file."""

from __future__ import annotations

import os
import re

import numpy as np
import pytest

from scan2ifc import io
from scan2ifc.cli import main
from scan2ifc.errors import ReadError, WriteError
from scan2ifc.types import PointCloud


def _one_error_line(capsys, path, problem):
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith("scan2ifc: error: ")
    assert str(path) in lines[0]
    assert problem in lines[0], lines[0]
    return lines[0]


def _ply_header(n, fmt="binary_little_endian"):
    return (
        f"ply\nformat {fmt} 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    ).encode()


def bad_files(tmp_path):
    """(path, expected problem) for every kind of bad input."""
    cases = []
    cases.append((tmp_path / "missing.ply", "no such file"))
    (tmp_path / "folder.ply").mkdir()
    cases.append((tmp_path / "folder.ply", "is a directory"))
    (tmp_path / "scan.obj").write_text("v 1 2 3\n")
    cases.append((tmp_path / "scan.obj", "unknown point-cloud extension '.obj' (supported: .asc .csv .e57 .las .laz .pcd .ply .pts .txt .xyz)"))
    (tmp_path / "trunc.ply").write_bytes(_ply_header(100) + b"\0" * 120)
    cases.append((tmp_path / "trunc.ply", "truncated PLY file"))
    (tmp_path / "corrupt.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex -3\nend_header\n")
    cases.append((tmp_path / "corrupt.ply", "corrupt PLY header, line 3"))
    (tmp_path / "nohead.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n")
    cases.append((tmp_path / "nohead.ply", "no 'end_header'"))
    (tmp_path / "notply.ply").write_bytes(b"\x89PNG....")
    cases.append((tmp_path / "notply.ply", "not a PLY file"))
    (tmp_path / "empty.ply").write_bytes(_ply_header(0))
    cases.append((tmp_path / "empty.ply", "holds no points"))
    (tmp_path / "empty.xyz").write_text("")
    cases.append((tmp_path / "empty.xyz", "holds no points"))
    (tmp_path / "onlyheader.csv").write_text("x,y,z\n")
    cases.append((tmp_path / "onlyheader.csv", "holds no points"))
    (tmp_path / "zero.pts").write_text("0\n")
    cases.append((tmp_path / "zero.pts", "holds no points"))
    (tmp_path / "words.xyz").write_text("1 2 3\n4 5 6\n7 8 nine\n")
    cases.append((tmp_path / "words.xyz", "line 3: not a row of 3 numbers"))
    (tmp_path / "allnan.xyz").write_text("nan 1 2\n3 inf 4\n")
    cases.append((tmp_path / "allnan.xyz", "none of its 2 points is valid (all are NaN or infinite)"))
    (tmp_path / "trunc.pcd").write_bytes(
        b"VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 9\nHEIGHT 1\nPOINTS 9\nDATA binary\n" + b"\0" * 20
    )
    cases.append((tmp_path / "trunc.pcd", "truncated PCD file"))
    (tmp_path / "bad.las").write_bytes(b"NOTLAS" + b"\0" * 300)
    cases.append((tmp_path / "bad.las", "corrupt LAS/LAZ header"))
    (tmp_path / "bad.e57").write_bytes(b"\0" * 2048)
    cases.append((tmp_path / "bad.e57", "corrupt E57 file"))
    return cases


def test_every_bad_input_gives_one_line_and_exit_2(tmp_path, capsys):
    for path, problem in bad_files(tmp_path):
        before = set(os.listdir(tmp_path))
        rc = main(["info", str(path)])
        assert rc == 2, path
        _one_error_line(capsys, path, problem)
        assert set(os.listdir(tmp_path)) == before  # nothing written beside the input
        with pytest.raises(ReadError) as exc:
            io.read(path)
        msg = str(exc.value)
        assert "\n" not in msg and msg.startswith(f"{path}: ")


def test_debug_shows_the_traceback(tmp_path, capsys):
    rc = main(["info", "--debug", str(tmp_path / "missing.ply")])
    assert rc == 2
    assert "Traceback" in capsys.readouterr().err


def test_nan_coordinates_dropped_with_warning(tmp_path, capsys):
    rec = np.array([(0, 0, 0), (np.nan, 1, 1), (1, np.inf, 1), (2, 2, 2)], dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4")])
    p = tmp_path / "nan.ply"
    p.write_bytes(_ply_header(4) + rec.tobytes())
    assert main(["info", str(p)]) == 0
    captured = capsys.readouterr()
    assert "4 (2 valid)" in " ".join(captured.out.split())
    cloud = io.read(p)
    assert len(cloud) == 2


def test_over_the_memory_budget(tmp_path, capsys):
    n = 100_000
    p = tmp_path / "big.ply"
    p.write_bytes(_ply_header(n) + np.zeros(3 * n, dtype="<f4").tobytes())
    with pytest.raises(ReadError, match=r"big\.ply: reading its 100,000 points needs about 2\.4 MB, over the memory budget of 1\.0 MB"):
        io.read(p, max_memory_bytes=1_000_000)
    # the CLI option, through a command that reads (info streams and has no budget to exceed)
    import argparse

    from scan2ifc.io.options import add_read_arguments, read_kwargs

    parser = argparse.ArgumentParser()
    add_read_arguments(parser)
    kw = read_kwargs(parser.parse_args(["--max-memory", "1M"]))
    assert kw == {"max_memory_bytes": 1 << 20}
    with pytest.raises(ReadError, match="over the memory budget"):
        io.read(p, **kw)


def test_text_budget_from_file_size(tmp_path):
    p = tmp_path / "big.xyz"
    p.write_text("1.000 2.000 3.000\n" * 20_000)
    with pytest.raises(ReadError, match=r"reading its 20,001 points needs about"):
        io.read(p, max_memory_bytes=100_000)


def test_failed_write_leaves_no_file(tmp_path):
    bad = PointCloud(np.zeros((3, 3)), {"name": np.array(["a", "b", "c"])})
    for ext in ("ply", "las", "pcd", "xyz", "e57"):
        target = tmp_path / f"out.{ext}"
        with pytest.raises(WriteError, match=rf"out\.{ext}: "):
            io.write(bad, target)
        assert not target.exists()
    assert list(tmp_path.iterdir()) == []  # no temporary left either


def test_write_refuses_nan_unknown_extension_and_missing_folder(tmp_path):
    nan = PointCloud(np.array([[0.0, 0.0, np.nan]]))
    with pytest.raises(WriteError, match="1 points with NaN"):
        io.write(nan, tmp_path / "n.ply")
    with pytest.raises(WriteError, match=r"unknown point-cloud extension '\.obj'"):
        io.write(PointCloud(np.zeros((1, 3))), tmp_path / "n.obj")
    with pytest.raises(WriteError, match="does not exist"):
        io.write(PointCloud(np.zeros((1, 3))), tmp_path / "nowhere" / "n.ply")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write anywhere")
def test_unwritable_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(WriteError, match="cannot write"):
            io.write(PointCloud(np.zeros((1, 3))), ro / "a.ply")
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o700)


def test_write_interrupted_midway_leaves_no_file(tmp_path, monkeypatch):
    """A writer that fails after writing part of the file (disk full, say)."""
    from scan2ifc.io import ply

    def half_then_fail(cloud, path, **kw):
        with open(path, "wb") as f:
            f.write(b"ply\nformat binary_little_endian 1.0\n")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(ply, "write", half_then_fail)
    target = tmp_path / "full.ply"
    with pytest.raises(WriteError, match=r"full\.ply: cannot write: No space left on device"):
        io.write(PointCloud(np.zeros((2, 3))), target)
    assert list(tmp_path.iterdir()) == []


def test_unknown_read_option():
    with pytest.raises(TypeError, match="colums"):
        io.read("x.ply", colums="x,y,z")


def test_read_settings_are_keyword_arguments():
    """pipeline.toml's [read] section is read()'s keyword arguments."""
    import inspect

    from scan2ifc.pipeline import default_config

    params = inspect.signature(io.read).parameters
    assert [p for p in params if params[p].kind is inspect.Parameter.KEYWORD_ONLY] == [
        "columns", "delimiter", "skip_rows", "max_memory_bytes", "units",
    ]
    # units is the pipeline's own setting ([pipeline] units), not a second one in [read]
    assert list(default_config()["read"]) == ["columns", "delimiter", "skip_rows", "max_memory_bytes"]


def test_text_option_on_a_binary_format_is_ignored_with_a_warning(tmp_path, caplog):
    p = tmp_path / "a.ply"
    io.write(PointCloud(np.zeros((2, 3))), p)
    with caplog.at_level("WARNING", logger="scan2ifc"):
        assert len(io.read(p, columns="x,y,z")) == 2
    assert "'columns' option does not apply to PLY files" in caplog.text


def test_pipeline_stops_at_bad_input_without_output(tmp_path, capsys):
    """The main command reads first: a bad scan gives exit 2, one line, and no IFC file."""
    pytest.importorskip("scan2ifc.pipeline")
    n = 100_000
    big = tmp_path / "big.ply"
    big.write_bytes(_ply_header(n) + np.zeros(3 * n, dtype="<f4").tobytes())
    (tmp_path / "bad").mkdir()
    cases = [(big, ["--max-memory", "1M"], "over the memory budget")]
    cases += [(p, [], problem) for p, problem in bad_files(tmp_path / "bad")]
    for path, extra, problem in cases:
        out = tmp_path / "stair.ifc"
        rc = main([str(path), "-o", str(out), *extra])
        assert rc == 2, path
        _one_error_line(capsys, path, problem)
        assert not out.exists()
        assert not [f for f in os.listdir(tmp_path) if f.startswith(".stair.ifc")]  # no temporary left


@pytest.mark.parametrize(
    "kw,message",
    [
        ({"skip_rows": -1}, "The 'skip_rows' parameter of read must be an int in [0, inf). Got -1 instead."),
        ({"delimiter": "|"}, "The 'delimiter' parameter of read must be one of"),
        ({"max_memory_bytes": "lots"}, "The 'max_memory_bytes' parameter of read must be a positive number"),
        ({"max_memory_bytes": 0}, "The 'max_memory_bytes' parameter"),
        ({"columns": 3}, "The 'columns' parameter"),
    ],
)
def test_read_settings_are_validated(tmp_path, kw, message):
    from scan2ifc.errors import ParameterError

    p = tmp_path / "a.xyz"
    p.write_text("1 2 3\n")
    with pytest.raises(ParameterError, match=re.escape(message)):
        io.read(p, **kw)


def test_memory_budget_as_a_size_string(tmp_path):
    p = tmp_path / "a.xyz"
    p.write_text("1 2 3\n" * 1000)
    with pytest.raises(ReadError, match="over the memory budget of 1.0 KB"):
        io.read(p, max_memory_bytes="1000B")
    assert len(io.read(p, max_memory_bytes="1G")) == 1000
