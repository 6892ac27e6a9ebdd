"""Outliers: returns in free space cost the extraction little and change no stair (issue 22)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers.stair_scenes import make_scene
from scipy.spatial import cKDTree

from scan2ifc.classify import classify_cloud, evaluate, load_default_model
from scan2ifc.classify.apply import NOISY_SHARE, isolated_points
from scan2ifc.constants import Label
from scan2ifc.stairs import extract_stairs, find_stair_instances
from scan2ifc.stairs.instances import _attach_railings, _merge_near
from scan2ifc.synth import simulate
from scan2ifc.types import PointCloud


def _with_stray(cloud: PointCloud, fraction: float, label: int, seed: int = 5) -> PointCloud:
    """``cloud`` with ``fraction`` more points uniform in its bounding box, all labelled ``label``."""
    rng = np.random.default_rng(seed)
    n = int(fraction * len(cloud))
    lo, hi = cloud.xyz.min(axis=0), cloud.xyz.max(axis=0)
    xyz = np.vstack([cloud.xyz, lo + rng.random((n, 3)) * (hi - lo)])
    labels = np.r_[cloud.labels, np.full(n, label)].astype(np.uint8)
    return PointCloud(xyz, {"label": labels}, cloud.offset)


def test_isolated_points_are_those_with_nothing_near():
    g = np.arange(0.0, 1.0, 0.01)
    plane = np.c_[np.repeat(g, len(g)), np.tile(g, len(g)), np.zeros(len(g) ** 2)]
    alone = np.array([[3.0, 0.0, 1.0], [0.5, 0.5, 0.5], [-2.0, -2.0, -2.0]])
    pair = np.array([[3.0, 3.0, 3.0], [3.0, 3.0, 3.03]])  # each has the other within 5 cm
    xyz = np.vstack([plane, alone, pair]) + [2.0e5, 6.0e6, 300.0]  # (a cell grid far from the origin too)
    free = isolated_points(xyz, 0.05)
    assert np.flatnonzero(free).tolist() == [len(plane), len(plane) + 1, len(plane) + 2]
    # against the definition, on random points
    rng = np.random.default_rng(1)
    pts = rng.random((3000, 3)) * [4.0, 4.0, 1.0]
    d = cKDTree(pts).query(pts, k=2)[0][:, 1]
    r = max(0.05, 4.0 * float(np.median(d)))
    assert np.array_equal(isolated_points(pts, 0.05, sample=len(pts)), d > r)


def test_a_sparse_scan_is_not_isolated_points():
    # 10 cm apart, beyond the 5 cm radius: the radius follows the scan's own spacing
    g = np.arange(0.0, 3.0, 0.1)
    plane = np.c_[np.repeat(g, len(g)), np.tile(g, len(g)), np.zeros(len(g) ** 2)]
    assert not isolated_points(plane, 0.05).any()
    assert isolated_points(np.vstack([plane, [[1.5, 1.5, 2.0]]]), 0.05).tolist() == [False] * len(plane) + [True]


def _merge_near_reference(centres, point_cluster, inverse, gap):
    """The merge as first written: every pair of clusters, one tree each."""
    voxel_label = np.full(len(centres), -1)
    voxel_label[inverse] = point_cluster
    ids = [c for c in np.unique(voxel_label) if c >= 0]
    parent = {c: c for c in ids}

    def root(c):
        while parent[c] != c:
            c = parent[c]
        return c

    pts = {c: centres[voxel_label == c] for c in ids}
    for i, a in enumerate(ids):
        for b in ids[i + 1:]:
            small, big = (a, b) if len(pts[a]) <= len(pts[b]) else (b, a)
            if cKDTree(pts[big]).query(pts[small], k=1)[0].min() <= gap:
                parent[root(a)] = root(b)
    out = point_cluster.copy()
    for c in ids:
        out[point_cluster == c] = root(c)
    return out


def _attach_reference(centres, voxel_cluster, inverse, labels, gap):
    point_cluster = voxel_cluster[inverse].copy()
    ids = [c for c in np.unique(voxel_cluster) if c >= 0]
    is_stair = labels == int(Label.STAIR)
    stairs = [c for c in ids if is_stair[point_cluster == c].mean() >= 0.2]
    for c in ids:
        if c in stairs or not stairs:
            continue
        pts = centres[voxel_cluster == c]
        dist = {s: float(cKDTree(centres[voxel_cluster == s]).query(pts, k=1)[0].min()) for s in stairs}
        best = min(dist, key=dist.get)
        if dist[best] <= gap:
            point_cluster[point_cluster == c] = best
    return point_cluster


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cluster_merging_and_railings_match_the_pairwise_definition(seed):
    rng = np.random.default_rng(seed)
    # 60 small clusters scattered in a 6 m box, some within the gaps of each other, some noise (-1)
    centres_of = rng.random((60, 3)) * 6.0
    # (the cluster of each voxel, as DBSCAN gives it: ids with gaps, some noise)
    counts = rng.integers(1, 15, 60)
    voxels = np.vstack([c + rng.normal(0, 0.05, (n, 3)) for c, n in zip(centres_of, counts, strict=True)])
    voxel_cluster = np.repeat(rng.permutation(200)[:60], counts)
    voxel_cluster[rng.random(len(voxel_cluster)) < 0.1] = -1
    inverse = rng.integers(0, len(voxels), 3 * len(voxels))  # several points per voxel
    labels = np.where(rng.random(len(inverse)) < 0.5, int(Label.STAIR), int(Label.RAILING))
    labels[np.isin(voxel_cluster[inverse], voxel_cluster[::7])] = int(Label.RAILING)  # some railing-only clusters
    point_cluster = voxel_cluster[inverse]
    for gap in (0.3, 0.8):
        assert np.array_equal(_merge_near(voxels, point_cluster, inverse, gap),
                              _merge_near_reference(voxels, point_cluster, inverse, gap))
        assert np.array_equal(_attach_railings(voxels, voxel_cluster, inverse, labels, gap),
                              _attach_reference(voxels, voxel_cluster, inverse, labels, gap))


@pytest.mark.parametrize("label", [int(Label.STAIR), int(Label.UNCLASSIFIED)])
def test_stray_points_in_free_space_keep_the_risers(label):
    cloud, truth = make_scene("half_turn", risers=(6, 5), seed=4)
    clean = extract_stairs(cloud)
    # 30 % more points uniform in the box, taken for stair by the classifier (the worst case) or not
    noisy = _with_stray(cloud, 0.3, label)
    found = extract_stairs(noisy)
    want = [f.risers for f in truth.flights]
    assert [[f.risers for f in s.flights] for s in clean] == [want]
    assert [[f.risers for f in s.flights] for s in found] == [want]
    # one staircase: the noise makes no instance of its own
    assert len(find_stair_instances(noisy)) == 1


def test_a_noisy_scan_leaves_its_free_space_points_unclassified():
    c = simulate("straight", seed=424243, n_points=80_000).cloud
    truth = c.attributes["label"]
    noisy = _with_stray(PointCloud(c.xyz, {"label": truth}, c.offset), 0.3, 0)
    assert isolated_points(noisy.local_xyz(np.float64), 0.05).mean() > NOISY_SHARE
    unlabelled = PointCloud(noisy.xyz, {}, noisy.offset)
    out = classify_cloud(unlabelled, load_default_model()).labels
    whole = classify_cloud(unlabelled, load_default_model(), isolated_radius=0).labels
    # many returns in free space have nothing near them and are left out (none when every point is classified)
    assert (out[len(c):] == int(Label.UNCLASSIFIED)).mean() > 0.3
    assert not (whole == int(Label.UNCLASSIFIED)).any()
    # and the scan's own stair is found better without them in the features
    ok = truth > 0
    f1 = [evaluate(truth[ok], lab[:len(c)][ok])["stair_instance"]["f1"] for lab in (out, whole)]
    assert f1[0] > f1[1] + 0.1, f1
