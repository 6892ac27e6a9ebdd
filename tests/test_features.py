"""Geometric features: values on shapes with known answers, invariances, voxels, parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scan2ifc.errors import ParameterError
from scan2ifc.features import (
    ALL_FEATURES,
    DEFAULT_FEATURES,
    compute_features,
    compute_voxel_features,
    feature_names,
    voxelize,
)
from scan2ifc.types import PointCloud

RNG = np.random.default_rng(42)


def _plane(n=20000, size=1.0, z=0.0, noise=0.0, rng=RNG):
    xy = rng.random((n, 2)) * size
    return np.c_[xy, np.full(n, z) + rng.normal(scale=noise, size=n) if noise else np.full(n, z)]


def _interior(table, xyz, lo, hi):
    """Rows of points whose neighbourhoods lie wholly inside the shape (no border effects)."""
    m = np.all((xyz[:, :2] > lo) & (xyz[:, :2] < hi), axis=1)
    return {n: table.column(n)[m] for n in table.names}


def test_plane_features_match_theory():
    xyz = _plane()
    t = compute_features(PointCloud(xyz), radii=(0.1,), voxels_per_radius=None, features=ALL_FEATURES)
    f = _interior(t, xyz, 0.15, 0.85)
    s = "_r100mm"
    # a uniform disc: lambda1 = lambda2, lambda3 = 0
    assert np.median(f["planarity" + s]) > 0.9
    assert np.median(f["linearity" + s]) < 0.1
    assert np.max(f["sphericity" + s]) < 1e-4
    assert np.max(f["surface_variation" + s]) < 1e-4
    assert np.max(f["omnivariance" + s]) < 1e-3
    assert np.max(f["verticality" + s]) < 1e-4
    assert np.median(f["eigenentropy" + s]) == pytest.approx(math.log(2), abs=0.01)
    assert np.all(f["anisotropy" + s] > 0.999)
    # a flat floor: nothing below or above any point
    assert np.all(f["floor_flag" + s] == 1) and np.all(f["ceiling_flag" + s] == 1)
    # density: n / area points per m^2 -> per m^3 of the sphere: n * pi r^2 / area / (4/3 pi r^3)
    expected = len(xyz) * math.pi * 0.1**2 / (4 / 3 * math.pi * 0.1**3)
    assert np.median(f["density" + s]) == pytest.approx(expected, rel=0.05)


def test_vertical_plane_is_vertical():
    xyz = _plane()[:, [0, 2, 1]]  # the x-z plane
    t = compute_features(PointCloud(xyz), radii=(0.1,), voxels_per_radius=None)
    m = (xyz[:, 0] > 0.15) & (xyz[:, 0] < 0.85) & (xyz[:, 2] > 0.15) & (xyz[:, 2] < 0.85)
    assert np.min(t.column("verticality_r100mm")[m]) > 0.999
    assert np.max(np.abs(t.column("normal_z_r100mm")[m])) < 1e-3
    # points in the middle of a wall have neighbours above and below: no flags
    assert np.all(t.column("floor_flag_r100mm")[m] == 0)


@pytest.mark.parametrize("direction, dz", [((1.0, 0.0, 0.0), 0.0), ((0.0, 0.0, 1.0), 1.0), ((0.6, 0.0, 0.8), 0.8)])
def test_line_features(direction, dz):
    s = np.linspace(0, 1, 2001)
    xyz = np.outer(s, direction) + 5.0
    t = compute_features(PointCloud(xyz), radii=(0.05,), voxels_per_radius=None)
    m = (s > 0.1) & (s < 0.9)
    assert np.min(t.column("linearity_r50mm")[m]) > 0.999
    assert np.max(t.column("planarity_r50mm")[m]) < 1e-3
    assert np.max(t.column("eigenentropy_r50mm")[m]) < 1e-3
    assert np.median(t.column("direction_z_r50mm")[m]) == pytest.approx(dz, abs=1e-4)


def test_isotropic_blob():
    xyz = RNG.random((60000, 3))
    t = compute_features(PointCloud(xyz), radii=(0.15,), voxels_per_radius=None)
    m = np.all((xyz > 0.2) & (xyz < 0.8), axis=1)
    # a uniform ball: three equal eigenvalues (up to sampling noise of ~800 points)
    assert np.median(t.column("sphericity_r150mm")[m]) > 0.8
    assert np.median(t.column("omnivariance_r150mm")[m]) == pytest.approx(1 / 3, abs=0.01)
    assert np.median(t.column("eigenentropy_r150mm")[m]) == pytest.approx(math.log(3), abs=0.01)
    assert np.median(t.column("linearity_r150mm")[m]) < 0.1


def _reference_features(xyz, i, r):
    """Independent truth: numpy covariance and eigh over a brute-force neighbourhood."""
    d = np.linalg.norm(xyz - xyz[i], axis=1)
    nb = xyz[d <= r]
    cov = np.cov(nb.T, bias=True)
    lam, vec = np.linalg.eigh(cov)
    l3, l2, l1 = lam
    e = lam[::-1] / lam.sum()
    n = vec[:, 0]
    return {
        "linearity": (l1 - l2) / l1, "planarity": (l2 - l3) / l1, "sphericity": l3 / l1,
        "omnivariance": np.prod(e) ** (1 / 3), "anisotropy": (l1 - l3) / l1,
        "eigenentropy": -np.sum(e * np.log(e)), "surface_variation": e[2],
        "verticality": 1 - abs(n[2]), "direction_z": abs(vec[2, 2]),
        "density": len(nb) / (4 / 3 * math.pi * r**3),
        # offsets from the query, the flags' tolerance is the default 0.02 m
        "centroid_dz": np.mean(nb[:, 2] - xyz[i, 2]) / r,
        "above_fraction": np.mean(nb[:, 2] - xyz[i, 2] > 0.02),
        "below_fraction": np.mean(nb[:, 2] - xyz[i, 2] < -0.02),
    }


def test_kernel_matches_numpy_eigh_on_random_neighbourhoods():
    # a bumpy surface: every neighbourhood has three distinct eigenvalues
    xy = RNG.random((6000, 2))
    z = 0.05 * np.sin(7 * xy[:, 0]) * np.cos(5 * xy[:, 1]) + RNG.normal(scale=0.01, size=len(xy))
    xyz = np.c_[xy, z] + np.array([1e5, 2e5, 30.0])  # survey-sized coordinates
    t = compute_features(PointCloud(xyz, offset=np.array([1e5, 2e5, 0.0])), radii=(0.08,), voxels_per_radius=None,
                         features=ALL_FEATURES)
    local = xyz - xyz.min(axis=0)
    for i in RNG.choice(len(xyz), 25, replace=False):
        ref = _reference_features(local, i, 0.08)
        for name, v in ref.items():
            assert t.column(name + "_r80mm")[i] == pytest.approx(v, rel=2e-3, abs=2e-4), name


def _room(rng, n=60000, w=4.0, d=3.0, h=2.5):
    """A closed box room: floor, ceiling and four walls, uniformly sampled, with labels."""
    areas = np.array([w * d, w * d, w * h, w * h, d * h, d * h])
    f = rng.choice(6, size=n, p=areas / areas.sum())
    u, v = rng.random(n), rng.random(n)
    xyz = np.zeros((n, 3))
    spec = [
        lambda u, v: np.c_[u * w, v * d, 0 * u], lambda u, v: np.c_[u * w, v * d, 0 * u + h],
        lambda u, v: np.c_[u * w, 0 * u, v * h], lambda u, v: np.c_[u * w, 0 * u + d, v * h],
        lambda u, v: np.c_[0 * u, u * d, v * h], lambda u, v: np.c_[0 * u + w, u * d, v * h],
    ]
    for k in range(6):
        m = f == k
        xyz[m] = spec[k](u[m], v[m])
    labels = np.where(f == 0, 33, np.where(f == 1, 22, 11)).astype(np.uint8)
    return xyz + rng.normal(scale=0.002, size=xyz.shape), labels


@pytest.mark.parametrize("orient", ["space", "open", "column", "cloud"])
def test_normals_point_away_from_the_barycenter_and_heights(orient):
    xyz, lab = _room(np.random.default_rng(1))
    t = compute_features(PointCloud(xyz), radii=(0.1,), orient=orient)
    nz = t.column("normal_z_r100mm")
    inner = (xyz[:, 0] > 0.3) & (xyz[:, 0] < 3.7) & (xyz[:, 1] > 0.3) & (xyz[:, 1] < 2.7)
    # thesis sec. 3.2.1: floor normals point down (away from the barycenter), ceiling normals up
    assert np.median(nz[(lab == 33) & inner]) < -0.99
    assert np.median(nz[(lab == 22) & inner]) > 0.99
    wall = (lab == 11) & (xyz[:, 2] > 0.5) & (xyz[:, 2] < 2.0)
    hf, hc = t.column("height_above_floor"), t.column("height_below_ceiling")
    assert np.abs(hf[wall] - xyz[wall, 2]).max() < 0.03
    assert np.abs(hc[wall] - (2.5 - xyz[wall, 2])).max() < 0.03
    assert np.abs(hf[lab == 33]).max() < 0.03
    # a wall point's nearest horizontal surfaces in its column are the ceiling and the floor
    ga, gb = t.column("gap_above"), t.column("gap_below")
    assert np.median(np.abs(ga[wall] - (2.5 - xyz[wall, 2]))) < 0.03
    assert np.median(np.abs(gb[wall] - xyz[wall, 2])) < 0.03
    # a floor point sees the ceiling above and nothing below (the cap)
    assert np.median(ga[(lab == 33) & inner]) == pytest.approx(2.5, abs=0.03)
    assert np.median(gb[(lab == 33) & inner]) == pytest.approx(6.0)


def test_normals_of_two_storeys_point_away_from_their_own_rooms():
    # two rooms 2.6 m high stacked on a 0.25 m slab: the column's mid-height is
    # near the slab, so only the free-space reference orients both storeys right
    rng = np.random.default_rng(5)
    n = 30000
    g = rng.random((n, 2)) * [4.0, 3.0]
    levels = {33: (0.0, 2.85), 22: (2.6, 5.45)}  # floors and ceilings of both storeys
    parts = [np.c_[g, np.full(n, z)] for zs in levels.values() for z in zs]
    xyz = np.concatenate(parts) + rng.normal(scale=0.002, size=(4 * n, 3))
    t = compute_features(PointCloud(xyz), radii=(0.1,))
    nz = t.column("normal_z_r100mm")
    inner = (xyz[:, 0] > 0.3) & (xyz[:, 0] < 3.7) & (xyz[:, 1] > 0.3) & (xyz[:, 1] < 2.7)
    for z0 in (0.0, 2.85):
        m = inner & (np.abs(xyz[:, 2] - z0) < 0.05)
        assert np.median(nz[m]) < -0.99, z0
    for z0 in (2.6, 5.45):
        m = inner & (np.abs(xyz[:, 2] - z0) < 0.05)
        assert np.median(nz[m]) > 0.99, z0
    # the column's mid-height (2.7 m) gets the upper floor wrong
    old = compute_features(PointCloud(xyz), radii=(0.1,), orient="column").column("normal_z_r100mm")
    assert np.median(old[inner & (np.abs(xyz[:, 2] - 2.85) < 0.05)]) > 0.99


def test_invariant_to_offset_and_rotation_about_z():
    xyz, lab = _room(np.random.default_rng(2), n=40000)
    base = compute_features(PointCloud(xyz))
    shifted = compute_features(PointCloud(xyz + [3.2e5, 5.1e6, 120.0], offset=np.array([3.2e5, 5.1e6, 0.0])))
    # the grid moves with the scene: a shift changes (almost) nothing
    assert np.mean(np.abs(base.values - shifted.values) < 1e-3) > 0.999
    a = 0.7
    R = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    rotated = compute_features(PointCloud(xyz @ R.T + [1e5, 1e5, 0]))
    # a rotation re-voxelises the cloud: compare per class, feature by feature
    for code in (11, 22, 33):
        m = lab == code
        for j, name in enumerate(base.names):
            a_, b_ = np.median(base.values[m, j]), np.median(rotated.values[m, j])
            assert abs(a_ - b_) / max(1.0, abs(a_)) < 0.05, (code, name, a_, b_)


def test_full_resolution_eigen_features_exactly_rotation_invariant():
    xyz = np.c_[RNG.random((8000, 2)), 0.02 * RNG.random(8000)]
    a = 1.1
    R = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    kw = dict(radii=(0.06,), voxels_per_radius=None,
              features=("linearity", "planarity", "sphericity", "eigenentropy", "verticality", "density"))
    t1 = compute_features(PointCloud(xyz), **kw)
    t2 = compute_features(PointCloud(xyz @ R.T), **kw)
    # identical neighbourhoods, except where float32 rounding moves a neighbour
    # across the sphere's surface
    close = np.isclose(t1.values, t2.values, rtol=1e-3, atol=1e-3)
    assert close.mean() > 0.995


def test_names_selection_and_knn():
    xyz = _plane(5000)
    t = compute_features(PointCloud(xyz), radii=(0.1, 0.2), features=("planarity", "verticality", "gap_below"))
    assert t.names == ("planarity_r100mm", "verticality_r100mm", "planarity_r200mm", "verticality_r200mm", "gap_below")
    assert t.names == feature_names((0.1, 0.2), ("planarity", "verticality", "gap_below"))
    assert t.values.dtype == np.float32 and t.values.shape == (5000, 5)
    assert "normal_x" in ALL_FEATURES and "normal_x" not in DEFAULT_FEATURES
    kt = compute_features(PointCloud(xyz), radii=(0.1,), k=16, voxels_per_radius=None,
                          features=("planarity", "linearity", "verticality"))
    local = xyz - xyz.min(axis=0)
    for i in RNG.choice(len(xyz), 10, replace=False):
        nb = local[np.argsort(np.linalg.norm(local - local[i], axis=1))[:16]]
        l3, l2, l1 = np.linalg.eigvalsh(np.cov(nb.T, bias=True))
        assert kt.column("planarity_r100mm")[i] == pytest.approx((l2 - l3) / l1, abs=1e-3)
        assert kt.column("linearity_r100mm")[i] == pytest.approx((l1 - l2) / l1, abs=1e-3)
    assert np.max(kt.column("verticality_r100mm")) < 1e-4


def test_voxelize_and_per_point_propagation():
    xyz = RNG.random((3000, 3)) + 1e6
    v = voxelize(xyz, 0.25)
    assert v.inverse.shape == (3000,) and v.counts.sum() == 3000
    # each centroid is the mean of its points (relative to the origin)
    for i in RNG.choice(len(v.centroids), 10, replace=False):
        pts = xyz[v.inverse == i] - v.origin
        np.testing.assert_allclose(v.centroids[i], pts.mean(axis=0), atol=1e-5)
        assert len(np.unique(np.floor(pts / 0.25), axis=0)) == 1
    vf = compute_voxel_features(PointCloud(xyz), radii=(0.3,), voxel_size=0.1)
    per = vf.per_point()
    assert per.values.shape == (3000, len(vf.features.names))
    np.testing.assert_array_equal(per.values, vf.features.values[vf.inverse])


def test_parameters_are_validated():
    cloud = PointCloud(_plane(100))
    with pytest.raises(ParameterError, match=r"The 'radii' parameter of compute_features must be"):
        compute_features(cloud, radii=(-0.1,))
    with pytest.raises(ParameterError, match="'features'"):
        compute_features(cloud, features=("colour",))
    with pytest.raises(ParameterError, match="'orient'"):
        compute_features(cloud, orient="up")
    with pytest.raises(ParameterError, match="'k'"):
        compute_features(cloud, k=1)
    empty = compute_features(PointCloud(np.zeros((0, 3))))
    assert empty.values.shape == (0, len(feature_names()))


def test_side_features_tell_floor_from_ceiling_beside_a_wall():
    # beside a wall, the rest of the room lies above a floor and below a ceiling,
    # whichever way the normals were oriented
    xyz, lab = _room(np.random.default_rng(3))
    # fine representatives, so none near the corner mixes floor and wall points
    t = compute_features(PointCloud(xyz), radii=(0.5,), voxel_size=0.02)
    near = (xyz[:, 0] > 0.1) & (xyz[:, 0] < 0.3) & (xyz[:, 1] > 1.0) & (xyz[:, 1] < 2.0)
    mid = (np.abs(xyz[:, 0] - 2.0) < 0.3) & (np.abs(xyz[:, 1] - 1.5) < 0.3)
    dz, up, down = (t.column(f + "_r500mm") for f in ("centroid_dz", "above_fraction", "below_fraction"))
    f, c = near & (lab == 33), near & (lab == 22)
    assert np.median(dz[f]) > 0.1 and np.median(dz[c]) < -0.1
    assert np.median(up[f]) > 0.2 and np.max(down[f]) < 0.05
    assert np.median(down[c]) > 0.2 and np.max(up[c]) < 0.05
    # in the middle of the floor nothing lies within 0.5 m above or below
    assert np.max(np.abs(dz[mid & (lab == 33)])) < 0.05 and np.max(up[mid & (lab == 33)]) == 0


def test_open_orientation_keeps_an_upper_floor_without_underside_a_floor():
    # an upper floor (z = 3) scanned only from above, its room's ceiling at 5.6,
    # and the ground floor (z = 0) seen just beside it through an opening: the
    # coarse columns reach down to the ground floor, so "space" puts the upper
    # floor's free space below it; "open" knows nothing lies under it
    rng = np.random.default_rng(8)
    n = 40000
    upper = np.c_[rng.random((n, 2)) * [3.0, 3.0], np.full(n, 3.0)]
    ground = np.c_[rng.random((n // 3, 2)) * [1.0, 3.0] + [3.05, 0.0], np.zeros(n // 3)]
    ceiling = np.c_[rng.random((n, 2)) * [3.0, 3.0], np.full(n, 5.6)]
    xyz = np.concatenate([upper, ground, ceiling]) + rng.normal(scale=0.002, size=(n + n // 3 + n, 3))
    edge = np.arange(len(xyz)) < n
    edge &= (xyz[:, 0] > 2.6) & (xyz[:, 0] < 2.9) & (xyz[:, 1] > 0.5) & (xyz[:, 1] < 2.5)
    nz_open = compute_features(PointCloud(xyz), radii=(0.1,), orient="open").column("normal_z_r100mm")
    nz_space = compute_features(PointCloud(xyz), radii=(0.1,), orient="space").column("normal_z_r100mm")
    assert np.median(nz_open[edge]) < -0.99
    assert np.median(nz_space[edge]) > 0.99  # what "open" fixes
    inner = (np.arange(len(xyz)) < n) & (xyz[:, 0] < 2.0) & (xyz[:, 0] > 0.5)
    assert np.median(nz_open[inner]) < -0.99


def test_coarse_radius_describes_wide_scales_at_their_level():
    xyz, _ = _room(np.random.default_rng(4), n=50000)
    kw = {"radii": (0.1, 0.5), "features": ("planarity", "verticality", "centroid_dz", "height_above_floor")}
    fine = compute_voxel_features(PointCloud(xyz), **kw)
    coarse = compute_voxel_features(PointCloud(xyz), coarse_radius=0.5, **kw)
    assert coarse.features.names == fine.features.names and coarse.config["coarse_radius"] == 0.5
    assert "coarse_radius" not in fine.config  # older models' settings stay as they were
    names = coarse.features.names
    # the small scale is untouched; the wide one is constant within each of its voxels
    small = [j for j, nm in enumerate(names) if nm.endswith("_r100mm") or "_r" not in nm]
    np.testing.assert_array_equal(coarse.features.values[:, small], fine.features.values[:, small])
    lv = voxelize(coarse.points, 0.5 / 4, origin=np.zeros(3))
    for nm in ("planarity_r500mm", "centroid_dz_r500mm"):
        v = coarse.features.column(nm)
        hi = np.full(len(lv.centroids), -np.inf)
        lo = np.full(len(lv.centroids), np.inf)
        np.maximum.at(hi, lv.inverse, v)
        np.minimum.at(lo, lv.inverse, v)
        assert np.all(hi == lo), nm
    # and it describes the same geometry as every representative's own neighbourhood
    for nm in ("planarity_r500mm", "verticality_r500mm"):
        assert np.median(np.abs(fine.features.column(nm) - coarse.features.column(nm))) < 0.1, nm
    with pytest.raises(ParameterError, match="'coarse_radius'"):
        compute_features(PointCloud(xyz), coarse_radius=-1.0)


def test_column_gaps_and_bounds_match_brute_force():
    from scan2ifc.features.compute import _column_bounds, _column_gaps

    rng = np.random.default_rng(7)
    # a few stacked slabs and clutter in a 1.2 m square, float32 local coordinates
    n = 3000
    pts = np.c_[rng.random((n, 2)) * 1.2, rng.choice([0.0, 0.8, 2.5], n) + rng.normal(scale=0.3, size=n)].astype(np.float32)
    surface = rng.random(n) < 0.4
    size, tol, cap = 0.15, np.float32(0.05), np.float32(6.0)
    above, below = _column_gaps(pts, surface, size, float(tol), float(cap))
    c = np.floor(pts[:, :2].astype(np.float64) / size).astype(np.int64)
    near = np.all(np.abs(c[:, None, :] - c[None, :, :]) <= 1, axis=2) & surface[None, :]
    z = pts[:, 2]
    d = z[None, :] - z[:, None]  # float32, as the kernel
    up = np.where(near & (z[None, :] > z[:, None] + tol), d, cap).min(axis=1)
    down = np.where(near & (z[None, :] < z[:, None] - tol), -d, cap).min(axis=1)
    np.testing.assert_array_equal(above, up)
    np.testing.assert_array_equal(below, down)
    # robust floor / ceiling: the q and 1 - q order statistics of each 0.5 m column, then 3 x 3
    q = 0.01
    floor, ceil = _column_bounds(pts, 0.5, q)
    cb = np.floor(pts[:, :2].astype(np.float64) / 0.5).astype(np.int64)
    keys = cb[:, 0] * 1000 + cb[:, 1]
    lo, hi = {}, {}
    for k in np.unique(keys):
        v = np.sort(z[keys == k])
        kk = int(q * len(v))
        lo[k], hi[k] = v[kk], v[len(v) - 1 - kk]
    for i in range(0, n, 97):
        nb = [k for k in lo if abs(k // 1000 - cb[i, 0]) <= 1 and abs(k % 1000 - cb[i, 1]) <= 1]
        assert floor[i] == min(lo[k] for k in nb) and ceil[i] == max(hi[k] for k in nb)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_coordinates_are_refused(bad):
    xyz = _plane(200)
    xyz[17, 1] = bad
    with pytest.raises(ParameterError, match="non-finite"):
        compute_features(PointCloud(xyz))


def _grid(u0, u1, v0, v1, step):
    u, v = np.mgrid[u0:u1:step, v0:v1:step]
    return u.ravel(), v.ravel()


def test_vertical_run_is_the_height_of_the_vertical_surface():
    # a wall 2.5 m high and, 2 m away, a slab edge 0.25 m high, both at 1 cm spacing
    u, v = _grid(0.0, 3.0, 0.0, 2.5, 0.01)
    wall = np.c_[u, np.zeros_like(u), v]
    u, v = _grid(0.0, 3.0, 2.75, 3.0, 0.01)
    edge = np.c_[u, np.full_like(u, 2.0), v]
    t = compute_features(PointCloud(np.r_[wall, edge]), radii=(0.1,), voxels_per_radius=None,
                         features=("verticality", "vertical_run", "vertical_run_wide"))
    inner = lambda p: (p[:, 0] > 0.3) & (p[:, 0] < 2.7)
    for name in ("vertical_run", "vertical_run_wide"):
        run = t.column(name)
        assert np.median(run[: len(wall)][inner(wall)]) == pytest.approx(2.49, abs=0.02)
        assert np.median(run[len(wall):][inner(edge)]) == pytest.approx(0.24, abs=0.02)


def test_surface_sandwich_tells_a_slab_rim_from_a_wall_under_a_ceiling():
    # a slab 0.25 m thick (top z = 3, underside z = 2.75) over y < 0, its rim face at y = 0,
    # between the storeys below (floor z = 0) and above (ceiling z = 5.5); and a wall at
    # x = 6 under a ceiling at z = 2.5 (the room on the side x < 6)
    s = 0.02
    u, v = _grid(0.0, 4.0, -2.0, 0.0, s)
    top = np.c_[u, v, np.full_like(u, 3.0)]
    under = np.c_[u, v, np.full_like(u, 2.75)]
    u, v = _grid(0.0, 4.0, 2.76, 3.0, s)
    rim = np.c_[u, np.zeros_like(u), v]
    u, v = _grid(-2.0, 2.0, 0.0, 2.5, s)
    wall = np.c_[np.full_like(u, 6.0), u, v]
    u, v = _grid(4.0, 6.0, -2.0, 2.0, s)
    ceiling = np.c_[u, v, np.full_like(u, 2.5)]
    floor = np.c_[u, v, np.zeros_like(u)]
    # the storey below the slab and the one above it
    u, v = _grid(0.0, 4.0, -2.0, 0.0, s)
    below, above = np.c_[u, v, np.zeros_like(u)], np.c_[u, v, np.full_like(u, 5.5)]
    parts = [top, under, rim, wall, ceiling, floor, below, above]
    xyz = np.concatenate(parts)
    t = compute_features(PointCloud(xyz), radii=(0.1,), voxels_per_radius=None, orient="open")
    start = np.cumsum([0] + [len(p) for p in parts])
    part = lambda i, name: t.column(name)[start[i]:start[i + 1]]
    mid_rim = (rim[:, 0] > 0.5) & (rim[:, 0] < 3.5)
    assert np.median(part(2, "floor_above")[mid_rim]) > 0.1
    assert np.median(part(2, "ceiling_below")[mid_rim]) > 0.1
    assert np.median(part(2, "ceiling_above")[mid_rim]) == 0
    high_wall = (wall[:, 2] > 2.2) & (wall[:, 2] < 2.45) & (np.abs(wall[:, 1]) < 1.5)
    assert np.median(part(3, "ceiling_above")[high_wall]) > 0.1
    assert np.median(part(3, "floor_above")[high_wall]) == 0
    assert np.median(part(3, "ceiling_below")[high_wall]) == 0


def test_surface_boxes_count_what_a_brute_force_count_does_block_by_block():
    # the box counts against a direct count on a scattered cloud (rooms tens of
    # metres apart), and the same values whatever the plan blocks' size
    from scan2ifc.features._context import surface_boxes

    rng = np.random.default_rng(5)
    n = 3000
    room = rng.integers(0, 3, n)
    xy = rng.uniform(0.0, 3.0, (n, 2)) + np.c_[40.0 * room, 25.0 * (room == 2)]
    z = rng.choice([0.0, 0.3, 2.6, 3.0], n) + rng.normal(0.0, 0.1, n)
    pts = np.c_[xy, z].astype(np.float32)
    kind = rng.integers(0, 3, n).astype(np.int8)
    reach, lift, depth, cxy, cz = 0.5, 0.03, 0.4, 0.1, 0.05
    got = surface_boxes(pts, kind, reach, lift, depth, cxy, cz, 2.0)
    # the kernel snaps to cells of the scan's own grid: count on the same cells
    lo = pts.min(axis=0)
    i = ((pts[:, 0] - lo[0]) / cxy).astype(int)
    j = ((pts[:, 1] - lo[1]) / cxy).astype(int)
    rx, kd, kl = 5, 8, 0
    slab = int(math.ceil(2.0 / cz))
    for p in rng.choice(n, 200, replace=False):
        gz0 = lo[2] + int((pts[p, 2] - lo[2]) / (slab * cz)) * slab * cz - (kd + 1) * cz
        k = np.floor((pts[:, 2] - gz0) / cz).astype(int)
        near = (np.abs(i - i[p]) <= rx) & (np.abs(j - j[p]) <= rx)
        dk = k - k[p]
        tot = (near & (np.abs(dk) <= kd)).sum()
        above = near & (dk > kl) & (dk <= kd)
        below = near & (dk < -kl) & (dk >= -kd)
        want = np.array([(above & (kind == 1)).sum(), (below & (kind == 1)).sum(),
                         (above & (kind == 2)).sum(), (below & (kind == 2)).sum()]) / tot
        assert got[p] == pytest.approx(want, abs=1e-6)
    for block in (5, 16, 1000):
        assert np.array_equal(surface_boxes(pts, kind, reach, lift, depth, cxy, cz, 2.0, block), got)


def test_knn_search_finds_what_a_kd_tree_finds():
    # the grid search against scipy's tree: a dense plane, a blob, scattered
    # strays far out, and queries in empty space (settled by the tree fallback)
    from scipy.spatial import cKDTree

    from scan2ifc.features.compute import knn_neighbours

    rng = np.random.default_rng(9)
    n = 20000
    L = np.vstack([np.c_[rng.uniform(0, 4, n), rng.uniform(0, 2, n), rng.normal(0, 0.002, n)],
                   rng.normal(1.0, 0.2, (2000, 3)), rng.uniform(-30, 30, (20, 3))]).astype(np.float32)
    far = rng.uniform(-40, 40, (300, 3)).astype(np.float32)
    for Q, k in ((L, 20), (far, 20), (L[:500], 7), (L, 1)):
        rows = list(knn_neighbours(L, Q, k, chunk_size=7000))
        dist = np.vstack([r[2] for r in rows])
        nbr = np.vstack([r[3] for r in rows])
        want, _ = cKDTree(L).query(Q, k=k)
        want = want.reshape(len(Q), k)
        assert np.allclose(dist, want, rtol=0, atol=1e-9)
        # the indices are the points at those distances (ties aside, the same points)
        got = np.linalg.norm(L[nbr].astype(np.float64) - Q[:, None, :].astype(np.float64), axis=2)
        assert np.allclose(got, dist, rtol=0, atol=1e-9)
    # fewer points than k: the rest is missing (-1, inf)
    rows = list(knn_neighbours(L[:5], L[:3], 8))
    assert (rows[0][3][:, 5:] == -1).all() and np.isinf(rows[0][2][:, 5:]).all()


def test_full_resolution_rows_come_back_in_input_order():
    # the full-resolution table is put back in the input order in place: the
    # same rows as gathering the spatially sorted table by ``inverse``
    from scan2ifc.features import compute_voxel_features
    from scan2ifc.features._kernels import permute_rows_inplace

    rng = np.random.default_rng(3)
    cloud = PointCloud(rng.uniform(0, 2, (5000, 3)))
    kw = dict(radii=(0.2,), voxels_per_radius=None, orient="cloud")
    vf = compute_voxel_features(cloud, **kw)
    t = compute_features(cloud, **kw)
    assert np.array_equal(t.values, vf.features.values[vf.inverse], equal_nan=True)
    v = np.arange(12.0).reshape(6, 2)
    src = np.array([3, 0, 1, 2, 5, 4])
    expect = v[src]
    permute_rows_inplace(v, src)
    assert np.array_equal(v, expect)
