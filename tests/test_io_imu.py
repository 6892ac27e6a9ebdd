"""IMU readings: the stair-perception format, and the gravity's up in the camera's axes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scan2ifc.errors import ParameterError, ReadError
from scan2ifc.io.imu import IMU_TO_CAMERA, parse_imu, read_imu

HEADER = "Euler[0-2],Acc[0-2],Gyo[0-2],Mag[0-2]"


def _text(acc, stamp="[2018-4-13-Fri 21:41:50]"):
    return f"{stamp}\n{HEADER}\n10.0,2.0,48.8,{acc[0]},{acc[1]},{acc[2]},10,-12,2,290,340,-200,\n"


def test_groups_named_by_the_header(tmp_path):
    p = tmp_path / "0001_imu.txt"
    p.write_text(_text((-442, 0, 875)))
    r = read_imu(p)
    assert r.time == "2018-4-13-Fri 21:41:50"
    assert r.values["Euler"] == (10.0, 2.0, 48.8)
    assert r.values["Acc"] == (-442.0, 0.0, 875.0)
    assert r.values["Mag"] == (290.0, 340.0, -200.0)
    assert r.source == str(p)


def test_up_of_a_camera_pitched_down_and_rolled():
    # a camera pitched 30 degrees down, rolled 10 degrees right side down: up in its optical axes
    pitch, roll = math.radians(30.0), math.radians(10.0)
    up_imu = np.array([-math.sin(pitch), math.cos(pitch) * math.sin(roll), math.cos(pitch) * math.cos(roll)])
    r = parse_imu(_text(tuple(981.0 * up_imu)))
    p, q = r.pitch_roll
    assert p == pytest.approx(30.0, abs=1e-3) and q == pytest.approx(10.0, abs=1e-3)
    up = r.up("camera")
    assert np.allclose(up, IMU_TO_CAMERA @ up_imu, atol=1e-3)
    # looking down: up leans against the optical axis (z forward) and the image's y (down); rolled right
    # side down, it leans to the camera's left (-x)
    assert up[2] == pytest.approx(-math.sin(pitch), abs=1e-3)
    assert up[1] < -0.8 and up[0] < -0.1
    assert np.allclose(r.up("imu"), up_imu, atol=1e-3)
    assert np.array_equal(r.up("x-down"), [-1.0, 0.0, 0.0])


def test_bad_files_say_what_is_wrong(tmp_path):
    with pytest.raises(ReadError, match="no such IMU file"):
        read_imu(tmp_path / "missing.txt")
    with pytest.raises(ReadError, match="header line"):
        parse_imu("1,2,3\n")
    with pytest.raises(ReadError, match="names 12 values"):
        parse_imu(f"{HEADER}\n1,2,3,\n")
    with pytest.raises(ParameterError, match="reads zero"):
        parse_imu(_text((0, 0, 0))).up()
    with pytest.raises(ParameterError, match="'axes' parameter"):
        parse_imu(_text((0, 0, 1))).up("enu")
