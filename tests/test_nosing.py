"""The nosing (issue 19): measured per flight, taken into the fitted design, drawn in the IFC
and in the deviation's model, and compared with the measurement."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from scan2ifc.deviation import stair_deviations
from scan2ifc.types import Flight, Measured, StairParameters

NOSING = 0.03


def _straight(flight_nosing=None, risers=12, riser=0.175, going=0.27, width=1.1):
    """A measured straight flight (exact values) with ``flight_nosing`` as its measured nosing."""
    start = (5.0, 7.0, 2.0)
    run = (risers - 1) * going
    f = Flight(risers=risers, treads=risers - 1, riser_heights=(riser,) * risers, goings=(going,) * (risers - 1),
               riser_height=Measured(riser, 0.001, risers), going=Measured(going, 0.001, risers - 1),
               width=Measured(width, 0.005, risers), direction=(1.0, 0.0), start=start,
               end=(start[0] + run, start[1], start[2] + risers * riser), nosing=flight_nosing)
    return StairParameters(flights=(f,), bottom_elevation=Measured(start[2], 0.001),
                           top_elevation=Measured(start[2] + risers * riser, 0.001), stair_type="STRAIGHT_RUN_STAIR")


def test_the_design_takes_the_measured_nosing_and_a_fixed_one_wins():
    from scan2ifc.design.fit import fit_template

    m = fit_template(_straight(Measured(NOSING, 0.001, 8)))
    assert m.template == "STRAIGHT_RUN_STAIR" and m.flights[0].nosing == pytest.approx(NOSING)
    assert m.residuals["nosing_max"] == pytest.approx(0.0, abs=1e-12) and m.warnings == ()
    fixed = fit_template(_straight(Measured(NOSING, 0.001, 8)), fixed={"nosing": 0.01})
    assert fixed.flights[0].nosing == pytest.approx(0.01) and "nosing measured 30.0 mm" in fixed.warnings[0]
    # not measured: the template's default (no nosing)
    assert fit_template(_straight()).flights[0].nosing == 0.0


def test_a_nosing_beyond_the_designs_bound_is_written_on_the_bound_with_a_warning():
    from scan2ifc.design.fit import fit_template

    # the shipped designs allow 0 to 6 cm; the nosing is not fitted, so no design is rejected for it
    m = fit_template(_straight(Measured(0.09, 0.001, 8)))
    assert m.template == "STRAIGHT_RUN_STAIR" and m.flights[0].nosing == pytest.approx(0.06)
    assert m.residuals["nosing_max"] == pytest.approx(0.03)
    assert m.warnings == ("nosing measured 90.0 mm, the design's 60.0 mm written",)


def test_flights_nosings_pool_by_their_risers():
    from scan2ifc.design.fit import measured_nosing

    p = _straight(Measured(0.02, 0.001, 3))
    f2 = dataclasses.replace(p.flights[0], nosing=Measured(0.04, 0.001, 9))
    f3 = dataclasses.replace(p.flights[0], nosing=None)
    assert measured_nosing(dataclasses.replace(p, flights=(p.flights[0], f2, f3))) == pytest.approx(0.035)
    assert measured_nosing(dataclasses.replace(p, flights=(f3,))) is None


def _clean_scan(nosing, seed=3):
    from scan2ifc.synth import simulate

    # range noise only (no mixed pixels, stray returns or registration error)
    return simulate(stair_type="straight", seed=seed, n_points=200_000, nosing=nosing,
                    scan_kw=dict(mixed_pixels=0.0, outliers=0.0, registration_error=0.0))


def test_a_generated_stair_with_a_nosing_is_fitted_with_it_and_deviates_by_the_noise(tmp_path):
    import ifcopenshell
    import ifcopenshell.util.element as ue
    import ifcopenshell.validate

    from scan2ifc.design.fit import fit_template
    from scan2ifc.ifc import write_ifc
    from scan2ifc.stairs import extract_stairs

    sim = _clean_scan(NOSING)
    cloud, labels = sim.cloud, sim.cloud.labels
    (stair,) = extract_stairs(cloud, labels)
    measured = stair.flights[0].nosing
    assert measured is not None and measured.support >= 5
    # the tread's front edge is its most forward points: range noise moves it out by a few millimetres
    assert measured.value == pytest.approx(NOSING, abs=0.006)
    model = fit_template(stair)
    assert model.template == "STRAIGHT_RUN_STAIR"
    assert model.flights[0].nosing == pytest.approx(measured.value)
    (dev,) = stair_deviations(cloud.xyz, labels, [model])
    flat = dataclasses.replace(model, flights=(dataclasses.replace(model.flights[0], nosing=0.0),))
    (dev0,) = stair_deviations(cloud.xyz, labels, [flat])
    # the scan's 3 mm range noise (2-3 mm across a surface): the nosings are where the scan has them
    assert dev.count > 3000 and dev.rms <= 0.004 and dev.robust_rms <= 0.004
    assert dev0.rms > 1.5 * dev.rms
    risers = [e for e in dev.of("riser") if e.count > 50]
    assert risers and max(abs(e.mean) for e in risers) < 0.003

    path = tmp_path / "nosing.ifc"
    write_ifc([model], path, guid_seed="n")
    f = ifcopenshell.open(str(path))
    (flight,) = f.by_type("IfcStairFlight")
    assert ue.get_psets(flight)["Pset_StairFlightCommon"]["NosingLength"] == pytest.approx(measured.value, abs=1e-6)
    lg = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(str(path), lg)
    assert [s for s in lg.statements if s.get("level", "ERROR") in ("ERROR", "error")] == []


def test_the_robust_rms_is_the_spread_of_the_bulk_and_the_rms_counts_every_point():
    from scan2ifc.deviation import model_deviation
    from scan2ifc.types import FlightModel, StairModel

    f = FlightModel(risers=4, treads=3, riser_height=0.17, going=0.28, width=1.0, start=(0.0, 0.0, 0.0),
                    direction=(1.0, 0.0))
    m = StairModel("t", "STRAIGHT_RUN_STAIR", "none", (f,), (), (0.0, 0.68))
    rng = np.random.default_rng(1)
    n = 4000
    xyz = np.c_[rng.uniform(0.33, 0.5, n), rng.uniform(-0.4, 0.4, n), 0.34 + rng.normal(0, 0.002, n)]
    # one point in twenty floats 2-4 cm above the tread (mixed pixels)
    xyz[: n // 20, 2] += rng.uniform(0.02, 0.04, n // 20)
    dev = model_deviation(xyz, m)
    assert dev.robust_rms == pytest.approx(0.002, rel=0.15)
    assert dev.rms > 0.006 and dev.to_dict()["robust_rms"] == dev.robust_rms
    assert dev.ifc_properties(1, 0)["stair"]["RobustRMS"] == dev.robust_rms
