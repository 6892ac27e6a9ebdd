"""IMU readings taken with a depth frame: the gravity direction that levels it.

The format is the one the stair-perception Kinect V2 rig writes beside each frame
(``NNNN_imu.txt``)::

    [2018-4-13-Fri 21:41:50]
    Euler[0-2],Acc[0-2],Gyo[0-2],Mag[0-2]
    26.96,0.12,48.8,-442,0,875,10,-12,2,290,340,-200,

Euler angles in degrees (pitch, roll, yaw), then raw accelerometer, gyroscope and
magnetometer counts. A header line names the columns; a line of values follows.
Columns named ``Acc`` are all that levelling needs: at rest an accelerometer reads
the reaction to gravity, a vector pointing **up** whatever its scale (counts, mg or
m/s²).

Axis convention (worked out from the two Kinect frames in ``../shared/data`` and
their clouds): the IMU's axes are x forward along the camera's optical axis, y to
the left, z up (pitch = atan2(-Acc x, Acc z), positive nose down: 26.8 degrees
from ``-442, 0, 875`` where the file says 26.96; roll = atan2(Acc y, Acc z)). In
the camera's optical axes (x right, y down, z forward, as a depth camera gives
its points) the IMU's (x, y, z) are the camera's (z, -x, -y). The frame 0001 cloud
confirms it: its pixel rays show a camera looking 27.4 degrees down.

    >>> from scan2ifc.io.imu import parse_imu
    >>> r = parse_imu("Euler[0-2],Acc[0-2],Gyo[0-2],Mag[0-2]\\n26.96,0.12,48.8,-442,0,875,10,-12,2,290,340,-200,")
    >>> [round(float(v), 3) for v in r.up("camera")]
    [0.0, -0.893, -0.451]
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError, ReadError

#: the IMU's axes (forward, left, up) in the camera's optical axes (right, down, forward): columns
IMU_TO_CAMERA = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
#: the frames a reading's up direction can be given in (see :meth:`ImuReading.up`)
AXES = ("camera", "imu", "x-down")
_COLUMN = re.compile(r"^\s*([A-Za-z]+)\s*\[\s*(\d+)\s*-\s*(\d+)\s*\]\s*$")


@dataclass(frozen=True)
class ImuReading:
    """One IMU sample: named groups of values (``{"Euler": (3,), "Acc": (3,), ...}``)."""

    values: dict = field(default_factory=dict)
    time: str = ""
    source: str = ""

    @property
    def acceleration(self) -> np.ndarray:
        """(3,) float64, the accelerometer in the IMU's axes (raw units)."""
        acc = self.values.get("Acc")
        if acc is None or len(acc) != 3:
            raise ParameterError(f"{self.source or 'IMU reading'}: no three 'Acc' values to level with")
        return np.asarray(acc, float)

    @property
    def pitch_roll(self) -> tuple[float, float]:
        """Pitch (nose down positive) and roll in degrees, from the accelerometer."""
        ax, ay, az = self.acceleration
        return math.degrees(math.atan2(-ax, math.hypot(ay, az))), math.degrees(math.atan2(ay, az))

    def up(self, axes: str = "camera") -> np.ndarray:
        """The up direction, (3,) unit vector, in ``axes``:

        ``"camera"``: the depth camera's optical axes (x right, y down, z forward);
        ``"imu"``: the IMU's own (x forward, y left, z up);
        ``"x-down"``: a cloud the recording tool already turned with this reading into
        its gravity frame, x pointing down (the stair-perception tool writes its PCD
        files so): up is -x there, the reading only confirms it.
        """
        if axes not in AXES:
            raise ParameterError(f"The 'axes' parameter of ImuReading.up must be one of {AXES}. Got {axes!r} instead.")
        acc = self.acceleration
        norm = float(np.linalg.norm(acc))
        if not norm > 0:
            raise ParameterError(f"{self.source or 'IMU reading'}: the accelerometer reads zero; it gives no up direction")
        if axes == "x-down":
            return np.array([-1.0, 0.0, 0.0])
        up = acc / norm
        return up if axes == "imu" else IMU_TO_CAMERA @ up


def _columns(header: str) -> list[tuple[str, int]]:
    """``Euler[0-2],Acc[0-2]`` -> [("Euler", 3), ("Acc", 3)]."""
    out = []
    for part in (p for p in header.split(",") if p.strip()):
        m = _COLUMN.match(part)
        if m is None:
            out.append((part.strip(), 1))
            continue
        lo, hi = int(m.group(2)), int(m.group(3))
        out.append((m.group(1), hi - lo + 1))
    return out


def parse_imu(text: str, source: str = "") -> ImuReading:
    """An :class:`ImuReading` from the text of an IMU file (see the module docstring)."""
    name = source or "IMU reading"
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    stamp = lines.pop(0)[1:-1] if lines and lines[0].startswith("[") and lines[0].endswith("]") else ""
    if len(lines) < 2:
        raise ReadError(f"{name}: expected a header line (e.g. 'Euler[0-2],Acc[0-2],...') and a line of values")
    cols = _columns(lines[0])
    try:
        nums = [float(v) for v in lines[1].split(",") if v.strip()]
    except ValueError:
        raise ReadError(f"{name}: the values line is not comma-separated numbers: {lines[1][:60]!r}") from None
    need = sum(n for _, n in cols)
    if len(nums) < need:
        raise ReadError(f"{name}: the header names {need} values, the line has {len(nums)}")
    values, at = {}, 0
    for col, n in cols:
        values[col] = tuple(nums[at:at + n])
        at += n
    return ImuReading(values=values, time=stamp, source=source)


def read_imu(path: str | os.PathLike) -> ImuReading:
    """Read an IMU file (``NNNN_imu.txt``, see the module docstring).

    >>> reading = read_imu("0001_imu.txt")         # doctest: +SKIP
    >>> reading.up("camera")                      # doctest: +SKIP
    array([ 0.   , -0.893, -0.451])
    """
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read(1 << 16)
    except FileNotFoundError:
        raise ReadError(f"{path}: no such IMU file") from None
    except UnicodeDecodeError:
        raise ReadError(f"{path}: not a text IMU file") from None
    return parse_imu(text, str(path))
