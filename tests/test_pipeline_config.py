"""The pipeline configuration: sections are the stage functions' keyword arguments."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
import tomllib

from scan2ifc import pipeline
from scan2ifc.cli import main
from scan2ifc.errors import ParameterError
from scan2ifc.types import PointCloud


def test_default_config_matches_stage_signatures():
    cfg = pipeline.default_config()
    assert set(cfg) == {"pipeline", *pipeline.STAGES}
    for section in pipeline.STAGES:
        sig = inspect.signature(pipeline._stage(section))
        for key, value in cfg[section].items():
            assert sig.parameters[key].default == value


def test_config_print_is_valid_toml_and_round_trips(tmp_path, capsys):
    assert main(["config", "--print"]) == 0
    text = capsys.readouterr().out
    parsed = tomllib.loads(text)
    assert parsed["pipeline"]["units"] == "auto"
    path = tmp_path / "pipeline.toml"
    path.write_text(text)
    again = pipeline.load_config(path)
    for section, values in parsed.items():
        for key, value in values.items():
            got = again[section][key]
            assert (list(got) if isinstance(got, tuple) else got) == value


def test_unknown_setting_is_a_clear_error(tmp_path):
    path = tmp_path / "pipeline.toml"
    path.write_text("[extract]\nno_such_setting = 1\n")
    with pytest.raises(ParameterError, match="no_such_setting"):
        pipeline.load_config(path)
    assert main(["config", "--config", str(path)]) == 2


def test_override_reaches_the_section(tmp_path):
    path = tmp_path / "pipeline.toml"
    path.write_text('[pipeline]\nunits = "mm"\n')
    assert pipeline.load_config(path)["pipeline"]["units"] == "mm"


@pytest.mark.parametrize(
    "scale, units, expected",
    [(1.0, "auto", 1.0), (1000.0, "auto", 0.001), (1.0, "m", 1.0), (1 / 0.3048, "ft", 0.3048)],
)
def test_units(scale, units, expected):
    rng = np.random.default_rng(0)
    xyz = rng.uniform(0, [12, 8, 6], size=(1000, 3)) * scale + [4.5e5 * scale, 5.4e6 * scale, 0]
    cloud = PointCloud(xyz)
    out, factor = pipeline.convert_units(cloud, units)
    assert factor == expected
    assert np.ptp(out.xyz[:, 0]) == pytest.approx(np.ptp(xyz[:, 0]) * expected)
    assert np.ptp(out.xyz, axis=0).max() < 13


def test_bad_units_rejected():
    with pytest.raises(ParameterError, match="'units' parameter"):
        pipeline.convert_units(PointCloud(np.zeros((3, 3))), "furlong")
