"""Deviation of the fitted model from the scan (issue 19): signed distances to the
model's faces, per tread, riser, landing and floor, into the IFC, the JSON and a cloud."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers.models import half_turn_model  # noqa: F401

from scan2ifc.deviation import (
    KIND_CODES,
    deviation_cloud,
    model_deviation,
    signed_distance,
    stair_deviations,
)
from scan2ifc.errors import ParameterError
from scan2ifc.types import FlightModel, PointCloud, StairModel

H, G, W = 0.17, 0.28, 1.0


def straight_model(risers=8, start=(10.0, 20.0, 3.0), direction=(0.6, 0.8)):
    f = FlightModel(risers=risers, treads=risers - 1, riser_height=H, going=G, width=W, start=start, direction=direction)
    return StairModel("t", "STRAIGHT_RUN_STAIR", "none", (f,), (), (start[2], start[2] + risers * H))




def _frame(f):
    d = np.array([*f.direction, 0.0]) / math.hypot(*f.direction)
    return np.asarray(f.start, float), d, np.array([-d[1], d[0], 0.0])


def sample_model(model, per_face=400, noise=0.0005, seed=0, shift=None):
    """Points on every tread, riser and landing top of ``model`` (5 cm in from the edges);
    ``shift = (flight, tread, dz)`` moves one tread's points up by dz. Returns xyz and the
    (kind, flight, number) of each point."""
    rng = np.random.default_rng(seed)
    pts, keys = [], []
    for k, f in enumerate(model.flights, 1):
        s, d, n = _frame(f)
        for i in range(1, f.risers + 1):
            u = np.full(per_face, (i - 1) * G)
            v = rng.uniform((i - 1) * H + 0.02, i * H - 0.02, per_face)
            w = rng.uniform(-W / 2 + 0.05, W / 2 - 0.05, per_face)
            pts.append(s + u[:, None] * d + w[:, None] * n + v[:, None] * [0, 0, 1])
            keys += [("riser", k, i)] * per_face
        for i in range(1, f.treads + 1):
            u = rng.uniform((i - 1) * G + 0.03, i * G - 0.03, per_face)
            w = rng.uniform(-W / 2 + 0.05, W / 2 - 0.05, per_face)
            z = i * H + (shift[2] if shift and shift[:2] == (k, i) else 0.0)
            pts.append(s + u[:, None] * d + w[:, None] * n + np.c_[np.zeros(per_face), np.zeros(per_face), np.full(per_face, z)])
            keys += [("tread", k, i)] * per_face
    for j, lm in enumerate(model.landings, 1):
        o = np.asarray(lm.outline)
        lo, hi = o.min(axis=0) + 0.05, o.max(axis=0) - 0.05
        q = np.c_[rng.uniform(lo[0], hi[0], per_face), rng.uniform(lo[1], hi[1], per_face), np.full(per_face, lm.elevation)]
        pts.append(q)
        keys += [("landing", 0, j)] * per_face
    xyz = np.vstack(pts)
    return xyz + rng.normal(0.0, noise, xyz.shape), keys


def _element(dev, kind, flight, number):
    (e,) = [e for e in dev.elements if (e.kind, e.flight, e.number) == (kind, flight, number)]
    return e


def test_a_tread_moved_up_2_cm_is_found_as_2_cm_and_its_neighbours_as_0():
    model = straight_model()
    xyz, keys = sample_model(model, shift=(1, 4, 0.02))
    dev = model_deviation(xyz, model)
    moved = _element(dev, "tread", 1, 4)
    assert moved.count >= 390
    assert abs(moved.mean - 0.02) < 0.001 and abs(moved.rms - 0.02) < 0.001 and moved.largest > 0.018
    for i in (3, 5):
        assert _element(dev, "tread", 1, i).rms < 0.001
    for i in range(1, 9):
        if i != 5:  # riser 5 stands under tread 4: its top 2 cm of points are not there
            assert _element(dev, "riser", 1, i).rms < 0.001
    assert dev.far == 0
    # every point was measured to the face it was sampled on (the moved tread's stay on it)
    names = [(e.kind, e.flight, e.number) for e in dev.elements]
    got = [names[i] for i in dev.element]
    assert np.mean([a == b for a, b in zip(got, keys)]) > 0.99


def test_sign_outside_positive_and_the_faces():
    model = straight_model(start=(0.0, 0.0, 0.0), direction=(1.0, 0.0))
    q = np.array([
        [0.15, 0.0, H + 0.01],    # 1 cm above tread 1
        [0.15, 0.0, H - 0.01],    # 1 cm inside, under tread 1
        [G - 0.012, 0.0, 1.5 * H],  # 1.2 cm in front of riser 2
        [-0.1, 0.0, 0.003],       # on the floor in front of the first riser
        [7 * G + 0.1, 0.0, 8 * H - 0.002],  # on the floor above, 2 mm low
        [7 * G - 0.02, 0.0, 7.5 * H],  # 2 cm in front of the top riser (the floor's edge)
        [0.15, W / 2 + 0.01, H - 0.05],  # 1 cm outside the flight's side
    ])
    d, face, keys = signed_distance(q, model)
    np.testing.assert_allclose(d, [0.01, -0.01, 0.012, 0.003, -0.002, 0.02, 0.01], atol=1e-9)
    assert [keys[i] for i in face] == [("tread", 1, 1), ("tread", 1, 1), ("riser", 1, 2), ("floor", 0, 1),
                                       ("floor", 0, 2), ("riser", 1, 8), ("side", 1, 0)]


def test_half_turn_landing_and_top_riser_of_the_flight_below():
    model = half_turn_model()
    xyz, keys = sample_model(model, seed=1)
    dev = model_deviation(xyz, model)
    assert dev.rms < 0.001 and dev.far == 0
    landing = _element(dev, "landing", 0, 1)
    assert landing.count == 400 and landing.rms < 0.001
    # the landing's front edge is the top riser of the flight below
    assert _element(dev, "riser", 1, 6).count == 400
    props = dev.ifc_properties(2, 1)
    assert props["landings"][0]["PointCount"] == 400
    assert props["flights"][0]["Tread3.PointCount"] == 400 and props["flights"][1]["PointCount"] == 11 * 400
    assert props["stair"]["PointCount"] == dev.count == len(xyz)


def test_far_points_are_left_out_and_parameters_checked():
    model = straight_model()
    xyz, _ = sample_model(model, per_face=50)
    wall = np.asarray(model.flights[0].start) + [0.0, 0.0, 5.0]
    dev = model_deviation(np.vstack([xyz, wall[None]]), model, max_distance=0.05)
    assert dev.far == 1 and dev.element[-1] == -1 and dev.count == len(xyz)
    with pytest.raises(ParameterError):
        model_deviation(xyz, model, max_distance=0.0)


def test_stair_points_of_labelled_scan_and_fallback_to_the_box():
    model = straight_model()
    xyz, _ = sample_model(model, per_face=50)
    far = xyz + [0.0, 0.0, 30.0]  # another storey: outside the box
    allp = np.vstack([xyz, far])
    labels = np.r_[np.full(len(xyz), 55), np.full(len(far), 55)].astype(np.uint8)
    (dev,) = stair_deviations(allp, labels, [model])
    assert len(dev.index) == len(xyz) and dev.index.max() < len(xyz)
    (dev,) = stair_deviations(allp, np.full(len(allp), 11, np.uint8), [model])  # no stair label: the box
    assert len(dev.index) == len(xyz)


@pytest.mark.parametrize("ext", ["ply", "laz"])
def test_deviation_cloud_round_trip(tmp_path, ext):
    from scan2ifc.io import read, write

    model = straight_model()
    xyz, _ = sample_model(model, per_face=30, shift=(1, 2, 0.02))
    cloud = PointCloud(xyz)
    (dev,) = stair_deviations(xyz, None, [model])
    out = deviation_cloud(cloud, [dev])
    path = tmp_path / f"dev.{ext}"
    write(out, path)
    back = read(path)
    np.testing.assert_allclose(back.attributes["deviation"], dev.distance, atol=1e-6)
    assert set(np.unique(back.attributes["part"]).tolist()) <= set(KIND_CODES.values())
    np.testing.assert_allclose(back.xyz, xyz[dev.index], atol=2e-4)


def test_ifc_carries_the_deviation_of_each_element(tmp_path):
    import ifcopenshell
    import ifcopenshell.util.element as ue

    from scan2ifc.ifc import write_ifc

    model = half_turn_model()
    xyz, _ = sample_model(model, shift=(2, 3, 0.02))
    dev = model_deviation(xyz, model)
    path = tmp_path / "stair.ifc"
    write_ifc([model], path, guid_seed="x", deviations=[dev.ifc_properties(2, 1)])
    f = ifcopenshell.open(str(path))
    (stair,) = f.by_type("IfcStair")
    ps = ue.get_psets(stair)["Scan2Ifc_Deviation"]
    assert ps["PointCount"] == dev.count and ps["RMS"] == pytest.approx(dev.rms)
    flights = sorted(f.by_type("IfcStairFlight"), key=lambda e: e.Name)
    second = ue.get_psets(flights[1])["Scan2Ifc_Deviation"]
    assert second["Tread3.RMS"] == pytest.approx(0.02, abs=0.001)
    assert ue.get_psets(flights[0])["Scan2Ifc_Deviation"]["RMS"] < 0.001
    (slab,) = f.by_type("IfcSlab")
    assert ue.get_psets(slab)["Scan2Ifc_Deviation"]["PointCount"] == 400
    import ifcopenshell.validate

    lg = ifcopenshell.validate.json_logger()
    ifcopenshell.validate.validate(str(path), lg)
    assert [s for s in lg.statements if s.get("level", "ERROR") in ("ERROR", "error")] == []
    # without deviations, no such set
    write_ifc([model], tmp_path / "plain.ifc", guid_seed="x")
    assert "Scan2Ifc_Deviation" not in (tmp_path / "plain.ifc").read_text()


def _simulated_straight(seed=3):
    from scan2ifc.synth import simulate

    # a clean scan: range noise only (no mixed pixels, stray returns or registration error), no nosings
    return simulate(stair_type="straight", seed=seed, n_points=200_000, nosing=0.0,
                    scan_kw=dict(mixed_pixels=0.0, outliers=0.0, registration_error=0.0))


def _fit(cloud, labels):
    from scan2ifc.design.fit import fit_template
    from scan2ifc.stairs import extract_stairs

    (stair,) = extract_stairs(cloud, labels)
    return fit_template(stair, None)


def test_clean_simulated_scan_deviates_by_its_noise_and_a_moved_tread_is_found():
    sim = _simulated_straight()
    cloud, labels = sim.cloud, sim.cloud.labels
    model = _fit(cloud, labels)
    (dev,) = stair_deviations(cloud.xyz, labels, [model])
    assert dev.count > 3000 and dev.rms <= 0.005

    # move tread 5 of the truth up by 2 cm in the scan, then extract and fit again
    truth = sim.stairs[0].flights[0]
    s, d, n = _frame(truth)
    p = cloud.xyz - s
    u, w, z = p @ d, p @ n, p[:, 2]
    k = 5
    # the tread's walking surface: from its front edge (range noise spreads it a few millimetres
    # past the riser line below) to the riser above
    on = (labels == 55) & (u > (k - 1) * truth.goings[0] - 0.01) & (u < k * truth.goings[0]) \
        & (np.abs(w) < truth.width.value / 2) & (np.abs(z - sum(truth.riser_heights[:k])) < 0.012)
    assert on.sum() > 100
    xyz = cloud.xyz.copy()
    xyz[on, 2] += 0.02
    moved = cloud.with_xyz(xyz)
    model2 = _fit(moved, labels)
    (dev2,) = stair_deviations(moved.xyz, labels, [model2])
    tread = _element(dev2, "tread", 1, k)
    assert abs(tread.mean - 0.02) <= 0.001, tread
    for i in (k - 1, k + 1):
        assert abs(_element(dev2, "tread", 1, i).mean) < 0.002


def test_cli_writes_the_deviation_cloud_json_and_ifc_properties(tmp_path, capsys):
    import json

    import ifcopenshell
    import ifcopenshell.util.element as ue

    from scan2ifc.cli import main
    from scan2ifc.io import read, write

    scan = tmp_path / "scan.ply"
    write(_simulated_straight(seed=4).cloud, scan)
    out, js, dev = tmp_path / "stair.ifc", tmp_path / "stair.json", tmp_path / "dev.laz"
    rc = main([str(scan), "-o", str(out), "--json", str(js), "--deviation", str(dev), "--quiet"])
    assert rc == 0, capsys.readouterr().err
    doc = json.loads(js.read_text())
    (d,) = doc["deviations"]
    assert d["count"] > 1000 and d["rms"] <= 0.005 and d["far"] < 0.02 * d["count"]
    assert {e["kind"] for e in d["elements"]} >= {"tread", "riser"}
    cloud = read(dev)
    assert len(cloud) == d["count"] + d["far"] + sum(e["count"] for e in d["elements"] if e["kind"] == "side")
    dv = cloud.attributes["deviation"]
    near = cloud.attributes["part"] != 0
    walking = near & (cloud.attributes["part"] != KIND_CODES["side"])
    assert float(np.sqrt(np.mean(dv[walking] ** 2))) == pytest.approx(d["rms"], rel=1e-4)
    model = ifcopenshell.open(str(out))
    (stair,) = model.by_type("IfcStair")
    assert ue.get_psets(stair)["Scan2Ifc_Deviation"]["RMS"] == pytest.approx(d["rms"])
