"""A layout no design describes is still modelled, flight by flight as measured, and written to IFC."""

from __future__ import annotations

import pytest

from scan2ifc.errors import ParameterError
from scan2ifc.stairs.fit import fit_template
from scan2ifc.types import Flight, Measured, StairParameters


def _flight(start, direction, risers, h, g, w):
    treads = risers - 1
    end = (start[0] + direction[0] * g * treads, start[1] + direction[1] * g * treads, start[2] + h * risers)
    return Flight(risers=risers, treads=treads, riser_heights=(h,) * risers, goings=(g,) * treads,
                  riser_height=Measured(h, 0.001, 100), going=Measured(g, 0.002, 100), width=Measured(w, 0.01, 100),
                  direction=direction, start=start, end=end)


def _six_flights():
    # six 3-riser flights turning 90 degrees each time round an open well: no shipped design has six
    h, g, w = 0.15, 0.30, 1.0
    dirs = [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0), (1.0, 0.0), (0.0, 1.0)]
    flights, x, y, z = [], 0.0, 0.0, 0.0
    for d in dirs:
        f = _flight((x, y, z), d, 3, h, g, w)
        flights.append(f)
        x, y, z = f.end[0] + d[0] * w, f.end[1] + d[1] * w, f.end[2]
    return StairParameters(flights=tuple(flights), bottom_elevation=Measured(0.0), top_elevation=Measured(z),
                           stair_type="NOTDEFINED", turn="left", name="well")


def test_unknown_layout_is_modelled_as_measured(tmp_path):
    p = _six_flights()
    m = fit_template(p)
    assert m.template == "MEASURED" and len(m.flights) == 6
    for fm, f in zip(m.flights, p.flights):
        assert fm.risers == f.risers and fm.riser_height == pytest.approx(0.15)
        assert fm.going == pytest.approx(0.30) and fm.start == pytest.approx(f.start)
    assert m.storey_elevations == pytest.approx((0.0, 2.7))
    from scan2ifc.ifc import write_ifc
    from scan2ifc.ifc.read import read_ifc_stairs

    out = tmp_path / "well.ifc"
    write_ifc([m], out)
    back = read_ifc_stairs(out)
    assert sum(f.risers for f in back[0].parameters.flights) == 18


def test_without_fallback_the_mismatch_is_an_error():
    with pytest.raises(ParameterError, match="no design has 6 flights"):
        fit_template(_six_flights(), fallback=False)
