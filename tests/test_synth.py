"""The synthetic scenes' truth is right, and the virtual scanner scans like one.

The truth is checked against the mesh by casting rays into it (an independent
route from the numbers the generator wrote down), and the scanner against
hand-built meshes whose answer is known.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from scan2ifc.constants import Label
from scan2ifc.synth import build_scene, read_truth, scan_mesh, schema_path, simulate, stairs_from_truth, write_truth
from scan2ifc.synth._mesh import MeshBuilder
from scan2ifc.types import StairParameters

TYPES = ["straight", "two_straight", "quarter_turn", "half_turn", "two_quarter_turn", "three_quarter_turn"]
IFC = {
    "straight": "STRAIGHT_RUN_STAIR", "two_straight": "TWO_STRAIGHT_RUN_STAIR",
    "quarter_turn": "QUARTER_TURN_STAIR", "half_turn": "HALF_TURN_STAIR",
    "two_quarter_turn": "TWO_QUARTER_TURN_STAIR", "three_quarter_turn": "THREE_QUARTER_TURN_STAIR",
}
FLIGHTS = {"straight": 1, "two_straight": 2, "quarter_turn": 2, "half_turn": 2, "two_quarter_turn": 3,
           "three_quarter_turn": 4}


def _caster(scene):
    import open3d as o3d

    rs = o3d.t.geometry.RaycastingScene()
    rs.add_triangles(o3d.core.Tensor(scene.local_vertices), o3d.core.Tensor(scene.triangles.astype(np.uint32)))
    return rs


def _down(rs, scene, plan_xy, z_from):
    """Cast rays straight down from world points; return (hit z world, triangle id)."""
    import open3d as o3d

    n = len(plan_xy)
    rays = np.zeros((n, 6), np.float32)
    rays[:, 0] = plan_xy[:, 0] - scene.origin[0]
    rays[:, 1] = plan_xy[:, 1] - scene.origin[1]
    rays[:, 2] = z_from - scene.origin[2]
    rays[:, 5] = -1.0
    ans = rs.cast_rays(o3d.core.Tensor(rays))
    t = ans["t_hit"].numpy().astype(np.float64)
    return z_from - t, ans["primitive_ids"].numpy().astype(np.int64)


def _frame(f):
    d = np.asarray(f.direction)
    return np.asarray(f.start, float), d, np.array([-d[1], d[0]])


@pytest.mark.parametrize("kind", TYPES)
@pytest.mark.parametrize("turn", ["left", "right"])
def test_tread_tops_sit_at_the_stated_riser_heights(kind, turn):
    scene = build_scene(kind, turn, seed=2 * TYPES.index(kind) + (turn == "left"), step_irregularity=0.004)
    (stair,) = scene.stairs
    assert stair.stair_type == IFC[kind]
    assert len(stair.flights) == FLIGHTS[kind]
    assert stair.turn == (turn if FLIGHTS[kind] > 1 and kind != "two_straight" else "none")
    rs = _caster(scene)
    rng = np.random.default_rng(0)
    for f in stair.flights:
        s, d, n = _frame(f)
        a = np.concatenate([[0.0], np.cumsum(f.goings)])
        z = s[2] + np.cumsum(f.riser_heights)
        # the middle of every tread, at random points across its width
        pts, want = [], []
        for i in range(f.treads):
            for c in rng.uniform(-0.35, 0.35, 4) * f.width.value:
                pts.append(s[:2] + d * (a[i] + 0.5 * f.goings[i]) + n * c)
                want.append(z[i])
        pts = np.array(pts)
        hit_z, tri = _down(rs, scene, pts, np.array(want) + 0.05)
        np.testing.assert_allclose(hit_z, want, atol=2e-5)
        assert np.all(scene.triangle_label[tri] == Label.STAIR)
        # the walking surface before the first riser and after the top riser
        before = s[:2] - d * 0.05
        after = np.asarray(f.end[:2]) + d * 0.05
        hz, _ = _down(rs, scene, np.array([before, after]), np.array([s[2], f.end[2]]) + 0.05)
        np.testing.assert_allclose(hz, [s[2], f.end[2]], atol=2e-5)
        # and the top riser is really there: just in front of it the walking level is one riser lower
        hz, _ = _down(rs, scene, np.array([np.asarray(f.end[:2]) - d * 0.05]), np.array([f.end[2] + 0.05]))
        np.testing.assert_allclose(hz, [f.end[2] - f.riser_heights[-1]], atol=2e-5)


@pytest.mark.parametrize("kind", TYPES)
def test_stated_width_is_the_flights_real_width(kind):
    scene = build_scene(kind, "left", seed=3, nosing=0.03)
    (stair,) = scene.stairs
    up = _normals(scene)[:, 2] > 0.999
    for f in stair.flights:
        s, d, n = _frame(f)
        cent = scene.vertices[scene.triangles].mean(axis=1)
        along = (cent[:, :2] - s[:2]) @ d
        tread = (up & (scene.triangle_label == Label.STAIR) & (along > 0.01) & (along < f.run - 0.01)
                 & (np.abs((cent[:, :2] - s[:2]) @ n) < f.width.value))
        assert tread.any()
        v = scene.vertices[scene.triangles[tread]].reshape(-1, 3)
        across = (v[:, :2] - s[:2]) @ n
        assert across.min() == pytest.approx(-f.width.value / 2, abs=1e-6)
        assert across.max() == pytest.approx(f.width.value / 2, abs=1e-6)


def _normals(scene):
    v = scene.vertices[scene.triangles]
    nrm = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    return nrm / np.linalg.norm(nrm, axis=1, keepdims=True)


@pytest.mark.parametrize("kind", TYPES)
def test_truth_follows_the_flight_convention(kind):
    scene = build_scene(kind, "right", seed=5)
    (stair,) = scene.stairs
    assert stair.bottom_elevation.value == pytest.approx(scene.info["storey_elevations"][0])
    assert stair.top_elevation.value == pytest.approx(scene.info["storey_elevations"][1])
    assert stair.flights[0].start[2] == pytest.approx(stair.bottom_elevation.value)
    assert stair.flights[-1].end[2] == pytest.approx(stair.top_elevation.value)
    total = sum(sum(f.riser_heights) for f in stair.flights)
    assert total == pytest.approx(stair.total_rise, abs=1e-9)
    for _k, f in enumerate(stair.flights):
        assert 3 <= f.risers <= 18
        assert f.treads == f.risers - 1 == len(f.goings)
        assert len(f.riser_heights) == f.risers
        assert 0.14 - 1e-9 <= f.riser_height.value <= 0.20 + 1e-9
        assert 0.22 - 1e-9 <= f.going.value <= 0.34 + 1e-9
        assert 0.8 <= f.width.value <= 2.0
        assert f.riser_height.uncertainty == 0.0
        d = np.asarray(f.direction)
        assert np.linalg.norm(d) == pytest.approx(1.0)
        se = np.asarray(f.end) - np.asarray(f.start)
        assert np.linalg.norm(se[:2]) == pytest.approx(sum(f.goings))
        assert se[2] == pytest.approx(sum(f.riser_heights))
        np.testing.assert_allclose(se[:2] / np.linalg.norm(se[:2]), d, atol=1e-9)
    for _j, l in enumerate(stair.landings):
        below, above = stair.flights[l.flight_below], stair.flights[l.flight_above]
        assert l.elevation.value == pytest.approx(below.end[2]) == pytest.approx(above.start[2])
        poly = np.asarray(l.outline)
        area = 0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
        assert area > 0  # counter-clockwise
        depth = min(np.ptp(poly @ np.asarray(below.direction)), np.ptp(poly @ _frame(below)[2]))
        assert depth >= below.width.value - 1e-9  # landing depth >= width
    # turn direction: walking up, left = counter-clockwise
    for f0, f1 in zip(stair.flights, stair.flights[1:]):
        cross = f0.direction[0] * f1.direction[1] - f0.direction[1] * f1.direction[0]
        dot = np.dot(f0.direction, f1.direction)
        if kind == "two_straight":
            assert dot == pytest.approx(1.0)
        elif kind == "half_turn":
            assert dot == pytest.approx(-1.0)
            # the second flight lies to the right of the first, walking up
            side = (np.asarray(f1.start[:2]) - np.asarray(f0.start[:2])) @ _frame(f0)[2]
            assert side < 0
        else:
            assert cross == pytest.approx(-1.0)


@pytest.mark.parametrize("kind", ["straight", "quarter_turn", "half_turn"])
def test_handrail_at_the_stated_height_above_the_nosing_line(kind):
    scene = build_scene(kind, "left", seed=8, open_risers=False)
    (stair,) = scene.stairs
    rs = _caster(scene)
    side = 1.0 if stair.turn == "left" else -1.0  # the railing is on the inner (turn) side; straight: right
    hr = stair.handrail_height.value
    assert 0.9 <= hr <= 1.1
    for f in stair.flights:
        s, d, n = _frame(f)
        # nosing of tread i + 1 at (sum(goings[:i]), start.z + sum(riser_heights[:i + 1]))
        pitch = (f.end[2] - s[2] - f.riser_heights[0] - f.riser_heights[-1]) / sum(f.goings[:-1])
        along = 0.5 * sum(f.goings[:-1])
        nosing_z = s[2] + f.riser_heights[0] + along * pitch  # the line through the nosings
        p = s[:2] + d * along + n * side * (f.width.value / 2 - 0.05)
        hz, tri = _down(rs, scene, p[None], np.array([nosing_z + hr + 0.3]))
        assert scene.triangle_label[tri[0]] == Label.RAILING
        top = hz[0] - nosing_z
        assert hr < top < hr + 0.045  # the rail's top face, half its 45 mm section above its axis


def test_two_quarter_turn_runs_like_tum_f0():
    scene = build_scene("two_quarter_turn", "right", seed=2, rotation=0.0, offset=(0, 0, 0))
    dirs = [tuple(np.round(f.direction, 9)) for f in scene.stairs[0].flights]
    assert dirs == [(1.0, 0.0), (0.0, -1.0), (-1.0, 0.0)]  # +x, -y, -x as in the thesis


def test_offsets_and_rotations_are_honoured_in_the_truth():
    off = (4.5e5, 2.3e5, 31.0)
    rot = 0.7
    scan = simulate("quarter_turn", "left", seed=9, n_points=30_000, offset=off, rotation=rot,
                    scan_kw=dict(mixed_pixels=0.0, outliers=0.0, registration_error=0.0), noise=0.0)
    (stair,) = scan.stairs
    f0 = stair.flights[0]
    np.testing.assert_allclose(f0.direction, (math.cos(rot), math.sin(rot)), atol=1e-12)
    np.testing.assert_allclose(f0.start, off, atol=1e-9)  # the first flight starts at the building origin
    assert stair.bottom_elevation.value == pytest.approx(off[2])
    assert scan.truth["scene"]["offset"] == list(off)
    assert scan.truth["scene"]["rotation"] == rot
    # points of the stair lie within its elevations, far from the origin, and on their triangles at 5e5 m
    xyz = scan.cloud.xyz
    st = scan.cloud.attributes["label"] == Label.STAIR
    assert st.sum() > 100
    assert xyz[st, 2].min() >= stair.bottom_elevation.value - 0.3
    assert xyz[st, 2].max() <= stair.top_elevation.value + 0.01
    dist = _plane_distance(scan.scene, xyz, scan.triangle)
    assert np.max(dist) < 1e-4  # no noise: float32 local casting keeps 0.1 mm at 4.5e5 m


def _plane_distance(scene, xyz, tri):
    v = scene.vertices[scene.triangles[tri]]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return np.abs(np.einsum("ij,ij->i", xyz - v[:, 0], n))


def test_each_points_label_is_the_label_of_the_triangle_it_hit():
    scan = simulate("half_turn", seed=4, n_points=40_000)
    tri = scan.triangle
    lab = scan.cloud.attributes["label"]
    ins = scan.cloud.attributes["instance"]
    hit = tri >= 0
    assert hit.mean() > 0.98 and (~hit).sum() > 0  # a few stray returns
    np.testing.assert_array_equal(lab[hit], scan.scene.triangle_label[tri[hit]])
    np.testing.assert_array_equal(ins[hit], scan.scene.triangle_instance[tri[hit]])
    assert np.all(lab[~hit] == Label.UNCLASSIFIED)
    # without mixed pixels and outliers every point lies on its triangle within the range noise
    clean = simulate("half_turn", seed=4, n_points=40_000, noise=0.002,
                     scan_kw=dict(mixed_pixels=0.0, outliers=0.0, registration_error=0.0))
    d = _plane_distance(clean.scene, clean.cloud.xyz, clean.triangle)
    assert np.percentile(d, 99.9) < 0.002 * 6
    assert 0.0005 < np.median(d) < 0.004  # the noise is there


def _box_mesh(boxes):
    mb = MeshBuilder()
    for lo, hi, lab in boxes:
        mb.box(lo, hi, lab)
    v, t, lab, ins, _ = mb.arrays()
    return v, t, lab, ins


def test_occluded_surfaces_get_no_points():
    floor = ((-10, -10, -0.2), (10, 10, 0.0), Label.FLOOR)
    wall = ((2.0, -3.0, 0.0), (2.2, 3.0, 3.0), Label.WALL)
    box = ((4.0, -0.5, 0.0), (5.0, 0.5, 1.0), Label.FURNITURE)  # hidden behind the wall
    station = [[0.0, 0.0, 1.5]]
    kw = dict(n_points=None, angular_step=math.radians(0.5), seed=1)
    v, t, lab, ins = _box_mesh([floor, box])
    seen = scan_mesh(v, t, lab, ins, station, **kw)
    assert np.count_nonzero(seen.attributes["label"] == Label.FURNITURE) > 100  # visible without the wall
    v, t, lab, ins = _box_mesh([floor, wall, box])
    hidden = scan_mesh(v, t, lab, ins, station, **kw)
    assert np.count_nonzero(hidden.attributes["label"] == Label.FURNITURE) == 0
    assert np.count_nonzero(hidden.attributes["label"] == Label.WALL) > 100
    # the floor behind the wall is in its shadow: no clean floor points there
    fl = (hidden.attributes["label"] == Label.FLOOR) & (hidden.attributes["triangle"] >= 0)
    behind = fl & (hidden.xyz[:, 0] > 2.3) & (np.abs(hidden.xyz[:, 1]) < 2.0)
    assert np.count_nonzero(behind) == 0


def test_scan_mesh_scans_any_mesh_with_stations_around_it():
    from scan2ifc.synth import stations_around

    # a bare stair of 5 boxes, as it might come out of an IFC model, far from the origin
    base = np.array([3.2e5, 5.1e6, 412.0])
    boxes = [(base + (0.28 * i, 0, 0), base + (0.28 * i + 0.28, 1.1, 0.17 * (i + 1)), Label.STAIR) for i in range(5)]
    v, t, lab, ins = _box_mesh(boxes)
    ins[:] = 3
    st = stations_around(v, count=3)
    assert st.shape == (6, 3)
    assert np.all(st[:3, 2] == pytest.approx(base[2] + 1.5))
    cloud = scan_mesh(v, t, lab, ins, st, n_points=5_000, seed=2, outliers=0.0, mixed_pixels=0.0, noise=0.001)
    assert 4_000 < len(cloud) <= 5_000
    assert np.all(cloud.attributes["label"] == Label.STAIR) and np.all(cloud.attributes["instance"] == 3)
    lo, hi = v.min(axis=0), v.max(axis=0)
    assert np.all(cloud.xyz > lo - 0.02) and np.all(cloud.xyz < hi + 0.02)


def test_density_falls_with_range_and_the_tripod_hole():
    floor = ((-30, -30, -0.2), (30, 30, 0.0), Label.FLOOR)
    v, t, lab, ins = _box_mesh([floor])
    cloud = scan_mesh(v, t, lab, ins, [[0, 0, 1.5]], n_points=None, angular_step=math.radians(0.3), seed=0,
                      mixed_pixels=0.0, outliers=0.0)
    r = np.linalg.norm(cloud.xyz[:, :2], axis=1)
    assert r.min() > 1.5 / math.tan(math.radians(60)) - 0.05  # nothing under the tripod
    near = np.count_nonzero((r > 2) & (r < 3)) / (math.pi * (9 - 4))
    far = np.count_nonzero((r > 8) & (r < 9)) / (math.pi * (81 - 64))
    assert near > 5 * far


def test_same_seed_gives_the_same_cloud():
    a = simulate("two_quarter_turn", seed=12, n_points=20_000)
    b = simulate("two_quarter_turn", seed=12, n_points=20_000)
    c = simulate("two_quarter_turn", seed=13, n_points=20_000)
    np.testing.assert_array_equal(a.cloud.xyz, b.cloud.xyz)
    for k in a.cloud.attributes:
        np.testing.assert_array_equal(a.cloud.attributes[k], b.cloud.attributes[k])
    assert a.truth == b.truth
    assert len(c.cloud) != len(a.cloud) or not np.array_equal(a.cloud.xyz, c.cloud.xyz)


def test_point_count_close_to_the_target_and_attributes():
    scan = simulate("straight", seed=1, n_points=25_000)
    assert 0.95 * 25_000 <= len(scan.cloud) <= 25_000
    a = scan.cloud.attributes
    assert a["label"].dtype == np.uint8 and a["instance"].dtype == np.int32
    assert a["rgb"].dtype == np.uint8 and a["rgb"].shape == (len(scan.cloud), 3)
    assert a["intensity"].dtype == np.float32 and 0 <= a["intensity"].min() and a["intensity"].max() <= 1
    assert set(np.unique(a["instance"])) == {0, 1}
    stair = np.isin(a["label"], [Label.STAIR, Label.RAILING])
    assert np.all(a["instance"][stair] == 1)
    assert scan.truth["stairs"][0]["point_count"] == int(stair.sum())


def test_two_stairs_and_none():
    two = simulate("half_turn", seed=3, n_points=30_000, two_stairs=True)
    assert len(two.truth["stairs"]) == 2
    assert set(np.unique(two.cloud.attributes["instance"])) == {0, 1, 2}
    e = [s.bottom_elevation.value for s in two.stairs]
    assert e[0] == pytest.approx(e[1])  # one building, one storey height
    none = simulate("none", seed=3, n_points=20_000)
    assert none.truth["stairs"] == []
    assert not np.isin(none.cloud.attributes["label"], [Label.STAIR, Label.RAILING]).any()
    assert np.isin(none.cloud.attributes["label"], [Label.FURNITURE]).any()


def test_mobile_and_rgbd_modes():
    mob = simulate("half_turn", seed=2, n_points=20_000, mode="mobile")
    assert len(np.unique(mob.cloud.attributes["scan_index"])) > 20
    rgbd = simulate("straight", seed=2, n_points=20_000, mode="rgbd")
    cam = rgbd.scene.camera[0]
    r = np.linalg.norm(rgbd.cloud.xyz - cam, axis=1)
    assert r.max() < 5.3 and len(rgbd.cloud) > 5_000
    assert np.count_nonzero(rgbd.cloud.attributes["label"] == Label.STAIR) > 500


def test_rgbd_sensor_frame_is_not_levelled_and_the_pose_links_it_to_the_truth():
    world = simulate("straight", seed=5, n_points=15_000, mode="rgbd")
    raw = simulate("straight", seed=5, n_points=15_000, mode="rgbd", frame="sensor")
    pose = np.asarray(raw.truth["scene"]["sensor_pose"])
    np.testing.assert_allclose(pose, world.truth["scene"]["sensor_pose"])
    R, p = pose[:3, :3], pose[:3, 3]
    assert R[2, 2] < -0.1  # looking down at the stair
    assert abs(R[2, 0]) > 1e-3  # rolled: the camera's x axis is not horizontal
    np.testing.assert_allclose(p + raw.cloud.xyz @ R.T, world.cloud.xyz, atol=1e-6)
    assert np.all(raw.cloud.xyz[:, 2] > 0.3)  # in front of the camera (z forward)


def test_truth_file_round_trip_and_schema(tmp_path):
    jsonschema = pytest.importorskip("jsonschema")

    scan = simulate("three_quarter_turn", seed=6, n_points=10_000)
    path = write_truth(scan.truth, tmp_path / "t.json")
    back = read_truth(path)
    assert back == json.loads(json.dumps(scan.truth))
    jsonschema.validate(back, json.loads(schema_path().read_text()))
    (stair,) = stairs_from_truth(back)
    assert isinstance(stair, StairParameters)
    assert stair == scan.stairs[0]
    assert replace(stair, point_count=0) == scan.scene.stairs[0]  # exact through JSON
    # StairParameters also write
    write_truth({**scan.truth, "stairs": list(scan.stairs)}, tmp_path / "u.json")
    assert read_truth(tmp_path / "u.json") == back


def test_read_truth_errors(tmp_path):
    from scan2ifc.errors import ReadError

    with pytest.raises(ReadError, match="no such"):
        read_truth(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ReadError, match="not a JSON"):
        read_truth(tmp_path / "bad.json")
    (tmp_path / "v9.json").write_text('{"schema_version": "9.0", "stairs": []}')
    with pytest.raises(ReadError, match="version"):
        read_truth(tmp_path / "v9.json")


def test_bad_parameters_raise_parameter_errors():
    from scan2ifc.errors import ParameterError

    with pytest.raises(ParameterError, match="'stair_type' parameter"):
        build_scene("spiral")
    with pytest.raises(ParameterError, match="'mode' parameter"):
        simulate("straight", n_points=100, mode="lidar")


def test_cli_simulate(tmp_path):
    from scan2ifc.cli import main

    ply, js = tmp_path / "s.ply", tmp_path / "s.json"
    rc = main(["simulate", "--type", "quarter_turn", "--seed", "3", "-o", str(ply), "--truth", str(js),
               "--points", "2e4", "--stations", "3", "--noise", "0.002"])
    assert rc == 0 and ply.is_file() and js.is_file()
    head = ply.read_bytes()[:2000].split(b"end_header")[0].decode()
    for name in ("x", "y", "z", "red", "green", "blue", "intensity", "label", "instance"):
        assert f" {name}\n" in head
    truth = read_truth(js)
    assert truth["stairs"][0]["stair_type"] == "QUARTER_TURN_STAIR"
    assert len(truth["scene"]["stations"]) == 3
    assert main(["simulate", "--type", "bogus", "-o", str(ply)]) == 2


def test_shipped_samples_match_their_truth_schema():
    jsonschema = pytest.importorskip("jsonschema")
    from pathlib import Path

    samples = Path(__file__).resolve().parents[1] / "samples"
    truths = sorted(samples.glob("*.truth.json"))
    if not truths:
        pytest.skip("no samples/ in this checkout")
    schema = json.loads(schema_path().read_text())
    names = set()
    for t in truths:
        data = read_truth(t)
        jsonschema.validate(data, schema)
        cloud = t.with_name(t.name.replace(".truth.json", ".laz"))
        assert cloud.is_file() and cloud.stat().st_size < 10e6
        assert t.with_name(t.name.replace(".truth.json", ".png")).is_file()
        names.add(t.name.split(".")[0])
    assert {"straight", "half_turn", "two_quarter_turn", "two_stairs"} <= names


@pytest.mark.parametrize("extra", [["--mode", "rough"], ["--mode", "elevation"], ["--mode", "rgbd", "--camera", "foot"],
                                   ["--variety"]])
def test_cli_simulate_offers_every_scene_family(tmp_path, extra):
    from scan2ifc.cli import main
    from scan2ifc.io import read

    ply, js = tmp_path / "s.ply", tmp_path / "s.json"
    rc = main(["simulate", "--type", "straight", "--seed", "5", "-o", str(ply), "--truth", str(js), "--points", "2e4",
               *extra])
    assert rc == 0 and ply.is_file()
    truth = read_truth(js)
    assert truth["stairs"][0]["stair_type"] == "STRAIGHT_RUN_STAIR"
    # the same family from Python: the CLI adds nothing of its own
    mode = extra[1] if extra[0] == "--mode" else "tls"
    kw = {"camera": "foot"} if "--camera" in extra else {}
    kw.update({"variety": True} if "--variety" in extra else {})
    direct = simulate("straight", None, 5, n_points=20_000, mode=mode, **kw)
    assert len(read(ply)) == len(direct.cloud)


def test_cli_simulate_camera_needs_rgbd(tmp_path):
    from scan2ifc.cli import main

    assert main(["simulate", "--type", "straight", "--camera", "foot", "-o", str(tmp_path / "s.ply"),
                 "--points", "2e4"]) == 2
    assert not (tmp_path / "s.ply").exists()
