"""Tiled classification of a scan too big for memory (scan2ifc.tiling).

One simulated stairwell scan, written to a LAZ file and cut into 3 m tiles so
that the stair crosses tile edges: the tiled path must find the stair an
untiled run finds (and the simulator's truth), hold only a fraction of the
scan at once, and leave no temporary file behind.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

import scan2ifc.io._common as io_common
from scan2ifc import io
from scan2ifc.classify import classify_cloud, load_default_model
from scan2ifc.errors import ParameterError
from scan2ifc.stairs import extract_stairs, level_cloud
from scan2ifc.synth import simulate, stairs_from_truth
from scan2ifc.tiling import classify_tiled, extract_stairs_tiled, feature_reach
from scan2ifc.types import PointCloud

TILE = 3.0
N_POINTS = 200_000


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The scene, its file, and the tiled and untiled runs (with their traced memory peaks)."""
    folder = tmp_path_factory.mktemp("tiling")
    scan = simulate("straight", seed=3, n_points=N_POINTS)
    path = folder / "scan.laz"
    # coordinates only: the truth labels must not leak into either run
    io.write(PointCloud(scan.cloud.xyz, {}, scan.cloud.offset, "sim"), path)
    model = load_default_model()
    temp = folder / "tiles"
    temp.mkdir()
    mp = pytest.MonkeyPatch()
    # small reader chunks, as a 200 M point file has relative to memory
    mp.setattr(io_common, "CHUNK_POINTS", 20_000)
    try:
        tracemalloc.start()
        tiled_stairs, tiled = extract_stairs_tiled(
            path, model, tile_size=TILE, overlap=1.7, buffer=1.5, units="m", level_sample=20_000, temp_dir=temp,
        )
        tiled_peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        cloud = io.read(path)
        cloud, _ = level_cloud(cloud)
        labels = classify_cloud(cloud, model).labels
        whole_peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    finally:
        mp.undo()
        if tracemalloc.is_tracing():
            tracemalloc.stop()
    whole_stairs = extract_stairs(cloud, labels)
    return dict(scan=scan, path=path, temp=temp, tiled=tiled, tiled_stairs=tiled_stairs, tiled_peak=tiled_peak,
                whole=cloud, whole_labels=labels, whole_stairs=whole_stairs, whole_peak=whole_peak, model=model)


def test_stair_crosses_tile_edges(runs):
    xy = runs["tiled"].cloud.xyz[np.isin(runs["tiled"].labels, (55, 77)), :2]
    assert len(np.unique(np.floor(xy / TILE), axis=0)) >= 4


def test_tiled_stairs_match_untiled_and_truth(runs):
    truth = stairs_from_truth(runs["scan"].truth)
    tiled, whole = runs["tiled_stairs"], runs["whole_stairs"]
    assert len(tiled) == len(whole) == len(truth) == 1
    for ref in (whole[0], truth[0]):
        got = tiled[0]
        assert [f.risers for f in got.flights] == [f.risers for f in ref.flights]
        for fg, fr in zip(got.flights, ref.flights):
            assert abs(fg.riser_height.value - fr.riser_height.value) <= 0.001
            assert abs(fg.going.value - fr.going.value) <= 0.002
        assert abs(got.bottom_elevation.value - ref.bottom_elevation.value) <= 0.003
        assert abs(got.top_elevation.value - ref.top_elevation.value) <= 0.003


def test_core_labels_agree_with_untiled(runs):
    """Every kept point is a point of the scan, kept once, with (almost always) the untiled label."""
    tiled, whole = runs["tiled"], runs["whole"]
    assert tiled.point_count == len(whole)
    assert np.array_equal(tiled.rotation, np.eye(3))  # the simulated scan is level
    keys_t = [tuple(r) for r in tiled.cloud.xyz]
    # the tile cores partition the scan: a point is kept at most once (the LAZ's 0.1 mm
    # grid makes a few points of the scan itself coincide)
    dup_scan = len(whole) - len(np.unique(whole.xyz, axis=0))
    assert len(keys_t) - len(set(keys_t)) <= dup_scan
    index = {tuple(r): i for i, r in enumerate(whole.xyz)}
    rows = np.array([index[k] for k in keys_t])
    agree = np.mean(tiled.labels == runs["whole_labels"][rows])
    # the voxel grids of a tile and of the whole scan are anchored at different minima
    assert agree >= 0.97, agree
    # every stair candidate of the untiled run near the kept ones is kept
    cand = np.flatnonzero(np.isin(runs["whole_labels"], (55, 77)))
    assert np.isin(cand, rows).mean() >= 0.97


def test_memory_is_bounded(runs):
    tiled = runs["tiled"]
    assert tiled.tiles >= 9
    assert tiled.max_tile_points < 0.6 * tiled.point_count
    # a run that loaded the whole scan could not stay under half the whole run's peak
    assert runs["tiled_peak"] < 0.5 * runs["whole_peak"], (runs["tiled_peak"], runs["whole_peak"])


def test_temporary_files_removed(runs):
    assert list(runs["temp"].iterdir()) == []


def test_temporary_files_removed_on_error(runs, tmp_path):
    with pytest.raises(ParameterError, match="voxel_size"):
        classify_tiled(runs["path"], runs["model"], tile_size=4.0, overlap=1.7, units="m",
                       classify_options={"voxel_size": -1.0}, temp_dir=tmp_path)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(tile_size=0.0), "tile_size"),
        (dict(tile_size=float("nan")), "tile_size"),
        (dict(tile_size=5.0, overlap=6.0), "overlap"),
        (dict(overlap=0.2), "overlap"),  # under the model's feature reach
        (dict(buffer=-1.0), "buffer"),
        (dict(units="furlong"), "units"),
        (dict(level_sample=3), "level_sample"),
        (dict(chunk_points=0), "chunk_points"),
    ],
)
def test_parameters_are_checked(runs, kw, name):
    with pytest.raises(ParameterError, match=f"'{name}' parameter of classify_tiled"):
        classify_tiled(runs["path"], runs["model"], **kw)


def test_feature_reach_of_default_model(runs):
    # the 1 m scale looks 1 m from 0.25 m voxel centroids it copies to the representatives
    # inside (+0.25 m twice), the base voxel adds 2.5 cm and the 5 cm smoothing its radius
    assert feature_reach(runs["model"]) == pytest.approx(1.0 + 0.5 + 0.025 + 0.05, abs=0.01)


def test_in_memory_cloud_is_tiled_like_a_file(runs):
    """A PointCloud source gives the same kept points as its file (units auto: metres)."""
    sub = runs["whole"].select(np.flatnonzero(runs["whole"].xyz[:, 0] < runs["whole"].xyz[:, 0].min() + 4.0))
    got = classify_tiled(sub, runs["model"], tile_size=TILE, overlap=1.7, level=False)
    assert got.point_count == len(sub) and got.scale == 1.0
    assert len(got.cloud) <= len(sub)
