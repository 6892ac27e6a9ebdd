"""The shared command-line read options."""

from __future__ import annotations

import argparse
import doctest

import pytest

from scan2ifc.io import options


def parser(**kw):
    p = argparse.ArgumentParser()
    options.add_read_arguments(p, **kw)
    return p


def test_docstring_example():
    assert doctest.testmod(options).failed == 0


def test_only_the_options_given_are_passed_on():
    assert options.read_kwargs(parser().parse_args([])) == {}
    args = parser().parse_args(["--columns", "x,y,z", "--delimiter", "semicolon", "--skip-rows", "3", "--max-memory", "512M"])
    assert options.read_kwargs(args) == {
        "columns": "x,y,z", "delimiter": "semicolon", "skip_rows": 3, "max_memory_bytes": 512 << 20,
    }


@pytest.mark.parametrize("argv", [["--skip-rows", "-1"], ["--skip-rows", "two"], ["--max-memory", "lots"],
                                  ["--max-memory", "0"], ["--delimiter", "pipe"]])
def test_bad_values_are_usage_errors(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        parser().parse_args(argv)
    assert exc.value.code == 2


def test_without_memory_option():
    with pytest.raises(SystemExit):
        parser(memory=False).parse_args(["--max-memory", "1G"])


def test_delimiter_names_reach_the_text_reader(tmp_path):
    from scan2ifc import io

    p = tmp_path / "s.txt"
    p.write_text("1;2;3\n4;5;6\n")
    args = parser().parse_args(["--delimiter", "semicolon"])
    cloud = io.read(p, **options.read_kwargs(args))
    assert cloud.xyz.tolist() == [[1, 2, 3], [4, 5, 6]]
