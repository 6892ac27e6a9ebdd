"""Geometry helpers of the stair stages, against hand computations."""

from __future__ import annotations

import numpy as np

from scan2ifc.stairs.geometry import (
    estimate_normals,
    horizontal_patches,
    plan_gap,
    plan_overlap,
    robust_centre,
    robust_extent,
    voxel_thin,
)


def test_robust_extent_recovers_a_uniform_interval_despite_strays():
    rng = np.random.default_rng(0)
    v = np.r_[rng.uniform(2.0, 3.5, 5000), [10.0, -7.0]]  # two stray returns
    lo, hi = robust_extent(v)
    assert abs(lo - 2.0) < 0.01 and abs(hi - 3.5) < 0.01


def test_robust_centre_ignores_outliers():
    rng = np.random.default_rng(1)
    v = np.r_[rng.normal(1.25, 0.002, 1000), np.full(50, 1.40)]
    c, sigma, n = robust_centre(v)
    assert abs(c - 1.25) < 0.0005 and abs(sigma - 0.002) < 0.0005 and n <= 1000


def test_voxel_thin_averages_each_voxel():
    xyz = np.array([[0.001, 0.001, 0.001], [0.003, 0.003, 0.003], [0.5, 0.5, 0.5]])
    centres, inverse = voxel_thin(xyz, 0.01)
    assert len(centres) == 2
    assert np.allclose(centres[inverse[0]], [0.002, 0.002, 0.002])
    assert inverse[0] == inverse[1] != inverse[2]


def test_two_treads_are_two_patches_with_their_elevations():
    rng = np.random.default_rng(2)
    a = np.column_stack([rng.uniform(0, 0.28, 3000), rng.uniform(0, 1, 3000), rng.normal(0.17, 0.002, 3000)])
    b = np.column_stack([rng.uniform(0.28, 0.56, 3000), rng.uniform(0, 1, 3000), rng.normal(0.34, 0.002, 3000)])
    xyz = np.vstack([a, b])
    normals, flat = estimate_normals(xyz, k=12)
    assert np.median(np.abs(normals[:, 2])) > 0.99 and np.median(flat) > 0.9
    patches = horizontal_patches(xyz, normals)
    assert len(patches) == 2
    lo, hi = patches
    assert abs(lo.elevation - 0.17) < 0.0005 and abs(hi.elevation - 0.34) < 0.0005
    assert abs(lo.major - 1.0) < 0.05 and abs(lo.minor - 0.28) < 0.03
    # they touch in plan and neither stands over the other
    assert plan_gap(lo, hi, 0.03) < 0.031
    assert plan_overlap(hi, lo) < 0.35
