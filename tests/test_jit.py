"""The kernels' own sorting and selection, and where their compiled code is cached."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from scan2ifc.features import _kernels as K

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("n", [1, 2, 3, 17, 256, 1001])
def test_select_gives_numpys_order_statistic(n):
    rng = np.random.default_rng(n)
    v = np.round(rng.normal(size=n), 1).astype(np.float32)  # rounded: many ties
    for k in {0, n // 3, n // 2, n - 1}:
        assert K._select(v.copy(), k) == np.sort(v)[k]


@pytest.mark.parametrize("n", [0, 1, 2, 5, 300, 4000])
def test_heap_argsort_sorts(n):
    rng = np.random.default_rng(n + 7)
    v = np.round(rng.normal(size=n), 2).astype(np.float32)
    order = K.heap_argsort(v)
    assert sorted(order.tolist()) == list(range(n))
    assert np.array_equal(v[order], np.sort(v))


def test_small_stable_argsort_equals_numpys_stable_order():
    rng = np.random.default_rng(3)
    keys = rng.integers(0, 9, size=255).astype(np.int64)  # ties everywhere: stability matters
    assert np.array_equal(K._stable_small_argsort(keys), np.argsort(keys, kind="stable"))
    idx = rng.permutation(1000)[:200].astype(np.int64)
    big = rng.integers(0, 50, size=1000).astype(np.int64)
    assert np.array_equal(K._radix_argsort(big, idx), idx[np.argsort(big[idx], kind="stable")])


def _env(**extra):
    env = {k: v for k, v in os.environ.items() if k not in ("SCAN2IFC_CACHE_DIR", "NUMBA_CACHE_DIR")}
    env.update(extra)
    env["PYTHONPATH"] = str(ROOT)
    return env


def test_cache_goes_to_the_per_user_folder(tmp_path):
    code = "import scan2ifc, os; print(os.environ['NUMBA_CACHE_DIR'])"
    out = subprocess.run([sys.executable, "-c", code], env=_env(XDG_CACHE_HOME=str(tmp_path)),
                         capture_output=True, text=True, check=True).stdout.strip()
    assert out == str(tmp_path / "scan2ifc" / "numba")
    out = subprocess.run([sys.executable, "-c", code], env=_env(SCAN2IFC_CACHE_DIR=str(tmp_path / "c")),
                         capture_output=True, text=True, check=True).stdout.strip()
    assert out == str(tmp_path / "c")


def test_compiled_kernels_land_in_the_cache_not_the_package(tmp_path):
    code = ("import numpy as np, scan2ifc\n"
            "from scan2ifc.features import _kernels as K\n"
            "from scan2ifc._jit import cache_is_warm\n"
            "print(cache_is_warm())\n"
            "K.heap_argsort(np.arange(5, dtype=np.float32)[::-1].copy())\n")
    cache = tmp_path / "cache"
    before = set((ROOT / "scan2ifc" / "features").rglob("*heap_argsort*"))
    res = subprocess.run([sys.executable, "-c", code], env=_env(SCAN2IFC_CACHE_DIR=str(cache)),
                         capture_output=True, text=True, check=True)
    assert res.stdout.strip() in ("True", "False")
    assert list(cache.rglob("_kernels.heap_argsort-*.nbi"))
    assert set((ROOT / "scan2ifc" / "features").rglob("*heap_argsort*")) == before


def test_warm_ahead_compiles_the_very_signatures_classification_uses():
    """The second process's kernels are the ones the classification then finds in the cache."""
    from scan2ifc.classify import forest, smooth
    from scan2ifc.classify.warm import warm_default_model, warm_late_features
    from scan2ifc.features import _context as KC
    from scan2ifc.features import _kernels as K

    warm_late_features()
    warm_default_model()
    kernels = {"predict": forest._predict_classes_range, "winner": smooth._winner_range, "gaps": K.column_gaps,
               "runs": KC.column_runs, "boxes": KC.surface_boxes}
    sigs = {k: set(d.signatures) for k, d in kernels.items()}
    assert all(sigs.values())
    import scan2ifc
    from scan2ifc.classify import classify_cloud

    cloud = scan2ifc.read(str(ROOT / "samples" / "straight.laz"))
    classify_cloud(scan2ifc.PointCloud(cloud.xyz[::50].copy(), {}, cloud.offset, "straight"))
    # no new signature was compiled for the real run: the warm-up's were the right ones
    assert {k: set(d.signatures) for k, d in kernels.items()} == sigs
