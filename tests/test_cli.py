"""The command line core: version, default command, exit codes, one-line errors."""

from __future__ import annotations

import pytest

from scan2ifc import __version__
from scan2ifc.cli import main


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        from scan2ifc.cli import build_parser

        build_parser()[0].parse_args(["--version"])
    assert exc.value.code == 0
    assert __version__ in capsys.readouterr().out
    assert main(["--version"]) == 0


def test_no_arguments_prints_help(capsys):
    assert main([]) == 2
    assert "usage" in capsys.readouterr().out


def test_default_command_is_run_and_errors_are_one_line(tmp_path, capsys):
    out = tmp_path / "stair.ifc"
    assert main([str(tmp_path / "missing.ply"), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.ply" in err[0] and "Traceback" not in err[0]
    assert not out.exists()


def test_unknown_option_is_a_usage_error(capsys):
    assert main(["info", "--no-such-option", "x.ply"]) == 2
